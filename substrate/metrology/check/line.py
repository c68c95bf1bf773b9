"""One line scan measured (:func:`measure_line`) and judged (:func:`judge_line`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import OptionError, ScanCorrupt
from ...model.design import Design, Tolerances
from ...model.polarity import Polarity
from ..scan import Scan
from .decision import worst
from .fitting import bin_average
from .judging import judge_dimple, settle_hint, summary_reasons
from .lattice import number, place_on_lattice
from .measure import (
    choose_polarity,
    find_candidates,
    judge_land,
    land_mask,
    level,
    measure_dimples,
    rotate_and_form,
)
from .offsets import abs_range, consensus_offsets, offset_ranges
from .params import DEFAULTS, FIT, CheckOptions
from .result import CheckResult, DimpleResult, LevelledProfile, PolarityChoice

__all__ = ["LineMeasurement", "check_scan", "judge_line", "measure_line"]

Progress = Callable[[str], None]


def _tip_radius(
    scan: Scan, tip_radius_um: float | None, radius_mm: float
) -> tuple[float | None, str]:
    """(stylus tip radius in um or None, where it came from: option, file or none)."""
    src = "option" if tip_radius_um is not None else ("file" if scan.tip_radius_um else "none")
    tip_um = tip_radius_um if tip_radius_um is not None else scan.tip_radius_um
    if tip_um is not None and not (math.isfinite(tip_um) and 0 <= tip_um * 1e-3 < radius_mm):
        raise OptionError(f"tip-radius-um={tip_um:g} must be >= 0 and below the sphere radius")
    return tip_um, src


@dataclass
class LineMeasurement:
    """One line measured, before its dimples are judged (what several scans share)."""

    scan: Scan
    design: Design
    tol: Tolerances
    opts: CheckOptions
    dimples: list[DimpleResult]
    skipped: list[dict[str, Any]]
    leveling: dict[str, Any]
    polarity: Polarity
    polarity_source: str
    reasons: list[str]
    notes: list[str]
    scan_info: dict[str, Any]
    profile: LevelledProfile
    level_at: Callable[[float], float] = field(repr=False, default=lambda x: 0.0)
    plate_form: dict[str, Any] | None = None
    land: dict[str, Any] | None = None


def _refuse_unfit(scan: Scan, design: Design) -> str | None:
    """Why this scan cannot be checked against the design (None: it can)."""
    w, h = design.size_mm or (0.0, 0.0)
    diag = math.hypot(w, h)
    if scan.length_mm > 2 * diag + 10:
        raise ScanCorrupt(
            f"{scan.source}: the scan spans {scan.length_mm:.4g} mm, more than twice the "
            f"plate's diagonal ({diag:.0f} mm): the x unit is wrong (pass --x-unit)"
        )
    a = design.cap.rim_radius_mm
    if scan.step_mm > a / 5:
        return (f"its step {scan.step_mm * 1e3:.3g} um is too coarse to resolve a dimple "
                f"{2 * a:g} mm across")
    if scan.length_mm < a:
        return f"it is {scan.length_mm * 1e3:.3g} um long, shorter than one dimple"
    return None


def measure_line(
    scan: Scan,
    design: Design,
    *,
    polarity: PolarityChoice = "auto",
    tip_radius_um: float | None = None,
    tolerances: Tolerances | None = None,
    options: CheckOptions | None = None,
    progress: Progress | None = None,
) -> LineMeasurement:
    """Level the line, find its dimples and fit each section (see :func:`check_scan`)."""
    tol = tolerances or design.tolerances
    opts = options or DEFAULTS
    x = np.asarray(scan.x_mm, float)
    z_mm = np.asarray(scan.z_um, float) * 1e-3
    tip_um, tip_src = _tip_radius(scan, tip_radius_um, design.cap.radius_mm)
    r_tip = (tip_um or 0.0) * 1e-3
    step = float(np.median(np.diff(x)))
    info = {"format": scan.format, "points": scan.points, "tip_radius_um": tip_um,
            "tip_radius_source": tip_src, "length_mm": scan.length_mm, "step_mm": step,
            "source": scan.source, "notes": list(scan.notes)}
    why = _refuse_unfit(scan, design)
    if why is not None:
        return _nothing(scan, design, tol, opts, info, why)
    notes: list[str] = []
    if progress and scan.points > 1_000_000:
        progress(f"{scan.source}: levelling {scan.points:,} points")
    bin_mm = design.cap.rim_radius_mm * FIT.finest_step_frac
    if len(x) > FIT.dense_points and step < bin_mm:
        k = int(bin_mm // step)
        x, z_mm = bin_average(x, z_mm, -(-len(x) // k))
        notes.append(f"{scan.points:,} points averaged in runs of {k} "
                     f"({k * step * 1e3:.3g} um, finer than any stylus resolves a cap)")
        step = float(np.median(np.diff(x)))
    pol, pol_src, reasons = choose_polarity(x, z_mm, design, polarity)
    sign = pol.sign
    zd = -sign * z_mm  # features point down, land on top
    if tip_um is None:
        notes.append("no stylus tip radius given (--tip-radius-um) or in the file: taken as 0")
    env, h_env, cands = find_candidates(x, zd, design)
    land = land_mask(x, h_env, cands, design, r_tip, step, pol)
    leveling, m, b = level(x, zd, land, env, sign, notes)
    frame = rotate_and_form(x, zd, land, m, b)
    land_out = judge_land(frame, cands, design, r_tip, step, sign) if (
        leveling["method"] == "land") else {"verdict": "pass", "note": "no land judged",
                                            "_defects": []}
    x, zl = frame.x, frame.zl
    if progress and scan.points > 1_000_000:
        progress(f"{scan.source}: fitting {len(cands)} sections")
    dimples, skipped = measure_dimples(frame, cands, design, r_tip, sign, step)
    u_t = opts.tip_u_mm(r_tip) if r_tip > 0 else 0.0
    for d in dimples:
        if d._section is not None:
            d._section.u_t = u_t
    lm = LineMeasurement(
        scan, design, tol, opts, dimples, skipped, leveling, pol, pol_src, reasons, notes, info,
        LevelledProfile(x=x, z_level_um=-sign * zl * 1e3, land=land, sign=sign, r_tip_mm=r_tip),
    )
    lm.level_at = _level_u(leveling, dimples)
    lm.plate_form, lm.land = frame.form.to_json(), land_out
    return lm


def _level_u(leveling: dict[str, Any], dimples: list[DimpleResult]) -> Callable[[float], float]:
    """Standard uncertainty (mm) of the land line at x: from its fit, or, levelled on the
    rims' envelope, 1.5 times the noise the sections show."""
    ub, um, xb = (leveling.get(k) for k in ("u_offset_um", "u_tilt_um_per_mm", "at_x_mm"))
    if ub is not None and math.isfinite(ub) and leveling["method"] == "land":
        return lambda x: math.hypot(ub, (x - xb) * um) * 1e-3
    noise = [float(np.std(d._fit.res[d._fit.inl])) for d in dimples if d._fit is not None]
    u = 1.5 * float(np.median(noise)) if noise else 1e-3
    return lambda x: u


