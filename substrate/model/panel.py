"""Panels: N x M copies of one part on one sheet (or wafer), with saw streets between them.

A design file describes one part; its optional ``[panel]`` table turns it into a panel::

    [panel]
    rows = 2              # copies along y (whole number >= 1)
    columns = 3           # copies along x (whole number >= 1)
    street_mm = 1.0       # saw street between neighbouring parts, at least (mm, >= 0)
    border_mm = 6.0       # panel margin outside the parts; holds the panel marks (mm, > 0)
    serial_prefix = "A7"  # optional; part serials are "<prefix>-P01" ... (default: the name)
    [panel.sheet]         # optional: an outline table (substrate.model.outline) for the
    shape = "wafer"       # sheet; default the rectangle of the parts plus the border
    diameter_mm = 100

Placement. Part ``K`` (``P01`` at the lower left, numbered along x, then up the rows) has its
bounding box's lower-left corner at ``offset`` on the sheet. The step from part to part is
the part's size plus the street, rounded *up* to a period of the lattice: with rows along x
(``lattice_angle_deg = 0``) the x step is a whole number of pitches and the y step a whole
number of ``sqrt(3) * pitch`` (two rows); at 90 deg the two are swapped. Every part then holds
the same lattice phase relative to its own outline: the parts are identical, and the panel's
dimples are one lattice with gaps (the union of the parts' lattices, moved to their places).
The street as built (step less part size) is the street asked for, or wider.

On a given sheet the block of parts is centred on the sheet's bounding box, and every part's
box must keep ``border_mm`` inside the sheet outline; otherwise the sheet is refused with the
size that would hold the parts.

Panel coordinates are the sheet's: mm from the lower-left corner of its bounding box. Part
coordinates of part ``K`` are panel coordinates less its ``offset``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DesignError, OptionError
from .constants import TOL
from .lattice import Lattice
from .limits import MAX_DESIGN_DIMPLES, check_number, show
from .outline import Outline, box_edge_points, outline_from, rectangle, scaled_spec

__all__ = ["Panel", "Placement", "panel_from", "setup_panel", "choose_part", "PANEL_KEYS",
           "MAX_PANEL_PARTS"]

PANEL_KEYS = ("rows", "columns", "street_mm", "border_mm", "serial_prefix", "sheet")
#: no panel holds more parts than this (each has its own marks and mask artwork)
MAX_PANEL_PARTS = 999
_SERIAL_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,59}")
#: points per mm along each part box edge tested against a non-rectangular sheet
_EDGE_SAMPLES_PER_MM = 2.0


@dataclass(frozen=True)
class Placement:
    """One part on the panel: ``id`` (``P01``...), its serial, row and column (from 0 at the
    lower left), ``offset`` (panel position of the part's origin) and ``bbox`` (its box in
    panel coordinates, x0, y0, x1, y1), all mm."""

    id: str
    serial: str
    row: int
    column: int
    offset: tuple[float, float]
    bbox: tuple[float, float, float, float]

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "serial": self.serial, "row": self.row, "column": self.column,
                "offset_mm": list(self.offset), "bbox_mm": list(self.bbox)}


@dataclass(frozen=True, eq=False)
class Panel:
    """The placements of a panel of ``part`` (a validated, panel-free design)."""

    spec: dict
    part: Any  # Design (not imported: design.py imports this module)
    rows: int
    columns: int
    street_mm: float
    border_mm: float
    serial_prefix: str
    sheet: Outline
    #: the sheet as given ([panel.sheet]); None: the rectangle of the parts plus the border
    sheet_given: bool
    step_mm: tuple[float, float]
    parts: tuple[Placement, ...]

    def __len__(self) -> int:
        return len(self.parts)

    def to_dict(self) -> dict[str, Any]:
        """The ``[panel]`` table as given (so that a saved file reloads to the same panel)."""
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in self.spec.items()}

    @property
    def street_built_mm(self) -> tuple[float, float]:
        w, h = self.part.size_mm
        return (self.step_mm[0] - w, self.step_mm[1] - h)

    @property
    def block_bbox(self) -> tuple[float, float, float, float]:
        """The box round all the parts (panel coordinates, mm)."""
        x0, y0 = self.parts[0].bbox[:2]
        x1, y1 = self.parts[-1].bbox[2:]
        return (x0, y0, x1, y1)

    def part_by(self, key: Any) -> Placement:
        """A part by its id (``P03``) or its number (``3``, from 1)."""
        text = str(key).strip()
        for p in self.parts:
            if text in (p.id, p.serial) or (text.isdigit() and int(text) == int(p.id[1:])):
                return p
        ids = f"{self.parts[0].id} .. {self.parts[-1].id}"
        raise OptionError(f"part={show(key)} is not on this panel: give a number 1 .. "
                          f"{len(self.parts)} or an id {ids}")

    def lattice(self) -> Lattice:
        """The union of the parts' lattices, moved to their places: one lattice (one origin
        and basis) with gaps, sorted by row then along the row."""
        lat = self.part.lattice
        origin = lat.origin + np.asarray(self.parts[0].offset)
        base = Lattice(lat.pitch_mm, lat.angle_deg, origin, np.zeros((0, 2), np.int64),
                       np.zeros((0, 2)))
        inv = np.linalg.inv(base.basis)
        axial = []
        for p in self.parts:
            d = (np.asarray(p.offset) - self.parts[0].offset) @ inv
            q = np.round(d).astype(np.int64)
            if np.abs(d - q).max() > 1e-6:  # the step is a lattice period by construction
                raise AssertionError(f"part {p.id} is off the lattice by {d - q}")
            axial.append(lat.axial + q)
        ax = np.concatenate(axial) if axial else np.zeros((0, 2), np.int64)
        order = np.lexsort((ax[:, 0], ax[:, 1]))
        ax = ax[order]
        return Lattice(lat.pitch_mm, lat.angle_deg, origin, ax, base.position(ax))

    def scaled_spec(self, k: float) -> dict:
        """The ``[panel]`` table with every length ``k`` times larger."""
        out = dict(self.spec)
        for key in ("street_mm", "border_mm"):
            if key in out:
                out[key] = out[key] * k
        if "sheet" in out:
            out["sheet"] = scaled_spec(out["sheet"], k)
        return out

    def facts(self) -> dict[str, Any]:
        """The manifest's ``panel`` entry."""
        p = self.part
        px, py = _periods(p)
        return {
            "rows": self.rows, "columns": self.columns, "parts": len(self.parts),
            "part_size_mm": list(p.size_mm),
            "street_mm": {"asked": self.street_mm, "built_x": self.street_built_mm[0],
                          "built_y": self.street_built_mm[1]},
            "border_mm": self.border_mm,
            "part_step_mm": list(self.step_mm),
            "step_rounding": (f"part size + street rounded up to a lattice period: x to a "
                              f"multiple of {px:.6g} mm, y of {py:.6g} mm (lattice angle "
                              f"{p.lattice_angle_deg:g} deg), so every part holds the same "
                              "lattice phase and the panel's dimples are one lattice"),
            "sheet": dict(self.sheet.spec) if self.sheet_given else
            {"shape": "rectangle", "size_mm": list(self.sheet.plate_size),
             "note": "default: the parts plus the border"},
            "sheet_size_mm": list(self.sheet.plate_size),
            "block_bbox_mm": list(self.block_bbox),
            "dimples_per_part": p.dimple_count,
            "coordinates": "panel: mm from the sheet's lower-left corner; part K: panel less "
                           "its offset_mm",
        }


