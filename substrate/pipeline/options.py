"""What a build is asked for besides the design: one frozen, validated value."""

from __future__ import annotations

from dataclasses import dataclass, field

from registration.fiducials import place_fiducials
from registration.mask import MaskOptions, mask_artwork

from ..errors import OptionError
from ..export.heightmap import check_pixel_um
from ..export.stl import check_stl_tolerance
from ..model.constants import TOL
from ..model.design import Design
from ..model.polarity import POLARITIES, Polarity

__all__ = ["BuildOptions", "FORMATS"]

#: CAD formats a build can write
FORMATS = ("step", "stl")


@dataclass(frozen=True, kw_only=True)
class BuildOptions:
    """Options of ``substrate build``; field checks run on construction, checks against a
    design in :meth:`check`, both before anything is written."""

    #: polarities whose CAD and references are written, master first
    polarities: tuple[str, ...] = POLARITIES
    formats: frozenset[str] = frozenset(FORMATS)
    #: STL chordal tolerance (mm), a guarantee
    stl_tolerance_mm: float = TOL.stl_chord_mm
    #: pixel pitch of the height map and sag tables; None: the default, coarsened to fit
    heightmap_pixel_um: float | None = None
    mask: MaskOptions = field(default_factory=MaskOptions)

    def __post_init__(self) -> None:
        pols = tuple(Polarity.parse(p).value for p in self.polarities)
        if not pols:
            raise OptionError("polarities=() must name master, substrate or both")
        object.__setattr__(self, "polarities", pols)
        formats = frozenset(f.strip().lower() for f in self.formats)
        bad = sorted(formats - set(FORMATS))
        if bad:
            raise OptionError(f"formats={','.join(bad)} must be among {','.join(FORMATS)}")
        object.__setattr__(self, "formats", formats)
        if not (self.stl_tolerance_mm > 0):
            raise OptionError(f"stl-tolerance-um={self.stl_tolerance_mm * 1e3:g} must be > 0")

    def check(self, design: Design) -> None:
        """Refuse options the design cannot honour, and marks, text or meshes that do not fit:
        every check a stage would make, run before the first file is written."""
        fids = place_fiducials(design)  # raises DesignError naming the margin and the rule
        if self.stl_tolerance_mm < design.cap.sag_mm * 1e-5:
            raise OptionError(
                f"stl-tolerance-um={self.stl_tolerance_mm * 1e3:g} must be >= "
                f"{design.cap.sag_mm * 1e-2:.3g} um (1e-5 of the sag): finer meshes exceed "
                "float32 STL"
            )
        if "stl" in self.formats:
            check_stl_tolerance(design, self.stl_tolerance_mm)
        check_pixel_um(design, self.heightmap_pixel_um)
        m = self.mask
        mask_artwork(design, fids, toner_side=m.toner_side, scale_x=m.scale_x,
                     scale_y=m.scale_y, polarity=m.polarity, lattice=m.lattice)

    @property
    def shown_polarity(self) -> str:
        """The polarity height maps and previews show: the master when built, else the first."""
        return "master" if "master" in self.polarities else self.polarities[0]
