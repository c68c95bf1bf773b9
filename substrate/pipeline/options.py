"""What a build is asked for besides the design: one frozen, validated value."""

from __future__ import annotations

from dataclasses import dataclass, field

from registration.fiducials import place_fiducials
from registration.mask import MaskOptions
from registration.panel_mask import check_artwork

from ..errors import OptionError
from ..export import WRITERS
from ..export.gds_levels import DEFAULT_LEVELS, LevelMap, check_levels, check_levels_tolerance
from ..export.heightmap import check_pixel_um
from ..export.stl_vertices import PLACEMENTS, Placement
from ..model.constants import TOL
from ..model.design import Design
from ..model.polarity import POLARITIES, Polarity
from ..model.route import check_route
from ..reflectance.options import ReflectanceOptions

__all__ = ["BuildOptions", "FORMATS", "LARGE", "estimate", "large_help",
           "over_large"]

#: CAD formats a build can write (``--formats``): the registry's names, in its order
FORMATS = tuple(WRITERS)
#: a build larger than this is refused unless ``allow_large`` (``--allow-large``): an A4 sheet
#: of 1.0 mm dimples is 61,000 dimples, a 2.4 GB STL per polarity and a 170 MB STEP; the
#: bytes of one file per format, from its :class:`~substrate.export.CadFormat`
LARGE = {"dimples": 1_000_000, **{f"{n}_bytes": w.max_bytes for n, w in WRITERS.items()
                                  if w.max_bytes is not None}}


def large_help(what: str = "build") -> str:
    """The ``--allow-large`` help, naming the caps of :data:`LARGE`."""
    caps = [f"{LARGE['dimples']:,} dimples"] + [
        f"{LARGE[k] / 1e9:g} GB {k[:-6].upper()}" for k in LARGE if k != "dimples"]
    return f"{what} past the size caps ({', '.join(caps)})"


def estimate(design: Design, options: object) -> dict[str, float]:
    """Dimples, and bytes of one file of each CAD format (``<format>_bytes``) as ``options``
    (a :class:`BuildOptions` or a tile job) would write it, before anything is built."""
    return {"dimples": design.estimated_dimples,
            **{f"{n}_bytes": w.estimate_bytes(design, options) for n, w in WRITERS.items()
               if w.estimate_bytes is not None}}


def over_large(estimate: dict[str, float], formats: frozenset[str]) -> str | None:
    """The first cap of :data:`LARGE` the ``estimate`` (:meth:`BuildOptions.estimate`) of a
    build writing ``formats`` exceeds, or None."""
    for key, limit in LARGE.items():
        if (key == "dimples" or key[:-6] in formats) and estimate[key] > limit:
            return key
    return None


@dataclass(frozen=True, kw_only=True)
class BuildOptions:
    """Options of ``substrate build``; field checks run on construction, checks against a
    design in :meth:`check`, both before anything is written."""

    #: polarities whose CAD and references are written, master first
    polarities: tuple[Polarity, ...] = POLARITIES
    formats: frozenset[str] = frozenset(FORMATS)
    #: STL chordal tolerance (mm), a guarantee
    stl_tolerance_mm: float = TOL.stl_chord_mm
    #: cap vertices on the sphere ("inscribed") or centring the chordal error ("centred")
    stl_vertices: Placement = "inscribed"
    #: pixel pitch of the height map and sag tables; None: the default, coarsened to fit
    heightmap_pixel_um: float | None = None
    mask: MaskOptions = field(default_factory=MaskOptions)
    #: lift the caps of :data:`LARGE` (dimples, STL and STEP bytes) for a machine that has room
    allow_large: bool = False
    #: print this reflectance function as the film over the dimples (``--reflectance``)
    reflectance: ReflectanceOptions | None = None
    #: height levels of the grayscale GDSII (None: from the form tolerance), and whether a
    #: level is a datatype or a layer
    gds_levels: int | None = DEFAULT_LEVELS
    gds_level_map: LevelMap = "datatype"
    #: how the command line derived the design (e.g. a coupon's margin), for the manifest
    design_notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        pols = tuple(Polarity.parse(p) for p in self.polarities)
        if not pols:
            raise OptionError("polarities=() must name master, substrate or both")
        object.__setattr__(self, "polarities", pols)
        formats = frozenset(f.strip().lower() for f in self.formats)
        bad = sorted(formats - set(WRITERS))
        if bad:
            raise OptionError(f"formats={','.join(bad)} must be among {','.join(WRITERS)}")
        if not formats:
            raise OptionError(f"formats={','.join(self.formats)!r} must name at least one of "
                              f"{', '.join(WRITERS)} (a build without CAD orders nothing)")
        object.__setattr__(self, "formats", formats)
        if not (self.stl_tolerance_mm > 0):
            raise OptionError(f"stl-tolerance-um={self.stl_tolerance_mm * 1e3:g} must be > 0")
        check_levels(self.gds_levels, self.gds_level_map)
        if self.stl_vertices not in PLACEMENTS:
            raise OptionError(f"stl-vertices={self.stl_vertices!r} must be one of "
                              f"{', '.join(PLACEMENTS)}")

    def check(self, design: Design) -> None:
        """Refuse options the design cannot honour, and marks, text or meshes that do not fit:
        every check a stage would make, run before the first file is written."""
        self._check_size(design)
        fids = place_fiducials(design)  # raises DesignError naming the margin and the rule
        if self.stl_tolerance_mm < design.cap.sag_mm * 1e-5:
            raise OptionError(
                f"stl-tolerance-um={self.stl_tolerance_mm * 1e3:g} must be >= "
                f"{design.cap.sag_mm * 1e-2:.3g} um (1e-5 of the sag): finer meshes exceed "
                "float32 STL"
            )
        for name in self.formats:
            WRITERS[name].check(design, self)
        check_pixel_um(design, self.heightmap_pixel_um)
        for pol in self.polarities:  # the master at its as-made scale
            k = design.order.scale(0) if pol == Polarity.MASTER else 1.0
            check_levels_tolerance(design.scaled(k), self.gds_levels)
        check_route(design)
        m = self.mask
        check_artwork(design, fids, m)
        if self.reflectance is not None:
            self.reflectance.check(design, m.polarity, m.lattice)

    def estimate(self, design: Design) -> dict[str, float]:
        """Dimples, and bytes of one file of each CAD format, before anything is built."""
        return estimate(design, self)

    def _check_size(self, design: Design) -> None:
        sag_um = design.cap.sag_mm * 1e3
        if self.stl_tolerance_mm * 1e3 > sag_um / 2:
            raise OptionError(f"stl-tolerance-um={self.stl_tolerance_mm * 1e3:g} must be <= "
                              f"{sag_um / 2:.4g} um (half the sag): a coarser mesh is no cap")
        if self.allow_large:
            return
        est = self.estimate(design)  # before anything builds the lattice
        key = over_large(est, self.formats)
        if key is not None:
            limit = LARGE[key]
            what = (f"about {est[key]:,.0f} dimples" if key == "dimples"
                    else f"a {key[:-6].upper()} of about {est[key] / 1e9:.3g} GB per polarity")
            cap = f"{limit:,.0f}" if key == "dimples" else f"{limit / 1e9:g} GB"
            raise OptionError(f"this build would write {what} (limit {cap}); pass "
                              "--allow-large to build it anyway, or split the sheet")

    @property
    def shown_polarity(self) -> Polarity:
        """The polarity height maps and previews show: the master when built, else the first."""
        return Polarity.MASTER if Polarity.MASTER in self.polarities else self.polarities[0]
