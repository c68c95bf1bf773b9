"""The design: one frozen, validated value object, and its design file (TOML or JSON).

Part coordinates: millimetres, origin at the lower-left corner of the plate's bottom face,
x along the plate width, y along its height, z up through the plate. The plate top is at
``z = base_thickness_mm``; master caps stand on it, substrate dimples are cut into it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from ..errors import DesignError
from ..io import atomic_write_text, read_input
from .constants import TOL
from .geometry import Cap
from .lattice import Lattice, hex_lattice, lattice_from_origin
from .limits import LIMITS, MAX_DESIGN_DIMPLES, check_number, no_dimple_reason, show
from .order import Order, order_from
from .outline import Outline, outline_from, pair_mm, rectangle, scaled_spec
from .panel import Panel, setup_panel
from .polarity import Polarity
from .presets import DEFAULT_PRESET, PRESETS, parse_wxh
from .toml_out import to_toml

__all__ = ["Design", "Tolerances", "PRESETS", "DEFAULT_PRESET", "preset", "load_design",
           "parse_wxh"]

FIDUCIAL_KINDS = ("cross", "dot", "none")
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,79}")


@dataclass(frozen=True, kw_only=True)
class Tolerances:
    """Acceptance tolerances, used by the spec sheet and by the scan check alike."""

    radius_pct: float = 1.0
    sag_um: float = 2.0
    pitch_um: float = 5.0
    form_rms_um: float = 0.5
    #: lighting-direction error across a cap (deg); see substrate.optics and the README
    lighting_deg: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = check_number(f"tolerances.{f.name}", getattr(self, f.name))
            object.__setattr__(self, f.name, v)


@dataclass(frozen=True, kw_only=True)
class Design:
    """A hexagonal array of spherical caps on a rectangular plate.

    Give the pitch (centre to centre) or the land (gap between neighbouring rims), and the
    plate size or the number of rows and columns; the other of each pair is derived.

    Examples
    --------
    >>> d = preset("1.0mm")
    >>> round(d.cap.radius_mm, 4), round(d.cap.sag_mm * 1e3, 1), d.pitch_mm
    (0.8717, 157.6, 1.05)
    >>> Design(name="x", dimple_diameter_mm=1.0, pitch_mm=0.9, size_mm=(10, 10))
    Traceback (most recent call last):
    ...
    substrate.errors.DesignError: pitch_mm=0.9 must be >= dimple_diameter_mm=1.0: overlapping ...
    """

    name: str = "design"
    dimple_diameter_mm: float
    subtended_angle_deg: float = 70.0
    pitch_mm: float | None = None
    land_mm: float | None = None
    polarity: Polarity = Polarity.MASTER  # its name in a design file is parsed
    size_mm: tuple[float, float] | None = None
    rows: int | None = None
    columns: int | None = None
    margin_mm: float = 4.0
    base_thickness_mm: float = 3.0
    lattice_angle_deg: float = 0.0
    #: registration marks in the margin: "cross", "dot" or "none" (see registration/)
    fiducial_kind: str = "cross"
    fiducial_size_mm: float = 1.0
    #: height of the marks: standing on a master, recessed on a substrate
    fiducial_height_mm: float = 0.05
    #: a round locating hole and a slot through the plate, for pin registration
    pin_holes: bool = False
    pin_diameter_mm: float = 2.0
    tolerances: Tolerances = field(default_factory=Tolerances)
    #: what is delivered, materials, coating, process tolerances, acceptance (the ``[order]``
    #: table, :mod:`substrate.model.order`)
    order: Order = field(default_factory=Order)
    #: the plate's outline (``[outline]``, :mod:`substrate.model.outline`; a table is parsed);
    #: None: the rectangle ``size_mm``. Other shapes set ``size_mm`` to their bounding box.
    outline: Outline | None = None
    #: the region dimples may fill (``[field_outline]``); None: the plate less ``margin_mm``
    field_outline: Outline | None = None
    #: zones no dimple enters (``[[keep_outs]]``: ejector pins, gates, labels)
    keep_outs: tuple[Outline, ...] = ()
    #: least distance from every rim to the field outline and to each keep-out (mm)
    clearance_mm: float = 0.0
    #: part position of lattice site (0, 0) (mm); None: the block is centred in the field.
    #: Tiles and panels fix it so that every piece keeps one lattice.
    lattice_origin_mm: tuple[float, float] | None = None
    #: N x M copies of this part on one sheet (``[panel]``, :mod:`substrate.model.panel`);
    #: the plate is then the sheet and the lattice the parts' union (the part: ``.part``)
    panel: Panel | None = None

    def __post_init__(self) -> None:
        if self.panel is not None:
            return setup_panel(self)
        self._check_name()
        self._set_cap()
        self._set_pitch()
        self._set_plate()
        self._set_marks()
        if isinstance(self.tolerances, dict):
            self._set("tolerances", _tolerances_from(self.tolerances))
        if not isinstance(self.order, Order):
            self._set("order", order_from(self.order))
        self._check_thickness()
        self._set_outlines()
        self._set_field()
        self._check_touching()

    # -- validation steps (each normalises its fields or raises DesignError) ---------------
    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # frozen: fields are set once, here

    def _check_name(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.fullmatch(self.name):
            raise DesignError(
                f"name={show(self.name)} must be 1-80 characters of letters, digits, '.', '_' or "
                "'-', starting with a letter or digit (it names the output folder)"
            )

    def _set_cap(self) -> None:
        self._set("dimple_diameter_mm", check_number("dimple_diameter_mm", self.dimple_diameter_mm))
        a = check_number("subtended_angle_deg", self.subtended_angle_deg)
        if not a < 180:
            raise DesignError(
                f"subtended_angle_deg={show(self.subtended_angle_deg)} must be in (0, 180)")
        self._set("subtended_angle_deg", a)

    def _set_pitch(self) -> None:
        d = self.dimple_diameter_mm
        if self.pitch_mm is None and self.land_mm is None:
            raise DesignError("give pitch_mm or land_mm (the gap between neighbouring rims)")
        if self.pitch_mm is not None:
            p = check_number("pitch_mm", self.pitch_mm)
            if self.land_mm is not None:
                land = check_number("land_mm", self.land_mm, allow_zero=True)
                if abs(p - d - land) > TOL.length_mm:
                    raise DesignError(
                        f"pitch_mm={p} and land_mm={land} disagree: pitch must equal "
                        f"dimple_diameter_mm + land_mm = {d + land:g}; give only one"
                    )
        else:
            p = d + check_number("land_mm", self.land_mm, allow_zero=True)
        if p < d - TOL.length_mm:
            raise DesignError(
                f"pitch_mm={p:g} must be >= dimple_diameter_mm={d:g}: overlapping caps "
                "(hexagonal cells) are not built; use pitch = diameter for touching rims"
            )
        if abs(p - d) <= TOL.length_mm:
            p = d  # touching rims: snap, so tangent points coincide exactly
        self._set("pitch_mm", p)
        self._set("land_mm", p - d)

    def _set_plate(self) -> None:
        self._set("polarity", Polarity.parse(self.polarity))
        self._set("margin_mm", check_number("margin_mm", self.margin_mm, allow_zero=True))
        self._set("base_thickness_mm", check_number("base_thickness_mm", self.base_thickness_mm))
        if self.lattice_angle_deg not in (0, 90) or isinstance(self.lattice_angle_deg, bool):
            raise DesignError(
                f"lattice_angle_deg={show(self.lattice_angle_deg)} must be 0 (rows along x) "
                "or 90 (rows along y)"
            )
        self._set("lattice_angle_deg", float(self.lattice_angle_deg))

    def _set_marks(self) -> None:
        if self.fiducial_kind not in FIDUCIAL_KINDS:
            raise DesignError(
                f"fiducial_kind={show(self.fiducial_kind)} must be one of "
                f"{', '.join(FIDUCIAL_KINDS)}"
            )
        self._set("fiducial_size_mm", check_number("fiducial_size_mm", self.fiducial_size_mm))
        self._set("fiducial_height_mm", check_number("fiducial_height_mm", self.fiducial_height_mm))
        if not isinstance(self.pin_holes, bool):
            raise DesignError(f"pin_holes={show(self.pin_holes)} must be true or false")
        self._set("pin_diameter_mm", check_number("pin_diameter_mm", self.pin_diameter_mm))

    def _check_thickness(self) -> None:
        t, sag = self.base_thickness_mm, self.cap.sag_mm
        if t <= sag + TOL.length_mm:
            raise DesignError(
                f"base_thickness_mm={t:g} must be > sag {sag:.4f} mm so that the "
                "substrate's dimples do not cut through the plate"
            )
        hf = self.fiducial_height_mm
        if self.fiducial_kind != "none" and hf >= t - TOL.length_mm:
            raise DesignError(
                f"fiducial_height_mm={hf:g} must be < base_thickness_mm={t:g} so that the "
                "substrate's recessed marks do not cut through the plate"
            )

    def _set_outlines(self) -> None:
        """Parse the plate outline (setting ``size_mm`` to its bounding box), the field
        outline, the keep-outs, the clearance and the lattice origin."""
        o = self.outline
        if o is not None:
            spec = o.spec if isinstance(o, Outline) else o
            if isinstance(spec, dict) and spec.get("shape") == "rectangle" \
                    and "size_mm" not in spec and not isinstance(o, Outline):
                if self.size_mm is None:
                    raise DesignError("outline: a rectangle needs size_mm (in the outline "
                                      "table or the design)")
                spec = {**spec, "size_mm": list(self.size_mm)}
                o = spec
            o = outline_from(o, what="outline", plate=True)
            if self.rows is not None or self.columns is not None:
                raise DesignError("outline: give the plate by its outline or by rows and "
                                  "columns, not both")
            size = o.plate_size
            if self.size_mm is not None:
                w, h = self.size_mm
                if abs(w - size[0]) > TOL.length_mm or abs(h - size[1]) > TOL.length_mm:
                    raise DesignError(f"size_mm={w:g}x{h:g} disagrees with the {o.shape} "
                                      f"outline's {size[0]:g} x {size[1]:g} mm bounding box; "
                                      "give only the outline")
            self._set("size_mm", size)
            self._set("outline", o)
        if self.field_outline is not None:
            self._set("field_outline", outline_from(self.field_outline, what="field_outline",
                                                    plate=False))
        kos = self.keep_outs
        if isinstance(kos, dict) or not isinstance(kos, (list, tuple)):
            raise DesignError("keep_outs must be a list of tables ([[keep_outs]] in TOML)")
        self._set("keep_outs", tuple(outline_from(k, what=f"keep_outs[{j}]", plate=False)
                                     for j, k in enumerate(kos)))
        self._set("clearance_mm", check_number("clearance_mm", self.clearance_mm,
                                               allow_zero=True))
        if self.lattice_origin_mm is not None:
            o, far = pair_mm("lattice_origin_mm", self.lattice_origin_mm), LIMITS["size_mm"][1]
            if max(abs(o[0]), abs(o[1])) > far:
                raise DesignError(f"lattice_origin_mm={show(list(o))} must be within +-{far:g} "
                                  "mm of the plate's corner (any site of the lattice may be "
                                  "its origin: choose one near the plate)")
            self._set("lattice_origin_mm", o)

    def _set_field(self) -> None:
        """The plate size, given or derived from rows x columns; room for one dimple."""
        if self.size_mm is not None:
            if self.rows is not None or self.columns is not None:
                raise DesignError("give size_mm or rows and columns, not both")
            try:
                w, h = self.size_mm
            except (TypeError, ValueError):
                raise DesignError(f"size_mm={show(self.size_mm)} must be [width, height]") from None
            w, h = check_number("size_mm width", w), check_number("size_mm height", h)
            self._set("size_mm", (w, h))
        else:
            if self.rows is None or self.columns is None:
                raise DesignError("give size_mm = [width, height] or both rows and columns")
            for k in ("rows", "columns"):
                v = getattr(self, k)
                lo, hi = LIMITS[k]
                if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                    raise DesignError(f"{k}={show(v)} must be a whole number in {lo} .. {hi}")
            self._set("size_mm", self._size_for(self.rows, self.columns))
        w, h = self.size_mm
        m, d = self.margin_mm, self.dimple_diameter_mm
        (fx0, fy0), (fx1, fy1) = self.field_min, self.field_max
        fw, fh = fx1 - fx0, fy1 - fy0
        if min(fw, fh) + TOL.length_mm < d:
            what = (f"leaves a {fw:.4g} x {fh:.4g} mm field" if min(fw, fh) > 0 else
                    f"leaves no field (the margins {2 * m:g} mm across are wider than the "
                    "plate)" if 2 * m >= min(w, h) else "leaves no field inside the field_outline")
            raise DesignError(
                f"size_mm={w:g}x{h:g} with margin_mm={m:g} {what}, too small for one dimple "
                f"of {d:g} mm"
            )
        p = self.pitch_mm
        estimate = self.estimated_dimples
        if estimate > MAX_DESIGN_DIMPLES:
            raise DesignError(
                f"size_mm={w:g}x{h:g} at pitch_mm={p:g} holds about {estimate:.3g} dimples; "
                f"a design holds at most {MAX_DESIGN_DIMPLES:,} (split the sheet into tiles)"
            )

    def _check_touching(self) -> None:
        """Touching rims are built only where every rim lies in a lattice triangle."""
        lat = self.lattice
        if abs(self.pitch_mm - self.dimple_diameter_mm) > TOL.length_mm or len(lat) <= 1:
            return
        nb = lat.neighbour_table()
        in_tri = set(map(int, lat.triangles().ravel()))
        touching = [i for i in range(len(lat)) if (nb[i] >= 0).any() and i not in in_tri]
        if touching:
            raise DesignError(
                "touching rims (pitch = diameter) need at least two rows of dimples; "
                f"this field holds {len(lat)} in one row: widen the field or add land"
            )

    # -- construction helpers -------------------------------------------------------------
    def _size_for(self, rows: int, columns: int) -> tuple[float, float]:
        p, d, m = self.pitch_mm, self.dimple_diameter_mm, self.margin_mm
        along = (columns - 1) * p + (p / 2 if rows > 1 else 0.0) + d + 2 * m
        across = (rows - 1) * p * math.sqrt(3) / 2 + d + 2 * m
        return (along, across) if self.lattice_angle_deg == 0 else (across, along)

    # -- derived geometry ---------------------------------------------------------------
    @property
    def part(self) -> Design:
        """The one part (of a panel: its part, in its own part coordinates)."""
        return self if self.panel is None else self.panel.part

    @cached_property
    def cap(self) -> Cap:
        return Cap(diameter_mm=self.dimple_diameter_mm, angle_deg=self.subtended_angle_deg)

    @property
    def plate_outline(self) -> Outline:
        """The plate's outline (the rectangle ``size_mm`` unless ``outline`` says otherwise)."""
        if self.outline is not None:
            return self.outline
        w, h = self.size_mm  # type: ignore[misc]
        return rectangle(w, h)

    @property
    def clipped(self) -> bool:
        """Whether anything but the margin rectangle bounds the field."""
        return (self.field_outline is not None or bool(self.keep_outs)
                or not self.plate_outline.is_axis_rectangle)

    @property
    def field_min(self) -> tuple[float, float]:
        """Lower-left of the rectangle the lattice block is laid in (the field's box)."""
        m = self.margin_mm
        if self.field_outline is None:
            return (m, m)
        x0, y0, _, _ = self.field_outline.bbox
        return (max(x0, m), max(y0, m))

    @property
    def field_max(self) -> tuple[float, float]:
        w, h = self.size_mm  # type: ignore[misc]
        m = self.margin_mm
        if self.field_outline is None:
            return (w - m, h - m)
        _, _, x1, y1 = self.field_outline.bbox
        return (min(x1, w - m), min(y1, h - m))

    @cached_property
    def lattice(self) -> Lattice:
        """The dimple sites: the hex block laid in the field's box (centred, or from
        ``lattice_origin_mm``), less every dimple whose rim (plus its clearance) leaves the
        plate less its margin, leaves the field outline or enters a keep-out."""
        if self.panel is not None:
            return self.panel.lattice()
        kw = dict(pitch_mm=self.pitch_mm, diameter_mm=self.dimple_diameter_mm,
                  field_min=self.field_min, field_max=self.field_max,
                  angle_deg=self.lattice_angle_deg)
        if self.lattice_origin_mm is None:
            lat = hex_lattice(**kw)  # type: ignore[arg-type]
        else:
            lat = lattice_from_origin(origin=self.lattice_origin_mm, **kw)  # type: ignore[arg-type]
        if not self.clipped or not len(lat):
            return lat
        return lat.subset(self._inside_field(lat.centers))

    def _inside_field(self, c) -> Any:
        """Which centres ``c`` hold a whole dimple with its clearances."""
        r, eps = self.cap.rim_radius_mm, TOL.length_mm
        keep = self.plate_outline.signed_distance(c) <= -(r + self.margin_mm) + eps
        if self.field_outline is not None:
            keep &= self.field_outline.signed_distance(c) <= -(r + self.clearance_mm) + eps
        for k in self.keep_outs:
            keep &= k.signed_distance(c) >= r + self.clearance_mm - eps
        return keep

    @property
    def estimated_dimples(self) -> float:
        """The dimple count from the field area, without building the lattice (a few % high)."""
        if self.panel is not None:
            return len(self.panel) * self.part.estimated_dimples
        (x0, y0), (x1, y1) = self.field_min, self.field_max
        p = self.pitch_mm
        return ((x1 - x0) / p + 1) * ((y1 - y0) / (p * math.sqrt(3) / 2) + 1)

    @property
    def dimple_count(self) -> int:
        return len(self.lattice)

    def require_dimples(self) -> None:
        """Refuse a design whose field holds no whole dimple, naming what leaves none."""
        if not len(self.lattice):
            raise DesignError(no_dimple_reason(self))

    @property
    def fill_factor(self) -> float:
        """Area fraction of the infinite lattice covered by caps, pi d^2 / (2 sqrt 3 p^2)."""
        return math.pi * self.dimple_diameter_mm**2 / (2 * math.sqrt(3) * self.pitch_mm**2)

    def derived(self) -> dict[str, Any]:
        """The numbers that follow from the design (JSON-ready)."""
        cap = self.cap
        c = self.lattice.centers
        out = {
            "sphere_radius_mm": cap.radius_mm,
            "sag_mm": cap.sag_mm,
            "sag_um": cap.sag_mm * 1e3,
            "rim_radius_mm": cap.rim_radius_mm,
            "pitch_mm": self.pitch_mm,
            "land_mm": self.land_mm,
            "row_spacing_mm": self.pitch_mm * math.sqrt(3) / 2,
            "fill_factor": self.fill_factor,
            "max_normal_tilt_deg": cap.max_normal_tilt_deg,
            "max_light_angle_deg": cap.max_light_angle_deg,
            "lighting_coverage_deg": cap.lighting_coverage_deg,
            "cap_volume_mm3": cap.volume_mm3,
            "cap_area_mm2": cap.area_mm2,
            "dimple_count": self.dimple_count,
            "plate_size_mm": list(self.size_mm),
            "plate_area_mm2": self.plate_outline.area,  # the outline's, not its box's
            "plate_volume_mm3": self.plate_outline.area * self.base_thickness_mm,
        }
        if len(c):
            lo, hi = c.min(axis=0), c.max(axis=0)
            r = cap.rim_radius_mm
            out["field_extent_mm"] = {
                "x_min": lo[0] - r, "y_min": lo[1] - r, "x_max": hi[0] + r, "y_max": hi[1] + r,
            }
        return out

    # -- I/O ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Fields as saved in a design file (pitch and size always explicit)."""
        if self.panel is not None:
            return {**self.part.to_dict(), "panel": self.panel.to_dict()}
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "land_mm":
                continue  # derived from pitch; saving both would invite disagreement
            if f.name in ("rows", "columns") and v is None:
                continue
            if f.name == "size_mm" and self.rows is not None:
                continue
            if f.name in _OPTIONAL and v == _OPTIONAL[f.name]:
                continue  # unset: files and manifests stay as they were before these keys
            if isinstance(v, Outline):
                v = dict(v.spec)
            elif f.name == "keep_outs":
                v = [dict(k.spec) for k in v]
            if isinstance(v, Tolerances):
                v = dataclasses.asdict(v)
            elif isinstance(v, Polarity):
                v = str(v)  # the file's text
            elif isinstance(v, Order):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    def scaled(self, k: float) -> Design:
        """The design with every length ``k`` times larger (tolerances and order kept): the
        size a generation is made at so that, after its shrinkage, the next one meets the
        design (see :meth:`Order.scale`)."""
        if k == 1.0:
            return self
        if self.panel is not None:
            return self.part.scaled(k).replace(panel=self.panel.scaled_spec(k))
        names = ("dimple_diameter_mm", "pitch_mm", "margin_mm", "base_thickness_mm",
                 "fiducial_size_mm", "fiducial_height_mm", "pin_diameter_mm")
        changes: dict[str, Any] = {n: getattr(self, n) * k for n in names}
        if self.rows is None:
            changes["size_mm"] = (self.size_mm[0] * k, self.size_mm[1] * k)
        if self.outline is not None:
            changes["outline"] = scaled_spec(self.outline.spec, k)
        if self.field_outline is not None:
            changes["field_outline"] = scaled_spec(self.field_outline.spec, k)
        if self.keep_outs:
            changes["keep_outs"] = [scaled_spec(o.spec, k) for o in self.keep_outs]
        if self.clearance_mm:
            changes["clearance_mm"] = self.clearance_mm * k
        if self.lattice_origin_mm is not None:
            changes["lattice_origin_mm"] = [v * k for v in self.lattice_origin_mm]
        return self.replace(**changes)

    def replace(self, **changes: Any) -> Design:
        """A copy with some fields changed (re-validated)."""
        base = self.to_dict()
        if "land_mm" in changes:
            base.pop("pitch_mm", None)
        if "size_mm" in changes:
            base.pop("rows", None)
            base.pop("columns", None)
            o = changes.get("outline", base.get("outline"))
            if isinstance(o, dict) and o.get("shape") == "rectangle":
                changes["outline"] = {**o, "size_mm": list(changes["size_mm"])}
            elif o is not None and "outline" not in changes:
                changes.pop("size_mm")  # other outlines set the size themselves
        if "outline" in changes and "size_mm" not in changes:
            base.pop("size_mm", None)
        if "rows" in changes or "columns" in changes:
            base.pop("size_mm", None)
        base.update(changes)
        return Design.from_dict(base)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "design") -> Design:
        if not isinstance(data, dict):
            raise DesignError(f"{source}: a design must be a table of fields")
        _refuse_unknown_keys(data, cls, source, repr)
        data = dict(data)
        if "dimple_diameter_mm" not in data:
            raise DesignError(f"{source}: dimple_diameter_mm is required")
        if "tolerances" in data:
            data["tolerances"] = _tolerances_from(data["tolerances"], source=source)
        if "order" in data:
            data["order"] = order_from(data["order"], source=source)
        if "size_mm" in data and isinstance(data["size_mm"], list):
            data["size_mm"] = tuple(data["size_mm"])
        return cls(**data)

    def save(self, path: str | Path) -> Path:
        """Write the design file; ``.json`` for JSON, anything else TOML."""
        path = Path(path)
        d = self.to_dict()
        text = json.dumps(d, indent=2) + "\n" if path.suffix.lower() == ".json" else to_toml(d)
        return atomic_write_text(path, text)