def _nothing(scan: Scan, design: Design, tol: Tolerances, opts: CheckOptions,
             info: dict[str, Any], why: str) -> LineMeasurement:
    x = np.asarray(scan.x_mm, float)
    prof = LevelledProfile(x=x, z_level_um=np.asarray(scan.z_um, float),
                           land=np.zeros(len(x), bool), sign=1.0, r_tip_mm=0.0)
    lev = {"method": "none", "tilt_um_per_mm": 0.0, "offset_um": 0.0, "land_rms_um": None}
    return LineMeasurement(scan, design, tol, opts, [], [], lev, design.polarity, "design",
                           [f"the scan cannot be checked: {why}"], [], info, prof)


def _consensus(lm: LineMeasurement, sec_dimples: list[DimpleResult]) -> np.ndarray | None:
    """The line's offset at each fitted dimple if its nominal-looking dimples are nominal."""
    cap = lm.design.cap
    R0, c0 = cap.radius_mm, cap.radius_mm - cap.sag_mm
    t, e2, u_e2, nominal = [], [], [], []
    lat = lm.opts.lateral_u_pct / 100
    for d in sec_dimples:
        s = d._section
        Rs_u = math.sqrt(s.cov[0, 0] + s.u_t**2 + (s.d_lateral[0] * lat) ** 2)
        u_l = s.u_level if s.u_level is not None else lm.level_at(s.x0)
        u_c = math.sqrt(s.cov[1, 1] + s.u_t**2 + u_l**2)
        t.append(s.x0)
        e2.append((R0 - s.t) ** 2 - s.R_f**2)
        u_e2.append(2 * R0 * Rs_u)
        nominal.append(abs(s.c - c0) <= 2 * u_c + 1e-4)
    return consensus_offsets(np.array(t), np.array(e2), np.array(u_e2), np.array(nominal))


