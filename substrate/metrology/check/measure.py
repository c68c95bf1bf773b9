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
    bin_average,
    candidates,
    circle_fit,
    envelope_line,
    fit_deep,
    level_line,
    line_uncertainty,
    on_apex_run_width,
    rim_band,
    robust_sigma,
)
from .params import FIT
from .result import DimpleResult, Section, SectionFit, round7

__all__ = [
    "choose_polarity",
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
    polarity: str | None = None,
) -> np.ndarray:
    """Everything outside the candidates' rims (with a guard) and near the envelope."""
    land = np.ones(len(x), bool)
    # the candidates' extents are those of the traced circles: beside a convex cap that is
    # where the ball leaves the land; over a concave dimple the ball rolls on the rim edge
    # for about r sag / a before the traced circle begins, below the land
    sign = Polarity(design.polarity).sign if polarity is None else Polarity(polarity).sign
    guard = (
        FIT.land_guard_frac * design.cap.rim_radius_mm
        + (FIT.land_guard_tips * r_tip if sign < 0 else 0.0)
        + 2 * step
    )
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
    if inl.size and inl.sum() >= 3:
        xb, u_b, u_m = line_uncertainty(x[land][inl], r_land[inl])
    else:
        xb, u_b, u_m = float(np.mean(x)), math.nan, math.nan
    lev = {
        "method": method,
        "tilt_um_per_mm": -sign * m * 1e3,
        "tilt_deg": math.degrees(math.atan(-sign * m)),
        "offset_um": float(-sign * (m * x[0] + b) * 1e3),
        "offset_at_x_mm": float(x[0]),
        "land_points": int(land.sum()),
        "land_outliers": int((~inl).sum()) if inl.size else 0,
        "land_rms_um": rms * 1e3 if rms is not None else None,
        "u_offset_um": u_b * 1e3,
        "u_tilt_um_per_mm": u_m * 1e3,
        "at_x_mm": xb,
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
        at_end = c.i0 == 0 or c.i1 == len(x) - 1
        if (c.kind == "dimple" and c.circle is not None) or at_end:
            lo, hi = c.extent(x)
            if lo < x[0] or hi > x[-1] or at_end:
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
        elif c.kind == "deep":
            d.fail(
                f"a feature {(x[c.i1] - x[c.i0]) * 1e3:.0f} um wide and deeper than "
                f"{FIT.max_depth_frac:g} sags: not one cap of this design"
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
    centre height with their covariance (tip, levelling and lateral scale added later)."""
    x0, zc, R = c.circle  # type: ignore[misc]
    hc = c.half_chord
    band = rim_band(hc, r_tip, step)
    win = np.abs(x - x0) <= hc - band
    if win.sum() < FIT.min_fit_points:
        d.fail(f"only {int(win.sum())} points inside the rim band: the scan is too coarse")
        return
    xw, zw = x[win], zl[win]
    xb, zb = bin_average(xw, zw, FIT.max_fit_points)
    f = circle_fit(xb, zb, (x0, zc, R))
    x0, zc, Rf = f.x0, f.zc, f.R
    # residuals of every point to the circle: the form error as sampled
    res = zw - (zc - np.sqrt(np.clip(Rf * Rf - (xw - x0) ** 2, 0, None)))
    sig = robust_sigma(res)
    inl = np.abs(res - np.median(res)) <= FIT.clip_sigma * sig + FIT.sigma_floor_mm
    d.x_mm = x0
    d.points, d.outliers = int(inl.sum()), int((~inl).sum())
    r_in = res[inl]
    d.form_rms_um = float(np.sqrt(np.mean(r_in**2))) * 1e3
    d.form_pv_um = float(r_in.max() - r_in.min()) * 1e3
    sag_s = Rf - zc
    # the stylus traces R - r over a concave arc (substrate), R + r over a convex one (master)
    t = r_tip if sign < 0 else -r_tip
    if not (0 < sag_s < Rf + t) or Rf + t <= 0:
        d.fail(f"fitted arc R={Rf:.4f} mm, depth {sag_s * 1e3:.1f} um is not a cap")
        return
    d.section_radius_mm, d.section_sag_um = Rf + t, sag_s * 1e3
    d.width_mm = 2 * math.sqrt(max(Rf * Rf - zc * zc, 0.0))
    if d.outliers:
        d.notes.append(f"{d.outliers} outlier points (dropouts, debris) left out of the fit")
    if r_tip:
        d.notes.append(f"radius corrected for a {r_tip * 1e3:g} um stylus tip")
    cov = f.cov[1:, 1:][::-1, ::-1]  # (R, zc)
    d._section = Section(
        x0=x0, R_f=Rf, zc_f=zc, cov=cov,
        budget_R={"fit": math.sqrt(cov[0, 0])}, budget_zc={"fit": math.sqrt(cov[1, 1])},
        t=t, u_t=0.0, u_x0=math.sqrt(f.cov[0, 0]), n_eff=f.n_eff,
        d_lateral=(float(f.d_lateral[2]), float(f.d_lateral[1]), float(f.d_lateral[0])),
    )
    keep = _report_subset(len(xw))
    d._fit = SectionFit(x=xw[keep], res=res[keep], inl=inl[keep], x0=x0, zc=zc, R=Rf,
                        band=band, half_chord=hc)


def _report_subset(n: int, most: int = 20000) -> slice:
    """Every k-th point, at most ``most`` of them (what a report panel can show)."""
    return slice(None, None, max(1, -(-n // most)))
