"""From a scan and its design to measured dimples: the polarity, the candidates, the land
and its line, each dimple's section and sphere (tip and off-apex corrections)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import OptionError
from ...model.design import Design
from ...model.polarity import Polarity
from .defects import find_runs, spike_note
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
from .reference import (
    MIN_SIDE_POINTS,
    PlateForm,
    fit_form,
    local_reference,
    model_terms,
    white_sigma,
)
from .result import DimpleResult, PolarityChoice, Section, SectionFit, round7

__all__ = [
    "LineFrame",
    "choose_polarity",
    "find_candidates",
    "land_mask",
    "judge_land",
    "level",
    "measure_dimples",
    "rotate_and_form",
]

_LOOKS = {
    Polarity.MASTER: "caps standing on the land (a master)",
    Polarity.SUBSTRATE: "dimples cut into the land (a substrate)",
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
    x: np.ndarray, z_mm: np.ndarray, design: Design, polarity: PolarityChoice
) -> tuple[Polarity, str, list[str]]:
    """(polarity, where it came from, reasons): the one asked for, checked against the
    profile, or for "auto" the one more runs of the profile look like (the design's on a tie)."""
    counts = {p: _plausible_count(x, -p.sign * z_mm, design) for p in Polarity}
    reasons = []
    if polarity in counts:
        asked = Polarity(polarity)
        if counts[asked.other] > counts[asked]:
            reasons.append(
                f"the profile shows {_LOOKS[asked.other]}, not the {asked} asked for: check "
                "--polarity"
            )
        return asked, "option", reasons
    if polarity != "auto":
        raise OptionError(f"polarity={polarity!r} must be master, substrate or auto")
    if counts[Polarity.MASTER] == counts[Polarity.SUBSTRATE]:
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
    polarity: Polarity | None = None,
) -> np.ndarray:
    """Everything outside the candidates' rims (with a guard) and near the envelope."""
    land = np.ones(len(x), bool)
    # the candidates' extents are those of the traced circles: beside a convex cap that is
    # where the ball leaves the land; over a concave dimple the ball rolls on the rim edge
    # for about r sag / a before the traced circle begins, below the land
    sign = (design.polarity if polarity is None else Polarity(polarity)).sign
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


class LineFrame:
    """The profile turned onto its land (tilt as a rotation, not a shear) and the plate's
    form through the land taken out: positions along the land, heights above it."""

    def __init__(self, x: np.ndarray, zl: np.ndarray, land: np.ndarray, form: PlateForm,
                 noise: float) -> None:
        self.x, self.zl, self.land, self.form, self.noise = x, zl, land, form, noise


def _form_degree(land: np.ndarray) -> int:
    """Degree of the plate's form a line's land can carry: one more land stretch than the
    degree, at most 4 (a quartic over a 50 mm row)."""
    from .fitting import runs

    n = sum(1 for i0, i1 in runs(land) if i1 - i0 + 1 >= MIN_SIDE_POINTS)
    return 1 if n < 3 else 2 if n < 6 else 3 if n < 10 else 4


def rotate_and_form(x: np.ndarray, zd: np.ndarray, land: np.ndarray, m: float, b: float
                    ) -> LineFrame:
    """Turn the profile (features down) by the land line's angle about its first point, so
    the land runs along x (a rigid motion: a circle stays a circle of the same radius), then
    fit the plate's form (bow, drift) through the land and take it out."""
    th = math.atan(m)
    c, s = math.cos(th), math.sin(th)
    dx, dz = x - x[0], zd - (m * x[0] + b)
    xr = x[0] + dx * c + dz * s
    zr = -dx * s + dz * c
    pts = land & np.isfinite(zr)
    if pts.sum() > 8:
        form = fit_form(xr[pts], zr[pts], _form_degree(land))
    else:
        form = PlateForm(np.zeros(2), 1, (float(x[0]),), 1.0, 0.0, math.nan, 0)
    zl = zr - form(xr)
    return LineFrame(xr, zl, land, form, white_sigma(zl[pts]) if pts.any() else 0.0)


def judge_land(fr: LineFrame, cands: list[Candidate], design: Design, r_tip: float,
               step: float, sign: float) -> dict[str, Any]:
    """The land between and beside the dimples against the order's land flatness: runs
    departing from it by more than that are defects (a stylus ball still touching a rim,
    within a tip radius of it, is not judged); their points and the spikes are then kept out
    of every dimple's reference. Returns the land's summary (with ``_defects``)."""
    lim = float(design.order.land_flatness_um)
    x = fr.x
    judged = fr.land.copy()
    reach = r_tip + 2 * step + FIT.land_guard_frac * design.cap.rim_radius_mm
    for c in cands:
        lo, hi = c.extent(x)
        judged &= ~((x >= lo - reach) & (x <= hi + reach))
    out: dict[str, Any] = {"limit_um": lim, "points": int(judged.sum()), "verdict": "pass",
                           "_defects": []}
    if judged.sum() < MIN_SIDE_POINTS:
        out["note"] = "no land far enough from the rims to judge"
        return out
    r = np.where(judged, fr.zl, np.nan)
    r = -sign * (r - float(np.nanmedian(r))) * 1e3
    found, drop, sp = find_runs(x, r, fr.noise * 1e3, lim)
    for dft in found:  # its foot too (below the limit, but no land to level on)
        dft.on = "land"
        drop |= np.abs(x - dft.x_mm) <= dft.width_mm + 3 * step
    fr.land = fr.land & ~drop
    from .decision import worst

    out.update(verdict=worst([dft.verdict for dft in found]), _defects=found,
               defects=[dft.to_json() for dft in found], spikes=sp.to_json())
    if sp.over_bound:
        out["verdict"] = worst([out["verdict"], "inconclusive"])
    return out


