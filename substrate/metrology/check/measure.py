"""From a scan and its design to measured dimples: the polarity, the candidates, the land
and its line, each dimple's section and sphere (tip and off-apex corrections)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import OptionError
from ...model.design import Design
from ...model.polarity import Polarity
from .fitting import (
    Candidate,
    candidates,
    circle_fit,
    envelope_line,
    fit_deep,
    level_line,
    line_offset_model,
    on_apex_run_width,
    rim_band,
    robust_sigma,
)
from .params import FIT
from .result import DimpleResult, SectionFit, round7

__all__ = [
    "choose_polarity",
    "correct_off_apex",
    "find_candidates",
    "land_mask",
    "level",
    "measure_dimples",
]

_LOOKS = {
    "master": "caps standing on the land (a master)",
    "substrate": "dimples cut into the land (a substrate)",
}


def _design_candidates(x: np.ndarray, r: np.ndarray, design: Design) -> list[Candidate]:
    cap = design.cap
    return candidates(x, r, cap.sag_mm, on_apex_run_width(cap.radius_mm, cap.sag_mm))


def _fit_deep(c: Candidate, x: np.ndarray, r: np.ndarray, design: Design) -> None:
    fit_deep(c, x, r, design.cap.sag_mm, design.cap.radius_mm)


def _plausible_count(x: np.ndarray, zd: np.ndarray, design: Design) -> int:
    """How many runs of the profile, this way up, look like caps of the design."""
    m, b = envelope_line(x, zd, design.pitch_mm, FIT.detect_depth_frac * design.cap.sag_mm)
    r = zd - (m * x + b)
    R0, h0 = design.cap.radius_mm, design.cap.sag_mm
    n = 0
    for c in _design_candidates(x, r, design):
        if c.kind != "dimple":
            continue
        _fit_deep(c, x, r, design)
        if c.circle is None:
            continue
        x0, zc, R = c.circle
        sl = slice(c.i0, c.i1 + 1)
        res = np.hypot(x[sl] - x0, r[sl] - zc) - R
        if (
            FIT.plausible_radius[0] < R / R0 < FIT.plausible_radius[1]
            and robust_sigma(res) < FIT.plausible_rms * h0
        ):
            n += 1
    return n


def choose_polarity(
    x: np.ndarray, z_mm: np.ndarray, design: Design, polarity: str
) -> tuple[str, str, list[str]]:
    """(polarity, where it came from, reasons): the one asked for, checked against the
    profile, or for "auto" the one more runs of the profile look like (the design's on a tie)."""
    counts = {p.value: _plausible_count(x, -p.sign * z_mm, design) for p in Polarity}
    reasons = []
    if polarity in counts:
        other = Polarity(polarity).other.value
        if counts[other] > counts[polarity]:
            reasons.append(
                f"the profile shows {_LOOKS[other]}, not the {polarity} asked for: check --polarity"
            )
        return polarity, "option", reasons
    if polarity != "auto":
        raise OptionError(f"polarity={polarity!r} must be master, substrate or auto")
    if counts["master"] == counts["substrate"]:
        return design.polarity, "design", reasons
    return max(counts, key=counts.get), "detected", reasons  # type: ignore[arg-type]


def find_candidates(
    x: np.ndarray, zd: np.ndarray, design: Design
) -> tuple[tuple[float, float], np.ndarray, list[Candidate]]:
    """(envelope line, profile below it, candidate dimples with their first circles)."""
    env = envelope_line(x, zd, design.pitch_mm, FIT.detect_depth_frac * design.cap.sag_mm)
    h_env = zd - (env[0] * x + env[1])
    cands = _design_candidates(x, h_env, design)
    for c in cands:
        _fit_deep(c, x, h_env, design)
    return env, h_env, cands


def land_mask(
    x: np.ndarray,
    h_env: np.ndarray,
    cands: list[Candidate],
    design: Design,
    r_tip: float,
    step: float,
) -> np.ndarray:
    """Everything outside the candidates' rims (with a guard) and near the envelope."""
    land = np.ones(len(x), bool)
    guard = FIT.land_guard_frac * design.cap.rim_radius_mm + 2 * r_tip + 2 * step
    for c in cands:
        lo, hi = c.extent(x)
        land &= ~((x >= lo - guard) & (x <= hi + guard))
    land &= h_env > -FIT.detect_depth_frac * design.cap.sag_mm
    return land


_LEVEL_NOTES = {
    "land offset, envelope tilt": (
        "the land the scan crosses is too short to give the tilt: tilt from the envelope"
    ),
    "envelope": "no land between the dimples: levelled on the envelope of the rims",
}


def level(
    x: np.ndarray,
    zd: np.ndarray,
    land: np.ndarray,
    env: tuple[float, float],
    sign: float,
    notes: list[str],
) -> tuple[dict[str, Any], float, float]:
    """Fit the land; returns the leveling summary (original z frame) and the line (down frame)."""
    m, b, inl, method = level_line(x, zd, land, env)
    if method in _LEVEL_NOTES:
        notes.append(_LEVEL_NOTES[method])
    r_land = zd[land] - (m * x[land] + b)
    rms = float(np.sqrt(np.mean(r_land[inl] ** 2))) if inl.size and inl.any() else None
    lev = {
        "method": method,
        "tilt_um_per_mm": -sign * m * 1e3,
        "tilt_deg": math.degrees(math.atan(-sign * m)),
        "offset_um": float(-sign * (m * x[0] + b) * 1e3),
        "offset_at_x_mm": float(x[0]),
        "land_points": int(land.sum()),
        "land_outliers": int((~inl).sum()) if inl.size else 0,
        "land_rms_um": rms * 1e3 if rms is not None else None,
    }
    lev = {k: round7(float(v)) if isinstance(v, float) else v for k, v in lev.items()}
    return lev, float(m), float(b)


def measure_dimples(
    x: np.ndarray,
    zl: np.ndarray,
    cands: list[Candidate],
    design: Design,
    r_tip: float,
    sign: float,
    step: float,
) -> tuple[list[DimpleResult], list[dict[str, Any]]]:
    """Each whole candidate measured on the levelled profile ``zl``; spikes and dimples cut
    by the scan ends set aside (``skipped``)."""
    dimples: list[DimpleResult] = []
    skipped: list[dict[str, Any]] = []
    for c in cands:
        _fit_deep(c, x, zl, design)
        xc = c.circle[0] if c.circle else float(0.5 * (x[c.i0] + x[c.i1]))
        if c.kind == "spike":
            skipped.append({"x_mm": round7(xc), "reason": "narrow spike or dropout, not a dimple"})
            continue
        if c.kind == "dimple" and c.circle is not None:
            lo, hi = c.extent(x)
            if lo < x[0] or hi > x[-1] or c.i0 == 0 or c.i1 == len(x) - 1:
                c.kind = "partial"
                at_start = lo < x[0] or c.i0 == 0
                skipped.append(
                    {
                        "x_mm": round7(xc),
                        "reason": "cut by the " + ("start" if at_start else "end") + " of the scan",
                    }
                )
                continue
        d = DimpleResult(index=len(dimples), x_mm=xc)
        if c.kind == "wide":
            d.fail(
                f"a feature {(x[c.i1] - x[c.i0]) * 1e3:.0f} um wide at 30 % depth: "
                "not one cap of this design"
            )
        elif c.circle is None:
            d.fail("the cross-section is not a circular cap")
        else:
            _measure_section(d, c, x, zl, r_tip, sign, step)
        dimples.append(d)
    return dimples, skipped


def _measure_section(
    d: DimpleResult,
    c: Candidate,
    x: np.ndarray,
    zl: np.ndarray,
    r_tip: float,
    sign: float,
    step: float,
) -> None:
    """The circle inside the rim band: centre, form residual and the section's radius and
    sag, corrected for the stylus tip."""
    x0, zc, R = c.circle  # type: ignore[misc]
    hc = c.half_chord
    band = rim_band(hc, r_tip, step)
    win = np.abs(x - x0) <= hc - band
    if win.sum() < FIT.min_fit_points:
        d.fail(f"only {int(win.sum())} points inside the rim band: the scan is too coarse")
        return
    xw, zw = x[win], zl[win]
    x0, zc, Rf, res, inl = circle_fit(xw, zw, (x0, zc, R))
    d.x_mm = x0
    d.points, d.outliers = int(inl.sum()), int((~inl).sum())
    r_in = res[inl]
    d.form_rms_um = float(np.sqrt(np.mean(r_in**2))) * 1e3
    d.form_pv_um = float(r_in.max() - r_in.min()) * 1e3
    # the stylus traces R - r over a concave arc (substrate), R + r over a convex one (master)
    Rs = Rf + (r_tip if sign < 0 else -r_tip)
    sag_s = Rf - zc
    if not (0 < sag_s < Rs):
        d.fail(f"fitted arc R={Rf:.4f} mm, depth {sag_s * 1e3:.1f} um is not a cap")
        return
    d.section_radius_mm, d.section_sag_um = Rs, sag_s * 1e3
    d.width_mm = 2 * math.sqrt(max(Rs * Rs - (Rs - sag_s) ** 2, 0.0))
    if d.outliers:
        d.notes.append(f"{d.outliers} outlier points (dropouts, debris) left out of the fit")
    if r_tip:
        d.notes.append(f"radius corrected for a {r_tip * 1e3:g} um stylus tip")
    d._fit = SectionFit(x=xw, res=res, inl=inl, x0=x0, zc=zc, R=Rf, band=band, half_chord=hc)


def correct_off_apex(dimples: list[DimpleResult], rim_radius_mm: float) -> None:
    """Correct sections that missed the apex; the offset is shared along a straight line."""
    a0 = rim_radius_mm
    # tolerances on the shortfall a^2 - c^2 of the squared half chord (mm^2)
    dtol = 2 * a0 * FIT.off_apex_half_chord_frac * a0
    ctol = 2 * a0 * FIT.off_apex_consistency_frac * a0
    fitted = [d for d in dimples if d.width_mm is not None]
    if not fitted:
        return
    s = np.array([d.x_mm for d in fitted])
    delta = np.array([a0 * a0 - (d.width_mm / 2) ** 2 for d in fitted])  # type: ignore[operator]
    for d, dl in zip(fitted, delta, strict=True):
        d.own_offset_mm = math.sqrt(dl) if dl > dtol else 0.0
    on_line = len(fitted) >= 3
    e_line = line_offset_model(s, delta, ctol) if on_line else np.sqrt(np.clip(delta, 0, None))
    for d, dl, e in zip(fitted, delta, e_line, strict=True):
        if on_line and abs(dl - e * e) > ctol:
            more = "narrower" if dl > e * e else "wider"
            d.notes.append(
                f"chord {d.width_mm:.4f} mm is {more} than the line's offset from the apex "
                "explains "
                f"(its own chord implies {d.own_offset_mm * 1e3:.0f} um): the dimple's own size"
            )
        Rs, hs = d.section_radius_mm, d.section_sag_um * 1e-3  # type: ignore[operator]
        if e * e > dtol:
            R = math.sqrt(Rs * Rs + e * e)
            d.radius_mm, d.sag_um, d.apex_offset_mm = R, (R - (Rs - hs)) * 1e3, float(e)
            d.notes.append(
                f"the scan line passes {e * 1e3:.1f} um from the apex (chord {d.width_mm:.4f} mm, "
                f"design {2 * a0:.4f} mm): radius and sag corrected from the section"
                + (
                    ""
                    if on_line
                    else "; with fewer than 3 dimples this cannot be told from an undersized dimple"
                )
            )
        else:
            d.radius_mm, d.sag_um, d.apex_offset_mm = Rs, hs * 1e3, 0.0
        R, h = d.radius_mm, d.sag_um * 1e-3
        d.diameter_mm = 2 * math.sqrt(max(R * R - (R - h) ** 2, 0.0))
