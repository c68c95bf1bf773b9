"""What a reflectance film is asked for: one frozen, validated value."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

from registration.mask import LatticeMode, TonerSide

from ..errors import ReflectanceError
from ..model.design import Design
from ..model.polarity import Polarity
from ..optics import Film
from .halftone import HALFTONES
from .raster import DeviceGrid
from .sampling import parse_fit

log = logging.getLogger(__name__)

__all__ = ["ReflectanceOptions", "MAX_ECHO_ITERATIONS"]

MAX_ECHO_ITERATIONS = 50


def _number(name: str, v: object, lo: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < lo:
        raise ReflectanceError(f"{name}={v!r} must be a finite number >= {lo:g}")
    return float(v)


@dataclass(frozen=True, kw_only=True)
class ReflectanceOptions:
    """Options of the reflectance film (``--reflectance FILE`` and its flags)."""

    #: a PTM file or an ``.lp`` image stack
    source: Path
    #: hex27, hex3, hex243 (spatial dither), threshold, or grayscale (no halftone)
    halftone: str = "hex27"
    #: Algorithm 1's iterations K (0: no echo reduction)
    echo_iterations: int = 4
    #: the printer's resolution
    dpi: int = 1200
    #: fit, fill, or the size of an image pixel in mm
    fit: str = "fit"
    #: film samples per dimple side (the seed's 32)
    samples: int = 32
    #: film thickness: the ink sits on its top face when the toner side is up (um)
    film_um: float = 100.0
    #: air gap between the rim plane and the film (um)
    gap_um: float = 0.0
    #: also simulate the part and the film and write the error report and pictures
    simulate: bool = False
    #: simulated frames over the 90 deg arc
    frames: int = 20
    #: the printer model of the ``as_printed`` simulation: toner spread at each edge (um) and
    #: the film's shift against the part along x (um); stated defaults
    dot_gain_um: float = 20.0
    misregistration_um: float = 50.0
    #: read a capture whose memory estimate is above the budget (``--allow-large``)
    allow_large: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "source", Path(self.source))
        if self.halftone not in HALFTONES:
            raise ReflectanceError(f"halftone={self.halftone!r} must be one of "
                                   f"{', '.join(HALFTONES)}")
        k = self.echo_iterations
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k <= MAX_ECHO_ITERATIONS:
            raise ReflectanceError(f"echo-iterations={k!r} must be a whole number in "
                                   f"0..{MAX_ECHO_ITERATIONS}")
        DeviceGrid(self.dpi, (1.0, 1.0))  # checks the dpi
        parse_fit(self.fit)
        s = self.samples
        if isinstance(s, bool) or not isinstance(s, int) or not 2 <= s <= 256:
            raise ReflectanceError(f"film-samples={s!r} must be a whole number in 2..256")
        _number("film-um", self.film_um, 0.0)
        _number("gap-um", self.gap_um, 0.0)
        if _number("dot-gain-um", self.dot_gain_um, 0.0) > 200:
            raise ReflectanceError(f"dot-gain-um={self.dot_gain_um!r} must be at most 200")
        m = self.misregistration_um
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or abs(
                m) > 2000:
            raise ReflectanceError(f"misregistration-um={m!r} must be a number within +-2000")
        f = self.frames
        if isinstance(f, bool) or not isinstance(f, int) or not 1 <= f <= 1000:
            raise ReflectanceError(f"frames={f!r} must be a whole number in 1..1000")

    def ink(self, toner_side: TonerSide) -> Film:
        """Where the ink is: facing the dimples (toner side down) or on the film's top face."""
        thick = self.film_um * 1e-3 if toner_side == "up" else 0.0
        return Film(gap_mm=self.gap_um * 1e-3, thickness_mm=thick)

    def check(self, design: Design, polarity: Polarity, lattice: LatticeMode) -> None:
        """Refuse what the design and mask options cannot carry, before anything is written."""
        from .readers import read_reflectance

        if polarity != Polarity.SUBSTRATE:
            raise ReflectanceError(f"polarity='{polarity}': a reflectance film is laid on the "
                                   "substrate (the metalised dimples), not the master")
        if lattice != "none":
            raise ReflectanceError(f"mask-lattice={lattice!r} must be none with a reflectance "
                                   "film: the lattice layer would cover the image")
        if len(design.lattice) == 0:
            raise ReflectanceError(f"design {design.name!r} has no dimples to print on")
        px = 25.4 / self.dpi
        sample = design.dimple_diameter_mm / self.samples
        if px > sample:
            log.warning("a %g dpi pixel (%.1f um) is larger than a film sample (%.1f um): "
                        "neighbouring samples merge", self.dpi, px * 1e3, sample * 1e3)
        read_reflectance(self.source, allow_large=self.allow_large)
