"""Check a measured cross-section against the design, dimple by dimple.

The steps, in the order they run (all lengths in mm; um only in the results)::

    raw scan --(polarity: features pointing down)--> envelope line (rough tilt)
      -> runs deeper than 30 % of the sag = candidate dimples (spikes, partial ones set aside)
      -> land = everything outside the candidates' rims: robust line fit = tilt and offset
      -> per dimple: circle fit inside the rim band  -> tip correction (R -/+ r)
      -> chord shorter than the design's: the line missed the apex -> offset and corrected R, sag
      -> centres matched to the lattice line: pitch, missing dimples
      -> verdict against the design's tolerances

Levelling on the land matters: a line fitted through the whole profile leans into the
dimples, tilting and lifting the reference and so biasing every sag. A stylus of tip
radius r records a concave arc of radius R as an arc of radius R - r (a convex one as
R + r) with the same apex, so the fitted radius is corrected by r and the sag is not.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError
from ..model.design import Design, Tolerances
from ..model.polarity import Polarity
from .scan import Scan

log = logging.getLogger(__name__)

__all__ = ["FIT", "CheckResult", "DimpleResult", "FitModel", "check_scan", "write_report"]


@dataclass(frozen=True)
class FitModel:
    """The checker's fixed numbers (fractions of the design's cap unless named)."""

    #: a candidate dimple: a run deeper than this fraction of the design sag below the envelope
    detect_depth_frac: float = 0.3
    #: deeper than this fraction of the sag is a dropout, never part of a dimple
    max_depth_frac: float = 1.6
    #: runs narrower than this fraction of the on-apex run are spikes or dropouts
    min_run_frac: float = 0.25
    #: runs wider than this fraction of the on-apex run are not one dimple
    max_run_frac: float = 1.25
    #: band left out of the circle fit at each rim: this fraction of the half chord ...
    rim_band_frac: float = 0.08
    #: ... but at least this many tip radii ...
    rim_band_tips: float = 4.0
    #: ... and this many samples
    rim_band_steps: float = 3.0
    #: the land starts this fraction of the half chord beyond a rim
    land_guard_frac: float = 0.03
    #: steepest tilt of a mounted part expected (20 um/mm, 1.1 deg), for the rough envelope
    max_tilt: float = 0.02
    #: residuals beyond this many robust sigmas are outliers (debris, dropouts)
    clip_sigma: float = 4.0
    #: robust sigma never below this (mm): 1 nm, under any profilometer's noise
    sigma_floor_mm: float = 1e-6
    #: land needed to fit the tilt: points, and the fraction of the scan they must span
    min_land_points: int = 8
    min_land_span_frac: float = 0.3
    #: fewest points in a circle fit
    min_fit_points: int = 12
    #: half chord short of the design's by more than this fraction of the rim radius: the
    #: scan line missed the apex (on a 1 mm cap: 14 um off, where the uncorrected sag is
    #: 0.1 um shallow; the chord scatter of a scan with 0.3 um noise is 4 times smaller)
    off_apex_half_chord_frac: float = 0.0004
    #: a half chord off by more than this fraction of the rim radius from what the offset
    #: its neighbours share explains is the dimple's own size (undersized or oversized)
    off_apex_consistency_frac: float = 0.004
    #: neighbour spacing within this fraction of a lattice spacing: on that lattice line
    lattice_match_frac: float = 0.1
    #: a dimple within this fraction of the spacing of a lattice position occupies it
    lattice_occupy_frac: float = 0.4
    #: a run looks like a cap (for telling the polarity) if its circle's radius is within
    #: these factors of the design's and its residual below this fraction of the sag
    plausible_radius: tuple[float, float] = (0.7, 1.4)
    plausible_rms: float = 0.05
    #: per-dimple panels in the report
    report_max_panels: int = 24


FIT = FitModel()

_LOOKS = {
    "master": "caps standing on the land (a master)",
    "substrate": "dimples cut into the land (a substrate)",
}
#: lattice lines through centres: (m, n) primitive vectors, spacing p * sqrt(m^2 + mn + n^2)
_LATTICE_VECTORS = ((1, 0, "row"), (1, 1, "30 deg to the rows"), (2, 1, "19.1 deg to the rows"))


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
    _fit: dict[str, Any] = field(default_factory=dict, repr=False)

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
                _round(v) if isinstance(v, float) else (list(v) if isinstance(v, list) else v)
            )
        return out


def _round(v: float, digits: int = 7) -> float:
    return float(f"{v:.{digits}g}") if math.isfinite(v) else v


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
    _arrays: dict[str, Any] = field(default_factory=dict, repr=False)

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


# -- small numerical helpers --------------------------------------------------------------
def _sigma(r: np.ndarray) -> float:
    if len(r) == 0:
        return FIT.sigma_floor_mm
    return max(1.4826 * float(np.median(np.abs(r - np.median(r)))), FIT.sigma_floor_mm)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the True runs of ``mask``."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _envelope_line(
    x: np.ndarray, zd: np.ndarray, window_mm: float, depth_mm: float
) -> tuple[float, float]:
    """Rough land line: the top percent of each window, joined robustly (Theil-Sen).

    A window whose top lies deeper than ``depth_mm`` below another's, more than any
    plausible tilt explains, holds no land (it lies inside a dimple cut by the scan end).
    """
    span = x[-1] - x[0]
    nw = max(2, int(span // window_mm))
    edges = np.linspace(x[0], x[-1], nw + 1)
    px, pz = [], []
    for i in range(nw):
        m = (x >= edges[i]) & (x <= edges[i + 1])
        if m.sum() < 3:
            continue
        q = np.quantile(zd[m], 0.99)
        top = m & (zd >= q)
        px.append(float(x[top].mean()))
        pz.append(float(zd[top].mean()))
    pxa, pza = np.array(px), np.array(pz)
    reach = pza[None, :] - FIT.max_tilt * np.abs(pxa[:, None] - pxa[None, :])
    keep = pza >= reach.max(axis=1) - depth_mm
    px, pz = pxa[keep].tolist(), pza[keep].tolist()
    if len(px) < 2:
        return 0.0, float(pz[0]) if pz else float(np.max(zd))
    if len(px) == 2:
        slope = (pz[1] - pz[0]) / (px[1] - px[0]) if px[1] != px[0] else 0.0
        return slope, pz[0] - slope * px[0]
    from scipy.stats import theilslopes

    res = theilslopes(pz, px)
    return float(res[0]), float(res[1])


def _robust_line(
    x: np.ndarray, z: np.ndarray, start: tuple[float, float]
) -> tuple[float, float, np.ndarray]:
    """Line through land points, robust to debris and scratches: (slope, intercept, inliers)."""
    from scipy.optimize import least_squares

    x0 = float(np.mean(x))
    m0, b0 = start
    p0 = np.array([m0, b0 + m0 * x0])
    f_scale = max(3 * _sigma(z - (m0 * x + b0)), 1e-5)
    sol = least_squares(lambda p: z - (p[0] * (x - x0) + p[1]), p0, loss="soft_l1", f_scale=f_scale)
    m, c = sol.x
    inl = np.ones(len(x), bool)
    for _ in range(3):
        r = z - (m * (x - x0) + c)
        inl = np.abs(r - np.median(r[inl])) <= FIT.clip_sigma * _sigma(r[inl])
        if inl.sum() < 2:
            break
        m, c = np.polyfit(x[inl] - x0, z[inl], 1)
    return float(m), float(c - m * x0), inl


def _kasa(x: np.ndarray, z: np.ndarray) -> tuple[float, float, float] | None:
    """Algebraic circle fit (x0, zc, R), robustly iterated; None when degenerate."""
    if len(x) < 3:
        return None
    ox = float(np.mean(x))
    u = x - ox
    keep = np.ones(len(x), bool)
    out = None
    for _ in range(3):
        A = np.column_stack([u[keep], z[keep], np.ones(keep.sum())])
        b = -(u[keep] ** 2 + z[keep] ** 2)
        try:
            (D, E, F), *_ = np.linalg.lstsq(A, b, rcond=None)
        except np.linalg.LinAlgError:
            return None
        cx, cz = -D / 2, -E / 2
        r2 = cx * cx + cz * cz - F
        if not r2 > 0:
            return None
        R = math.sqrt(r2)
        out = (cx + ox, cz, R)
        d = np.hypot(u - cx, z - cz) - R
        new = np.abs(d) <= FIT.clip_sigma * _sigma(d[keep]) + FIT.sigma_floor_mm
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
    return out


def _circle_fit(x: np.ndarray, z: np.ndarray, p0: tuple[float, float, float]):
    """Lower arc z = zc - sqrt(R^2 - (x - x0)^2) by vertical least squares, outliers clipped.

    Returns (x0, zc, R, residuals, inlier mask).
    """
    from scipy.optimize import least_squares

    xm = float(np.mean(x))
    u = x - xm

    def model(p, uu):
        s = np.sqrt(np.clip(p[2] ** 2 - (uu - p[0]) ** 2, 1e-18, None))
        return p[1] - s, s

    def fun(p, uu, zz):
        m, _ = model(p, uu)
        return zz - m

    def jac(p, uu, zz):
        _, s = model(p, uu)
        return np.column_stack([(uu - p[0]) / s, -np.ones_like(uu), p[2] / s])

    p = np.array([p0[0] - xm, p0[1], p0[2]], float)
    r0 = fun(p, u, z)
    sol = least_squares(
        fun, p, jac=jac, args=(u, z), loss="soft_l1", f_scale=max(3 * _sigma(r0), 1e-5)
    )
    p = sol.x
    inl = np.ones(len(x), bool)
    for _ in range(3):
        r = fun(p, u, z)
        new = np.abs(r) <= FIT.clip_sigma * _sigma(r[inl]) + FIT.sigma_floor_mm
        if new.sum() < FIT.min_fit_points:
            break
        inl = new
        p = least_squares(fun, p, jac=jac, args=(u[inl], z[inl])).x
    r = fun(p, u, z)
    return float(p[0] + xm), float(p[1]), float(abs(p[2])), r, inl


# -- the checker ----------------------------------------------------------------------------
@dataclass
class _Candidate:
    i0: int
    i1: int
    kind: str = "dimple"  # dimple | partial | spike | wide | bad
    circle: tuple[float, float, float] | None = None  # (x0, zc, R) from the deep part
    half_chord: float = 0.0

    def extent(self, x: np.ndarray) -> tuple[float, float]:
        if self.circle is not None and self.half_chord > 0:
            return self.circle[0] - self.half_chord, self.circle[0] + self.half_chord
        w = x[self.i1] - x[self.i0]
        return x[self.i0] - 0.5 * w, x[self.i1] + 0.5 * w


def _on_apex_run_width(design: Design) -> float:
    cap = design.cap
    R, h = cap.radius_mm, cap.sag_mm
    lev = R - (1 - FIT.detect_depth_frac) * h
    return 2 * math.sqrt(max(R * R - lev * lev, 0.0))


def _candidates(x: np.ndarray, r: np.ndarray, design: Design) -> list[_Candidate]:
    h = design.cap.sag_mm
    w_exp = _on_apex_run_width(design)
    deep = (r < -FIT.detect_depth_frac * h) & (r > -FIT.max_depth_frac * h)
    runs = _runs(deep)
    merged: list[list[int]] = []
    for i0, i1 in runs:
        if merged:
            j0, j1 = merged[-1]
            if x[i0] - x[j1] < 0.5 * w_exp and x[i1] - x[j0] <= FIT.max_run_frac * w_exp:
                merged[-1][1] = i1
                continue
        merged.append([i0, i1])
    out = []
    for i0, i1 in merged:
        w = x[i1] - x[i0]
        kind = (
            "spike"
            if w < FIT.min_run_frac * w_exp
            else "wide"
            if w > FIT.max_run_frac * w_exp
            else "dimple"
        )
        out.append(_Candidate(i0, i1, kind))
    return out


def _plausible_count(x: np.ndarray, zd: np.ndarray, design: Design) -> int:
    """How many runs of the profile, this way up, look like caps of the design."""
    m, b = _envelope_line(x, zd, design.pitch_mm, FIT.detect_depth_frac * design.cap.sag_mm)
    r = zd - (m * x + b)
    R0, h0 = design.cap.radius_mm, design.cap.sag_mm
    n = 0
    for c in _candidates(x, r, design):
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
            and _sigma(res) < FIT.plausible_rms * h0
        ):
            n += 1
    return n


def _choose_polarity(x, z_mm, design: Design, polarity: str) -> tuple[str, str, list[str]]:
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


def check_scan(
    scan: Scan,
    design: Design,
    *,
    polarity: str = "auto",
    tip_radius_um: float | None = None,
    tolerances: Tolerances | None = None,
) -> CheckResult:
    """Level, find, fit and judge every dimple a line scan crosses.

    Parameters
    ----------
    scan : the measured profile (:func:`substrate.scan.read_scan`)
    design : the design the part was built from
    polarity : "master", "substrate" or "auto" (from the profile; the design's on a tie)
    tip_radius_um : stylus tip radius; default the file's, if it gives one
    tolerances : default the design's
    """
    tol = tolerances or design.tolerances
    cap = design.cap
    R0, h0, a0 = cap.radius_mm, cap.sag_mm, cap.rim_radius_mm
    x = np.asarray(scan.x_mm, float)
    z_mm = np.asarray(scan.z_um, float) * 1e-3
    tip_src = "option" if tip_radius_um is not None else ("file" if scan.tip_radius_um else "none")
    tip_um = tip_radius_um if tip_radius_um is not None else scan.tip_radius_um
    if tip_um is not None and not (math.isfinite(tip_um) and 0 <= tip_um * 1e-3 < R0):
        raise OptionError(f"tip-radius-um={tip_um:g} must be >= 0 and below the sphere radius")
    r_tip = (tip_um or 0.0) * 1e-3
    pol, pol_src, reasons = _choose_polarity(x, z_mm, design, polarity)
    sign = Polarity(pol).sign
    zd = -sign * z_mm  # features point down, land on top
    step = float(np.median(np.diff(x)))
    notes: list[str] = []

    # 1. rough level and candidates
    m_env, b_env = _envelope_line(x, zd, design.pitch_mm, FIT.detect_depth_frac * h0)
    cands = _candidates(x, zd - (m_env * x + b_env), design)
    h_env = zd - (m_env * x + b_env)
    for c in cands:
        _fit_deep(c, x, h_env, design)

    # 2. land line, from everything outside the candidates
    land = np.ones(len(x), bool)
    guard = FIT.land_guard_frac * a0 + 2 * r_tip + 2 * step
    for c in cands:
        lo, hi = c.extent(x)
        land &= ~((x >= lo - guard) & (x <= hi + guard))
    land &= h_env > -FIT.detect_depth_frac * h0
    leveling, m, b = _level(x, zd, land, (m_env, b_env), sign, notes)
    zl = zd - (m * x + b)  # levelled, down frame (mm)

    # 3. dimples
    dimples: list[DimpleResult] = []
    skipped: list[dict[str, Any]] = []
    for c in cands:
        _fit_deep(c, x, zl, design)
        xc = c.circle[0] if c.circle else float(0.5 * (x[c.i0] + x[c.i1]))
        if c.kind == "spike":
            skipped.append({"x_mm": _round(xc), "reason": "narrow spike or dropout, not a dimple"})
            continue
        if c.kind == "dimple" and c.circle is not None:
            lo, hi = c.extent(x)
            if lo < x[0] or hi > x[-1] or c.i0 == 0 or c.i1 == len(x) - 1:
                c.kind = "partial"
                at_start = lo < x[0] or c.i0 == 0
                skipped.append(
                    {
                        "x_mm": _round(xc),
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
            _fit_dimple(d, c, x, zl, design, r_tip, sign, step)
        dimples.append(d)
    _off_apex(dimples, design)
    for d in dimples:
        _judge(d, design, tol)
    pitch = _match_lattice(dimples, design, tol, x, notes)
    dimples.sort(key=lambda d: d.x_mm)
    for i, d in enumerate(dimples):
        d.index = i
    pitch["pairs"] = [
        {
            "from": a.index,
            "to": b.index,
            "pitch_mm": _round(g),
            "deviation_um": _round(dev),
            "verdict": "pass" if ok else "fail",
        }
        for a, b, g, dev, ok in pitch.pop("_pairs")
    ]
    _lighting(dimples, design, tol, notes)

    whole = [d for d in dimples if not d.missing and d.radius_mm is not None]
    if not dimples:
        reasons.append(
            "the scan crosses no whole dimple"
            + (f" ({len(skipped)} cut by the scan ends or set aside)" if skipped else "")
        )
    elif not whole:
        reasons.append("no dimple could be fitted")
    bad = [d for d in dimples if d.verdict != "pass"]
    if bad:
        reasons.append(
            f"{len(bad)} of {len(dimples)} dimples out of tolerance: "
            + ", ".join(f"#{d.index} at x={d.x_mm:.4f} mm" for d in bad)
        )
    verdict = "fail" if reasons else "pass"
    scan_info = {
        "format": scan.format,
        "points": scan.points,
        "tip_radius_um": tip_um,
        "tip_radius_source": tip_src,
        "length_mm": scan.length_mm,
        "step_mm": step,
        "source": scan.source,
        "notes": list(scan.notes),
    }
    res = CheckResult(
        verdict=verdict,
        dimples=dimples,
        pitch=pitch,
        leveling=leveling,
        scan=scan_info,
        polarity=pol,
        polarity_source=pol_src,
        tolerances=tol,
        design=design,
        reasons=reasons,
        notes=notes,
        skipped=skipped,
    )
    res._arrays = {
        "x": x,
        "z_level_um": -sign * zl * 1e3,
        "land": land,
        "sign": sign,
        "r_tip_mm": r_tip,
    }
    return res


def _fit_deep(c: _Candidate, x: np.ndarray, r: np.ndarray, design: Design) -> None:
    """First circle from the deep part of a run (robust algebraic fit)."""
    if c.kind in ("spike", "wide"):
        return
    sl = slice(c.i0, c.i1 + 1)
    deep = r[sl] < -FIT.detect_depth_frac * design.cap.sag_mm
    circ = _kasa(x[sl][deep], r[sl][deep])
    if circ is None or not (0 < circ[1] < circ[2]) or circ[2] > 20 * design.cap.radius_mm:
        c.circle, c.half_chord = None, 0.0
        return
    c.circle = circ
    c.half_chord = math.sqrt(circ[2] ** 2 - circ[1] ** 2)


def _level(x, zd, land, env, sign, notes) -> tuple[dict[str, Any], float, float]:
    """Fit the land; returns the leveling summary (original z frame) and the line (down frame)."""
    n_land = int(land.sum())
    span = x[-1] - x[0]
    method = "land"
    inl = np.zeros(0, bool)
    if n_land >= FIT.min_land_points:
        m, b, inl = _robust_line(x[land], zd[land], env)
        xl = x[land][inl]
        if xl.size < FIT.min_land_points or (xl.max() - xl.min()) < FIT.min_land_span_frac * span:
            m = env[0]
            b = float(np.median(zd[land] - m * x[land]))
            method = "land offset, envelope tilt"
            notes.append(
                "the land the scan crosses is too short to give the tilt: tilt from the envelope"
            )
    else:
        m, b = env
        method = "envelope"
        notes.append("no land between the dimples: levelled on the envelope of the rims")
    r_land = zd[land] - (m * x[land] + b)
    rms = float(np.sqrt(np.mean(r_land[inl] ** 2))) if inl.size and inl.any() else None
    lev = {
        "method": method,
        "tilt_um_per_mm": -sign * m * 1e3,
        "tilt_deg": math.degrees(math.atan(-sign * m)),
        "offset_um": float(-sign * (m * x[0] + b) * 1e3),
        "offset_at_x_mm": float(x[0]),
        "land_points": n_land,
        "land_outliers": int((~inl).sum()) if inl.size else 0,
        "land_rms_um": rms * 1e3 if rms is not None else None,
    }
    lev = {k: _round(float(v)) if isinstance(v, float) else v for k, v in lev.items()}
    return lev, float(m), float(b)


def _fit_dimple(
    d: DimpleResult, c: _Candidate, x, zl, design: Design, r_tip: float, sign: float, step: float
) -> None:
    x0, zc, R = c.circle  # type: ignore[misc]
    hc = c.half_chord
    band = max(FIT.rim_band_frac * hc, FIT.rim_band_tips * r_tip, FIT.rim_band_steps * step)
    win = np.abs(x - x0) <= hc - band
    if win.sum() < FIT.min_fit_points:
        d.fail(f"only {int(win.sum())} points inside the rim band: the scan is too coarse")
        return
    xw, zw = x[win], zl[win]
    x0, zc, Rf, res, inl = _circle_fit(xw, zw, (x0, zc, R))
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
    d._fit = {
        "x": xw,
        "res_um": res * 1e3,
        "inl": inl,
        "x0": x0,
        "zc": zc,
        "R": Rf,
        "band": band,
        "half_chord": hc,
    }


def _off_apex(dimples: list[DimpleResult], design: Design) -> None:
    """Correct sections that missed the apex; the offset is shared along a straight line."""
    a0 = design.cap.rim_radius_mm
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
    if len(fitted) >= 3:
        e_line = _line_offset_model(s, delta, ctol)
    else:
        e_line = np.sqrt(np.clip(delta, 0, None))
    for d, dl, e in zip(fitted, delta, e_line, strict=True):
        if len(fitted) >= 3 and abs(dl - e * e) > ctol:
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
                    if len(fitted) >= 3
                    else "; with fewer than 3 dimples this cannot be told from an undersized dimple"
                )
            )
        else:
            d.radius_mm, d.sag_um, d.apex_offset_mm = Rs, hs * 1e3, 0.0
        R, h = d.radius_mm, d.sag_um * 1e-3
        d.diameter_mm = 2 * math.sqrt(max(R * R - (R - h) ** 2, 0.0))


def _line_offset_model(s: np.ndarray, delta: np.ndarray, dtol: float) -> np.ndarray:
    """Offset e(s) = |alpha + beta s| of a straight line from a straight row, fitted robustly."""
    from scipy.optimize import least_squares

    t = s - s.mean()
    span = max(float(np.ptp(t)), 1e-9)
    e_own = np.sqrt(np.clip(delta, 0, None))
    starts = [(float(np.median(e_own)), 0.0)]
    if len(s) >= 2:
        k, c = np.polyfit(t, e_own, 1)
        starts += [(float(c), float(k)), (float(e_own[0]), -2 * float(e_own[0]) / span)]
    best = None
    for a, bb in starts:
        sol = least_squares(
            lambda p: (p[0] + p[1] * t) ** 2 - delta, [a, bb], loss="soft_l1", f_scale=dtol
        )
        if best is None or sol.cost < best.cost:
            best = sol
    a, bb = best.x  # type: ignore[union-attr]
    return np.abs(a + bb * t)


def _judge(d: DimpleResult, design: Design, tol: Tolerances) -> None:
    if d.radius_mm is None or d.sag_um is None:
        return
    cap = design.cap
    d.radius_dev_pct = (d.radius_mm / cap.radius_mm - 1) * 100
    d.sag_dev_um = d.sag_um - cap.sag_mm * 1e3
    if abs(d.radius_dev_pct) > tol.radius_pct:
        d.fail(
            f"radius {d.radius_mm:.4f} mm is {d.radius_dev_pct:+.2f} % from the design's "
            f"{cap.radius_mm:.4f} mm (tolerance +/-{tol.radius_pct:g} %)"
        )
    if abs(d.sag_dev_um) > tol.sag_um:
        d.fail(
            f"sag {d.sag_um:.2f} um is {d.sag_dev_um:+.2f} um from the design's "
            f"{cap.sag_mm * 1e3:.2f} um (tolerance +/-{tol.sag_um:g} um)"
        )
    if d.form_rms_um is not None and d.form_rms_um > tol.form_rms_um:
        d.fail(f"form residual {d.form_rms_um:.3f} um RMS exceeds {tol.form_rms_um:g} um")


def _match_lattice(
    dimples: list[DimpleResult], design: Design, tol: Tolerances, x, notes
) -> dict[str, Any]:
    """Match centres to a lattice line: pitch between neighbours, missing dimples."""
    p = design.pitch_mm
    out: dict[str, Any] = {"design_pitch_mm": p, "checked": False, "pairs": [], "_pairs": []}
    placed = sorted((d for d in dimples if d.radius_mm is not None), key=lambda d: d.x_mm)
    if len(placed) < 2:
        out["note"] = "fewer than two fitted dimples: no pitch to measure"
        return out
    xs = np.array([d.x_mm for d in placed])
    gaps = np.diff(xs)
    med = float(np.median(gaps))
    match = None
    for mm_, nn_, label in _LATTICE_VECTORS:
        L = p * math.sqrt(mm_ * mm_ + mm_ * nn_ + nn_ * nn_)
        k = max(1, round(med / L))
        if abs(med / k - L) <= FIT.lattice_match_frac * L:
            match = (L, label, k)
            break
    if match is None:
        out["note"] = (
            f"neighbour spacing {med:.4f} mm is not that of a lattice line through "
            "centres: the scan is not along a row; pitch not checked"
        )
        notes.append(out["note"])
        return out
    L, label, _ = match
    n = np.concatenate([[0], np.cumsum(np.maximum(1, np.rint(gaps / L)).astype(int))])
    s0 = float(np.mean(xs - n * L))
    out.update(checked=True, spacing_mm=L, line=label)
    for d, ni in zip(placed, n, strict=True):
        d.lattice_n = int(ni)
        d.lattice_error_um = (d.x_mm - (s0 + ni * L)) * 1e3
    for i in range(len(placed) - 1):
        a, b = placed[i], placed[i + 1]
        if n[i + 1] - n[i] != 1:
            continue
        g = b.x_mm - a.x_mm
        dev = (g - L) * 1e3
        ok = abs(dev) <= tol.pitch_um
        out["_pairs"].append((a, b, g, dev, ok))
        if not ok:
            for d, other in ((a, b), (b, a)):
                d.fail(
                    f"pitch to the dimple at x={other.x_mm:.4f} mm is {g:.5f} mm, "
                    f"{dev:+.2f} um from {L:.5f} mm (tolerance +/-{tol.pitch_um:g} um)"
                )
    # lattice positions between found dimples where none stands (beyond the first and the
    # last the scan may simply have left the dimple field)
    occupied = [dd.x_mm for dd in dimples]
    for k in range(int(n[0]) + 1, int(n[-1])):
        pos = s0 + k * L
        if not any(abs(o - pos) < FIT.lattice_occupy_frac * L for o in occupied):
            d = DimpleResult(index=-1, x_mm=pos, missing=True, lattice_n=int(k))
            d.fail("no dimple found where the lattice puts one")
            dimples.append(d)
    return out


def _lighting(
    dimples: list[DimpleResult], design: Design, tol: Tolerances, notes: list[str]
) -> None:
    try:
        from ..optics import sensitivity  # type: ignore[attr-defined]
    except ImportError:
        notes.append("substrate.optics is not available: lighting-direction error not checked")
        return
    for d in dimples:
        if d.radius_mm is None or d.sag_um is None:
            continue
        s = sensitivity(design, d.radius_mm, d.sag_um * 1e-3, chord_mm=d.diameter_mm)
        d.lighting_deg = float(s["max_deg"])
        if d.lighting_deg > tol.lighting_deg:
            d.fail(
                f"lighting-direction error {d.lighting_deg:.2f} deg exceeds "
                f"{tol.lighting_deg:g} deg"
            )


# -- report -------------------------------------------------------------------------------
def _template(
    design: Design, pol: str, e_mm: float, half_mm: float, step_mm: float, tip_um: float | None
):
    """Design section at offset e from a centre: (dx_mm, z_um), tip-dilated if a tip is given."""
    from ..export.profiles import ProfileLine, reference_profile

    c = design.lattice.centers[0]
    u = np.array(
        [
            math.cos(math.radians(design.lattice_angle_deg)),
            math.sin(math.radians(design.lattice_angle_deg)),
        ]
    )
    nrm = np.array([-u[1], u[0]])
    start = c - half_mm * u + e_mm * nrm
    end = c + half_mm * u + e_mm * nrm
    line = ProfileLine("template", tuple(start), tuple(end), "design section")
    prof = reference_profile(
        design, line, polarity=pol, step_mm=step_mm, tip_radius_um=tip_um or None
    )
    z = prof.z_tip_um if prof.z_tip_um is not None else prof.z_um
    return prof.x_mm - half_mm, z


def write_report(result: CheckResult, path: str | Path) -> Path:
    """PNG: the levelled scan against the design, and each dimple's residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_open

    arr = result._arrays
    x, z = arr["x"], arr["z_level_um"]
    design, pol = result.design, result.polarity
    tip_um = result.scan.get("tip_radius_um")
    half = 0.5 * design.pitch_mm  # to the midpoint between neighbours along a row
    step_ref = min(max(result.scan["step_mm"], 2e-4), 2e-3)
    fitted = [d for d in result.dimples if d._fit]
    # design reference along the scan: the design section placed at each fitted centre
    ref = np.zeros_like(z)
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    for d in fitted:
        key = round(d.apex_offset_mm, 4)
        if key not in cache:
            cache[key] = _template(design, pol, key, half, step_ref, tip_um)
        tx, tz = cache[key]
        m = np.abs(x - d.x_mm) <= half
        ref[m] = np.interp(x[m] - d.x_mm, tx, tz)
    panels = sorted(fitted, key=lambda d: (d.verdict == "pass", d.x_mm))[: FIT.report_max_panels]
    panels.sort(key=lambda d: d.x_mm)
    ncol = 4
    nrow = math.ceil(len(panels) / ncol) if panels else 0
    bad = [d for d in result.dimples if d.verdict != "pass"]
    summary = [f"#{d.index} x={d.x_mm:.4f} mm: {'; '.join(d.reasons)}"[:200] for d in bad[:6]]
    if len(bad) > 6:
        summary.append(f"... and {len(bad) - 6} more")
    if not bad:
        summary = result.reasons[:2]
    height_in = 6 + 2.6 * nrow
    fig = plt.figure(figsize=(14, height_in))
    gs = fig.add_gridspec(
        2 + nrow,
        ncol,
        height_ratios=[2.2, 1.2] + [1.3] * nrow,
        hspace=0.6,
        wspace=0.3,
        bottom=0.06 + 0.16 * len(summary) / height_in,
        top=0.95,
        right=0.88,
    )
    ax = fig.add_subplot(gs[0, :])
    ax.plot(x, z, lw=0.8, color="0.2", label="measured (levelled)")
    if fitted:
        ax.plot(x, ref, lw=0.8, color="tab:blue", alpha=0.8, label="design reference")
    land = arr["land"]
    ax.plot(x[land], z[land], ".", ms=1.5, color="tab:green", label="land used for levelling")
    for d in result.dimples:
        col = "tab:green" if d.verdict == "pass" else "tab:red"
        ax.axvline(d.x_mm, color=col, lw=0.6, ls=":")
        ax.text(
            d.x_mm,
            0.5,
            f"#{d.index}",
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="center",
            color=col,
            fontsize=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1},
        )
    ax.set_xlabel("x along the scan (mm)")
    ax.set_ylabel("z (um)")
    v = result.verdict.upper()
    ax.set_title(
        f"{Path(result.scan['source']).name} vs {design.name} ({pol}): {v}  "
        f"[{len(result.dimples)} dimples, "
        f"tilt removed {result.leveling['tilt_um_per_mm']:.3g} um/mm]",
        color="tab:green" if result.verdict == "pass" else "tab:red",
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    if summary:
        fig.text(0.01, 0.005, "\n".join(summary), fontsize=7, color="tab:red", va="bottom")
    ax2 = fig.add_subplot(gs[1, :], sharex=ax)
    if fitted:
        inside = np.zeros(len(x), bool)
        for d in fitted:
            inside |= np.abs(x - d.x_mm) <= d._fit["half_chord"] - d._fit["band"]
        ax2.plot(x[inside], (z - ref)[inside], ",", color="tab:purple")
    ax2.set_ylabel("measured - design (um)")
    ax2.set_xlabel("x along the scan (mm)")
    ax2.set_title("deviation from the design inside the rim bands", fontsize=9)
    tol = result.tolerances
    for k, d in enumerate(panels):
        axp = fig.add_subplot(gs[2 + k // ncol, k % ncol])
        f = d._fit
        dx = (f["x"] - d.x_mm) * 1e3
        axp.plot(dx[f["inl"]], f["res_um"][f["inl"]], ",", color="0.2")
        if (~f["inl"]).any():
            axp.plot(dx[~f["inl"]], f["res_um"][~f["inl"]], "x", ms=3, color="tab:orange")
        for sgn in (1, -1):
            axp.axhline(sgn * tol.form_rms_um, color="0.6", lw=0.6, ls="--")
        lim = max(3 * tol.form_rms_um, 1.2 * float(np.max(np.abs(f["res_um"][f["inl"]]))))
        axp.set_ylim(-lim, lim)
        col = "tab:green" if d.verdict == "pass" else "tab:red"
        axp.set_title(
            f"#{d.index} x={d.x_mm:.3f}  R={d.radius_mm:.4f} mm  sag={d.sag_um:.1f} um\n"
            f"form {d.form_rms_um:.3f} um RMS  {d.verdict.upper()}",
            fontsize=8,
            color=col,
        )
        axp.tick_params(labelsize=7)
        axp.set_xlabel("x - centre (um)", fontsize=7)
        if k % ncol == 0:
            axp.set_ylabel("residual to circle (um)", fontsize=7)
    with atomic_open(path) as fh:
        fig.savefig(fh, format="png", dpi=90, metadata={"Software": None})
    plt.close(fig)
    return Path(path)