#: fields written to a design file only when set
_OPTIONAL: dict[str, Any] = {"outline": None, "field_outline": None, "keep_outs": (),
                             "clearance_mm": 0.0, "lattice_origin_mm": None,
                             "panel": None}


def _refuse_unknown_keys(data: dict, cls: type, source: str, show) -> None:
    """A design file's table may hold only the fields of ``cls``."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise DesignError(
            f"{source}: unknown key {', '.join(show(k) for k in unknown)}; "
            f"known keys are {', '.join(sorted(names))}"
        )


def _tolerances_from(v: Any, *, source: str = "design") -> Tolerances:
    if isinstance(v, Tolerances):
        return v
    if not isinstance(v, dict):
        raise DesignError(f"{source}: tolerances must be a table")
    _refuse_unknown_keys(v, Tolerances, source, lambda k: f"tolerances.{k}")
    return Tolerances(**v)


#: a design file is a few hundred bytes; anything this large is not one
MAX_DESIGN_FILE_BYTES = 1 << 20


def load_design(path: str | Path) -> Design:
    """Read a design file (TOML or JSON); a build's ``manifest.json`` is accepted too."""
    path = Path(path)
    raw, _ = read_input(path, limit=MAX_DESIGN_FILE_BYTES, what="design file",
                        error=DesignError)
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            raise DesignError(f"{path}: not valid JSON ({show(str(e), 80)})") from None
        if isinstance(data, dict) and "artifacts" in data:  # a build manifest
            if not isinstance(data.get("design"), dict):
                raise DesignError(f"{path}: a build manifest without its 'design' table")
            data = data["design"]
    else:
        try:
            import tomllib
        except ModuleNotFoundError:  # Python < 3.11
            import tomli as tomllib  # type: ignore[no-redef]
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as e:
            raise DesignError(f"{path}: not valid TOML ({show(str(e), 80)})") from None
    return Design.from_dict(data, source=str(path))


def preset(name: str) -> Design:
    if name not in PRESETS:
        raise DesignError(f"preset={show(name)} must be one of {', '.join(PRESETS)}")
    return Design(**PRESETS[name])