def _periods(part: Any) -> tuple[float, float]:
    p = part.pitch_mm
    return (p, math.sqrt(3) * p) if part.lattice_angle_deg == 0 else (math.sqrt(3) * p, p)


def _whole(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_PANEL_PARTS:
        raise DesignError(f"panel.{name}={show(v)} must be a whole number in 1 .. "
                          f"{MAX_PANEL_PARTS}")
    return v


def panel_from(spec: Any, part: Any) -> Panel:
    """Validate a ``[panel]`` table and place the copies of ``part`` (a validated design)."""
    if not isinstance(spec, dict):
        raise DesignError("panel must be a table ([panel] in TOML) with rows and columns")
    unknown = sorted(set(spec) - set(PANEL_KEYS))
    if unknown:
        raise DesignError(f"panel: unknown key {', '.join(map(repr, unknown))}; known keys are "
                          f"{', '.join(PANEL_KEYS)}")
    for k in ("rows", "columns"):
        if k not in spec:
            raise DesignError(f"panel: {k} is required (a whole number >= 1)")
    rows, cols = _whole("rows", spec["rows"]), _whole("columns", spec["columns"])
    if rows * cols > MAX_PANEL_PARTS:
        raise DesignError(f"panel: rows x columns = {rows * cols} parts; a panel holds at most "
                          f"{MAX_PANEL_PARTS}")
    street = check_number("panel.street_mm", spec.get("street_mm", 0.0), allow_zero=True)
    border = check_number("panel.border_mm", spec.get("border_mm", part.margin_mm))
    prefix = spec.get("serial_prefix", part.name)
    if not isinstance(prefix, str) or not _SERIAL_RE.fullmatch(prefix):
        raise DesignError(f"panel.serial_prefix={show(prefix)} must be 1-60 letters, digits, "
                          "'.', '_' or '-', starting with a letter or digit")
    n = rows * cols * part.estimated_dimples
    if n > MAX_DESIGN_DIMPLES:
        raise DesignError(f"panel: {rows} x {cols} parts of about {part.estimated_dimples:.3g} "
                          f"dimples hold about {n:.3g}; a design holds at most "
                          f"{MAX_DESIGN_DIMPLES:,} (fewer parts, or tiles)")
    w, h = part.size_mm
    px, py = _periods(part)
    eps = TOL.length_mm
    sx = math.ceil((w + street) / px - eps) * px
    sy = math.ceil((h + street) / py - eps) * py
    bw, bh = (cols - 1) * sx + w, (rows - 1) * sy + h
    if "sheet" in spec:
        sheet = outline_from(spec["sheet"], what="panel.sheet", plate=True)
        x0, y0, x1, y1 = sheet.bbox
        start = ((x0 + x1 - bw) / 2, (y0 + y1 - bh) / 2)
    else:
        sheet = rectangle(bw + 2 * border, bh + 2 * border)
        start = (border, border)
    parts = []
    width = max(2, len(str(rows * cols)))
    for r in range(rows):
        for c in range(cols):
            k = r * cols + c + 1
            ox, oy = start[0] + c * sx, start[1] + r * sy
            pid = f"P{k:0{width}d}"
            parts.append(Placement(pid, f"{prefix}-{pid}", r, c, (ox, oy),
                                   (ox, oy, ox + w, oy + h)))
    panel = Panel(dict(spec), part, rows, cols, street, border, prefix, sheet, "sheet" in spec,
                  (sx, sy), tuple(parts))
    if "sheet" in spec:
        _check_sheet(panel, bw, bh)
    return panel


def _check_sheet(panel: Panel, bw: float, bh: float) -> None:
    """Every part box keeps ``border_mm`` inside the sheet outline."""
    sheet, b = panel.sheet, panel.border_mm
    pts = [box_edge_points(p.bbox, 1 / _EDGE_SAMPLES_PER_MM) for p in panel.parts]
    worst = float(sheet.signed_distance(np.concatenate(pts)).max())
    if worst <= -b + TOL.length_mm:
        return
    x0, y0, x1, y1 = sheet.bbox
    if sheet.kind is not None and sheet.kind.round:
        need = 2 * (math.hypot(bw / 2, bh / 2) + b)
        size = f"a diameter of at least {need:.4g} mm"
    else:
        size = f"at least {bw + 2 * b:.4g} x {bh + 2 * b:.4g} mm"
    raise DesignError(
        f"panel.sheet: the {sheet.shape} {x1 - x0:g} x {y1 - y0:g} mm cannot hold "
        f"{panel.rows} x {panel.columns} parts ({bw:.4g} x {bh:.4g} mm with the streets) "
        f"with border_mm={b:g} (the nearest part box is {-worst:.3g} mm inside its edge); "
        f"it needs {size}")


def setup_panel(design: Any) -> None:
    """``Design.__post_init__`` of a design with a ``[panel]`` table: the fields are
    validated as the part first (kept as ``design.panel.part``), then the plate becomes the
    sheet. The part's own fields are what ``to_dict`` writes."""
    if isinstance(design.panel, Panel):  # a copy of a panel design: its part as it was
        part, spec = design.panel.part, design.panel.spec  # (Design.replace changes fields)
    else:
        given = {f.name: getattr(design, f.name) for f in dataclasses.fields(design)
                 if f.name != "panel"}
        part, spec = type(design)(**given), design.panel
    panel = panel_from(spec, part)
    for f in dataclasses.fields(design):
        object.__setattr__(design, f.name, getattr(part, f.name))
    sheet = panel.sheet
    changes = {"panel": panel, "size_mm": sheet.plate_size, "rows": None, "columns": None,
               "outline": sheet if panel.sheet_given else None, "field_outline": None,
               "keep_outs": (), "lattice_origin_mm": None}
    for k, v in changes.items():
        object.__setattr__(design, k, v)


def choose_part(design: Any, key: Any) -> tuple[Any, Placement | None]:
    """The design a scan of one part is checked against, and that part's placement: for a
    panel, part ``key`` (number or id) as its own design in its own part coordinates, named
    by its serial; a one-part panel needs no key; a plain design takes none."""
    panel = design.panel
    if panel is None:
        if key is not None:
            raise OptionError(f"--part {key}: the design {design.name!r} is one part, not a panel")
        return design, None
    if key is None:
        if len(panel) > 1:
            raise OptionError(
                f"the design {design.name!r} is a panel of {len(panel)} parts: give --part K "
                f"(1 .. {len(panel)} or {panel.parts[0].id} .. {panel.parts[-1].id}) for the "
                "part the scan is of")
        key = 1
    p = panel.part_by(key)
    return design.part.replace(name=p.serial), p
