"""What a check finds: per dimple (:class:`DimpleResult`) and for the scan
(:class:`CheckResult`), with their JSON form and the command's exit code."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...model.design import Design, Tolerances

__all__ = ["CheckResult", "DimpleResult", "LevelledProfile", "SectionFit", "round7"]


def round7(v: float, digits: int = 7) -> float:
    """``v`` to ``digits`` significant digits, as the JSON gives it."""
    return float(f"{v:.{digits}g}") if math.isfinite(v) else v


@dataclass
class SectionFit:
    """The circle fitted inside a dimple's rim band (levelled, features-down frame; mm)."""

    x: np.ndarray  # positions inside the rim band
    res: np.ndarray  # residuals to the circle
    inl: np.ndarray  # inliers of the fit
    x0: float
    zc: float
    R: float
    band: float  # left out at each rim
    half_chord: float

    @property
    def res_um(self) -> np.ndarray:
        return self.res * 1e3


@dataclass
class LevelledProfile:
    """The scan as the check saw it, for the report."""

    x: np.ndarray  # mm
    z_level_um: np.ndarray  # levelled, in the scan's own orientation
    land: np.ndarray  # points the levelling used
    sign: float  # +1 features standing up (master), -1 cut in (substrate)
    r_tip_mm: float


@dataclass
class DimpleResult:
    index: int
    x_mm: float
    verdict: str = "pass"
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    radius_mm: float | None = None
    sag_um: float | None = None
    width_mm: float | None = None
    diameter_mm: float | None = None
    form_rms_um: float | None = None
    form_pv_um: float | None = None
    radius_dev_pct: float | None = None
    sag_dev_um: float | None = None
    section_radius_mm: float | None = None
    section_sag_um: float | None = None
    apex_offset_mm: float = 0.0
    own_offset_mm: float = 0.0
    lattice_n: int | None = None
    lattice_error_um: float | None = None
    lighting_deg: float | None = None
    points: int = 0
    outliers: int = 0
    missing: bool = False
    # for the report (not in JSON)
    _fit: SectionFit | None = field(default=None, repr=False)

    def fail(self, reason: str) -> None:
        self.verdict = "fail"
        self.reasons.append(reason)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name.startswith("_"):
                continue
            v = getattr(self, f.name)
            out[f.name] = (
                round7(v) if isinstance(v, float) else (list(v) if isinstance(v, list) else v)
            )
        return out


@dataclass
class CheckResult:
    verdict: str
    dimples: list[DimpleResult]
    pitch: dict[str, Any]
    leveling: dict[str, Any]
    scan: dict[str, Any]
    polarity: str
    polarity_source: str
    tolerances: Tolerances
    design: Design
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)
    _profile: LevelledProfile | None = field(default=None, repr=False)

    @property
    def checked_nothing(self) -> bool:
        """The scan crosses no whole dimple: nothing of the part was verified."""
        return not self.dimples

    @property
    def exit_code(self) -> int:
        """0 pass, 1 a dimple out of tolerance, 2 a scan that crosses no dimple (wrong input)."""
        if self.checked_nothing:
            return 2
        return 0 if self.verdict == "pass" else 1

    def to_json(self) -> dict[str, Any]:
        cap = self.design.cap
        return {
            "verdict": self.verdict,
            "reasons": self.reasons,
            "design": {
                "name": self.design.name,
                "radius_mm": cap.radius_mm,
                "sag_um": cap.sag_mm * 1e3,
                "diameter_mm": self.design.dimple_diameter_mm,
                "pitch_mm": self.design.pitch_mm,
            },
            "polarity": self.polarity,
            "polarity_source": self.polarity_source,
            "tolerances": dataclasses.asdict(self.tolerances),
            "dimples": [d.to_json() for d in self.dimples],
            "pitch_mm": [p["pitch_mm"] for p in self.pitch.get("pairs", [])],
            "pitch": self.pitch,
            "leveling": self.leveling,
            "scan": self.scan,
            "skipped": self.skipped,
            "notes": self.notes,
        }
