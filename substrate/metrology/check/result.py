"""What a check finds: per dimple (:class:`DimpleResult`) and for the scan
(:class:`CheckResult`), with their JSON form and the command's exit code."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ...model.design import Design, Tolerances
from ...model.polarity import Polarity
from .decision import Measured, Verdict, worst

__all__ = [
    "EXIT",
    "Outcome",
    "PolarityChoice",
    "CheckResult",
    "overall_exit",
    "overall_verdict",
    "DimpleResult",
    "LevelledProfile",
    "Section",
    "SectionFit",
    "round7",
]

#: a check's outcome: its verdict, or ``none`` (nothing was checked, the input does not fit)
Outcome = Literal[Verdict, "none"]
#: outcome -> exit code
EXIT: dict[Outcome, int] = {"pass": 0, "fail": 1, "inconclusive": 3, "none": 2}
#: the polarity a check is asked to judge against: one, or "auto" (the one the scan shows)
PolarityChoice = Polarity | Literal["auto"]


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
class Section:
    """What one line determines of one dimple (mm): the traced circle's radius ``R_f`` and
    centre height ``zc_f`` above the land with their covariance (fit, levelling, lateral
    scale), the tip offset ``t`` (R = sqrt(R_f^2 + e^2) + t, c = zc_f + t) and its
    uncertainty. The line's distance e from the apex is what it does not show."""

    x0: float
    R_f: float
    zc_f: float
    cov: np.ndarray  # (2, 2) of (R_f, zc_f)
    budget_R: dict[str, float]  # standard uncertainty of R_f by source
    budget_zc: dict[str, float]
    t: float
    u_t: float
    u_x0: float
    n_eff: float
    #: change of (R_f, zc_f, x0) per unit relative error of the lateral scale
    d_lateral: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: standard uncertainty of the dimple's own land reference at x0 (None: the line's)
    u_level: float | None = None
    #: why the dimple has no reference of its own (its sag is then not decided)
    no_reference: str | None = None

    def radius(self, e: float) -> float:
        return math.sqrt(self.R_f**2 + e * e) + self.t

    def sag(self, e: float) -> float:
        return math.sqrt(self.R_f**2 + e * e) - self.zc_f

    @property
    def c(self) -> float:
        """Height of the sphere centre above the land (R - sag), whatever e is."""
        return self.zc_f + self.t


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
    verdict: Verdict = "pass"
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    settle: str | None = None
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
    apex_offset_um: float | None = None
    apex_offset_range_um: list[float] | None = None
    lattice_n: int | None = None
    position_um: float | None = None
    lighting_deg: float | None = None
    points: int = 0
    outliers: int = 0
    missing: bool = False
    y_mm: float | None = None
    aperture_fraction: float | None = None
    scans: list[int] = field(default_factory=list)
    quantities: dict[str, Measured] = field(default_factory=dict)
    #: local defects found on it (:class:`.defects.Defect`; in JSON as ``defects``) and the
    #: instrument spikes dropped from it (:class:`.defects.Spikes`; ``spikes``)
    _defects: list[Any] = field(default_factory=list, repr=False)
    _spikes: Any = field(default=None, repr=False)
    # for the report and the combination of scans (not in JSON)
    _fit: SectionFit | None = field(default=None, repr=False)
    _section: Section | None = field(default=None, repr=False)
    _resmap: tuple[np.ndarray, float] | None = field(default=None, repr=False)  # um, px mm

    def fail(self, reason: str) -> None:
        """A fault proven without a measured value (missing, not a cap, ...)."""
        self.verdict = "fail"
        self.reasons.append(reason)

    def judge(self) -> None:
        """The dimple's verdict from its quantities, its local defects and the spikes
        dropped from it (a proven fault stays)."""
        verdicts = [q.verdict for q in self.quantities.values()]
        verdicts += [x.verdict for x in self._defects]
        if self._spikes is not None and self._spikes.over_bound:
            verdicts.append("inconclusive")
        if self.verdict != "fail":
            self.verdict = worst(verdicts) if verdicts else self.verdict

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name.startswith("_") or f.name == "quantities":
                continue
            v = getattr(self, f.name)
            out[f.name] = (
                round7(v) if isinstance(v, float) else (list(v) if isinstance(v, list) else v)
            )
        for name, q in self.quantities.items():
            out[name] = q.to_json()
        out["defects"] = [x.to_json() for x in self._defects]
        out["spikes"] = self._spikes.to_json() if self._spikes is not None else None
        return out


@dataclass
class CheckResult:
    verdict: Outcome
    dimples: list[DimpleResult]
    pitch: dict[str, Any]
    leveling: dict[str, Any]
    scan: dict[str, Any]
    polarity: Polarity
    polarity_source: str
    tolerances: Tolerances
    design: Design
    reasons: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)
    uncertainty: dict[str, Any] = field(default_factory=dict)
    kind: str = "line"
    partial: list[dict[str, Any]] = field(default_factory=list)
    #: areal maps: the fiducial marks found and the registration they gave (None: the
    #: design has no marks, or a line scan)
    fiducials: dict[str, Any] | None = None
    #: the plate's form over the scanned area (bow, warp: PV and low-order terms)
    plate_form: dict[str, Any] | None = None
    #: the land judged against the order's land flatness: limit, points, defects, verdict
    land: dict[str, Any] | None = None
    _profile: LevelledProfile | None = field(default=None, repr=False)
    #: areal maps: the plate's form less its plane (um, downsampled, the overview's extent)
    _form_map: np.ndarray | None = field(default=None, repr=False)
    _overview: tuple[np.ndarray, tuple[float, float, float, float]] | None = field(
        default=None, repr=False)  # levelled map (um, downsampled) and its part extent

    @property
    def checked_nothing(self) -> bool:
        """The scan crosses no whole dimple: nothing of the part was verified."""
        return not [d for d in self.dimples if not d.missing]

    @property
    def exit_code(self) -> int:
        """0 pass, 1 a dimple proven out of tolerance, 3 inconclusive (none proven out, some
        not proven in), 2 a scan that crosses no dimple (wrong input: verdict ``none``)."""
        if self.checked_nothing:
            return EXIT["none"]
        return EXIT.get(self.verdict, 1)

    def to_json(self) -> dict[str, Any]:
        cap = self.design.cap
        return {
            "verdict": self.verdict,
            "kind": self.kind,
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
            "uncertainty": self.uncertainty,
            "apex_tol_um": self.uncertainty.get("apex_tol_um"),
            "dimples": [d.to_json() for d in self.dimples],
            "pitch": _jsonable(self.pitch),
            "leveling": self.leveling,
            "scan": self.scan,
            "skipped": self.skipped,
            "partial": self.partial,
            "fiducials": self.fiducials,
            "plate_form": self.plate_form,
            "land": self.land,
            "notes": self.notes,
        }


def overall_verdict(results: list[CheckResult]) -> Outcome:
    """The verdict of several results: the worst of those that checked something, ``none``
    when none did."""
    checked = [r.verdict for r in results if not r.checked_nothing]
    return worst(checked) if checked else "none"


def overall_exit(results: list[CheckResult]) -> int:
    """The command's exit code for its results (the one rule: :attr:`CheckResult.exit_code`
    of their overall verdict)."""
    return EXIT[overall_verdict(results)]


def _jsonable(d: Any) -> Any:
    if isinstance(d, Measured):
        return d.to_json()
    if isinstance(d, dict):
        return {k: _jsonable(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_jsonable(v) for v in d]
    return d