def judge_line(
    lm: LineMeasurement,
    *,
    base: np.ndarray | None = None,
    fixed: dict[int, tuple[float, float]] | None = None,
) -> CheckResult:
    """Judge every dimple of a measured line over the offsets its geometry allows.

    ``base``: signed offset of each fitted dimple's site from a stated line (mm; zeros
    without one); ``fixed``: index (among the fitted dimples, in order) -> (signed offset,
    expanded uncertainty) where a crossing line fixed the centre.
    """
    secs = [d for d in lm.dimples if d._section is not None]
    e_max = lm.opts.apex_tol_um * 1e-3
    t = np.array([d._section.x0 for d in secs])  # type: ignore[union-attr]
    base = np.zeros(len(secs)) if base is None else np.asarray(base, float)
    ranges = [abs_range(*r) for r in offset_ranges(t, base, e_max, fixed)] if secs else []
    cons = _consensus(lm, secs) if secs and not fixed else None
    doubt = False
    for i, d in enumerate(secs):
        lo, hi = ranges[i]
        if cons is not None and np.isfinite(cons[i]) and cons[i] > hi + 2e-3:
            d.notes.append(
                f"its section is that of a nominal dimple {cons[i] * 1e3:.0f} um off the apex, "
                f"and so are its neighbours': beyond the apex tolerance, which is widened here"
            )
            hi, doubt = cons[i] + 2e-3, True
        if cons is not None and np.isfinite(cons[i]):
            d.apex_offset_um = float(cons[i] * 1e3)
        s = d._section
        judge_dimple(d, lm.design, lm.tol, (lo, hi),
                     s.u_level if s.u_level is not None else lm.level_at(s.x0), lm.opts)
    dimples = list(lm.dimples)
    pitch = place_on_lattice(dimples, lm.design, lm.tol, lm.opts.lateral_u_pct / 100, doubt,
                             sampling_mm=float(lm.scan_info.get("step_mm") or 0.0))
    number(dimples)
    for d in dimples:
        d.judge()
        d.settle = settle_hint(d) if d.verdict == "inconclusive" else None
    return _result(lm, dimples, pitch)


def _result(lm: LineMeasurement, dimples: list[DimpleResult], pitch: dict[str, Any]
            ) -> CheckResult:
    reasons = list(lm.reasons) + summary_reasons(dimples, lm.skipped)
    land = dict(lm.land or {})
    reasons += [x.text() for x in land.pop("_defects", [])]
    verdicts = [d.verdict for d in dimples] + [pitch.get("verdict", "pass"),
                                               land.get("verdict", "pass")]
    if pitch.get("verdict") not in (None, "pass") and pitch.get("note"):
        reasons.append(pitch["note"])
    reasons += list(pitch.get("reasons", []))
    if lm.reasons:
        verdicts.append("fail")
    verdict = worst(verdicts) if [d for d in dimples if not d.missing] else "none"
    opts = lm.opts
    return CheckResult(
        verdict=verdict, dimples=dimples, pitch=pitch, leveling=lm.leveling,
        scan=lm.scan_info, polarity=lm.polarity, polarity_source=lm.polarity_source,
        tolerances=lm.tol, design=lm.design, reasons=reasons, notes=lm.notes,
        skipped=lm.skipped, _profile=lm.profile, plate_form=lm.plate_form, land=land or None,
        uncertainty={"k": 2.0, "apex_tol_um": opts.apex_tol_um,
                     "tip_u_um": None if opts.tip_u_um is None else opts.tip_u_um,
                     "tip_u_rule": "10 % of the tip radius" if opts.tip_u_um is None else None,
                     "lateral_u_pct": opts.lateral_u_pct, "z_u_pct": opts.z_u_pct,
                     "stage_u_um": opts.stage_u_um},
    )


def check_scan(
    scan: Scan,
    design: Design,
    *,
    polarity: PolarityChoice = "auto",
    tip_radius_um: float | None = None,
    tolerances: Tolerances | None = None,
    options: CheckOptions | None = None,
    progress: Progress | None = None,
) -> CheckResult:
    """Level, find, fit and judge every dimple a line scan crosses.

    Parameters
    ----------
    scan : the measured profile (:func:`substrate.metrology.scan.read_scan`)
    design : the design the part was built from
    polarity : "master", "substrate" or "auto" (from the profile; the design's on a tie)
    tip_radius_um : stylus tip radius; default the file's, if it gives one
    tolerances : default the design's
    options : the apex tolerance and calibration uncertainties (:class:`CheckOptions`)
    progress : called with a line of text at each step of a long check
    """
    lm = measure_line(scan, design, polarity=polarity, tip_radius_um=tip_radius_um,
                      tolerances=tolerances, options=options, progress=progress)
    return judge_line(lm)