def measure_dimples(
    fr: LineFrame,
    cands: list[Candidate],
    design: Design,
    r_tip: float,
    sign: float,
    step: float,
) -> tuple[list[DimpleResult], list[dict[str, Any]]]:
    """Each whole candidate measured on the levelled profile; spikes and dimples cut by the
    scan ends set aside (``skipped``)."""
    x, zl = fr.x, fr.zl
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
            _measure_section(d, c, fr, design, r_tip, sign, step)
        dimples.append(d)
    return dimples, skipped


def _local_ref(fr: LineFrame, x0: float, hc: float, design: Design, step: float
               ) -> tuple[Any, str | None]:
    """The dimple's own reference: a line through the land on both sides of it (the land
    within half a rim radius beyond its rim), or why there is none."""
    x, land = fr.x, fr.land
    reach = max(0.5 * design.cap.rim_radius_mm, 8 * step) + FIT.land_guard_frac * hc
    left = land & (x < x0 - hc) & (x >= x0 - hc - reach)
    right = land & (x > x0 + hc) & (x <= x0 + hc + reach)
    nl, nr = int(left.sum()), int(right.sum())
    if nl < MIN_SIDE_POINTS or nr < MIN_SIDE_POINTS:
        side = "either side" if max(nl, nr) < MIN_SIDE_POINTS else (
            "its left side only" if nl >= MIN_SIDE_POINTS else "its right side only")
        return None, (f"land seen on {side} ({nl} and {nr} points within "
                      f"{reach * 1e3:.0f} um of the rim): no reference of its own for the sag")
    use = left | right
    ref = local_reference(x[use], fr.zl[use], x0, fr.noise)
    if ref.why:
        return None, ref.why
    return ref, None


def _measure_section(
    d: DimpleResult,
    c: Candidate,
    fr: LineFrame,
    design: Design,
    r_tip: float,
    sign: float,
    step: float,
) -> None:
    """The circle inside the rim band, against the dimple's own land: centre, form residual
    and the section's radius and centre height with their covariance (tip, levelling and
    lateral scale added later)."""
    x = fr.x
    x0, zc, R = c.circle  # type: ignore[misc]
    hc = c.half_chord
    band = rim_band(hc, r_tip, step)
    win = np.abs(x - x0) <= hc - band
    if win.sum() < FIT.min_fit_points:
        d.fail(f"only {int(win.sum())} points inside the rim band: the scan is too coarse")
        return
    ref, why = _local_ref(fr, x0, hc, design, step)
    zl = fr.zl - (ref.at(x, x0) if ref is not None else 0.0)
    xw, zw = x[win], zl[win]
    xb, zb = bin_average(xw, zw, FIT.max_fit_points)
    f = circle_fit(xb, zb, (x0, zc, R))
    x0, zc, Rf = f.x0, f.zc, f.R
    # residuals of every point to the circle: the form error as sampled; runs beyond the
    # order's form PV are defects, single-point spikes are dropped (within the bound)
    res = zw - (zc - np.sqrt(np.clip(Rf * Rf - (xw - x0) ** 2, 0, None)))
    found, drop, sp = find_runs(xw, -sign * res * 1e3, fr.noise * 1e3,
                                float(design.order.form_pv_um))
    for dft in found:
        dft.from_centre_mm = abs(dft.x_mm - x0)
        d.reasons.append(dft.text())
    d._defects, d._spikes = found, sp
    inl = np.isfinite(res) & ~drop
    d.x_mm = x0
    d.points, d.outliers = int(inl.sum()), sp.dropped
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
    spike_note(d, sp)
    if r_tip:
        d.notes.append(f"radius corrected for a {r_tip * 1e3:g} um stylus tip")
    cov = f.cov[1:, 1:][::-1, ::-1]  # (R, zc)
    h = 1e-4 * max(fr.form.scale, 1e-3)
    bow = float(fr.form(x0 + h) - fr.form(x0 - h)) / (2 * h) - fr.form.linear()[0] + (
        ref.slope[0] if ref is not None else 0.0)
    u_pos, u_sag = model_terms(zc, bow)
    d._section = Section(
        x0=x0, R_f=Rf, zc_f=zc, cov=cov,
        budget_R={"fit": math.sqrt(cov[0, 0])}, budget_zc={"fit": math.sqrt(cov[1, 1])},
        t=t, u_t=0.0, u_x0=math.hypot(math.sqrt(f.cov[0, 0]), u_pos), n_eff=f.n_eff,
        d_lateral=(float(f.d_lateral[2]), float(f.d_lateral[1]), float(f.d_lateral[0])),
        u_level=math.hypot(ref.u, u_sag) if ref is not None else None, no_reference=why,
    )
    keep = _report_subset(len(xw))
    d._fit = SectionFit(x=xw[keep], res=res[keep], inl=inl[keep], x0=x0, zc=zc, R=Rf,
                        band=band, half_chord=hc)


def _report_subset(n: int, most: int = 20000) -> slice:
    """Every k-th point, at most ``most`` of them (what a report panel can show)."""
    return slice(None, None, max(1, -(-n // most)))
