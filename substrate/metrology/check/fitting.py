"""The check's numerics, on plain arrays (mm, features pointing down, land on top): robust
scale and lines, levelling, candidate runs, circle fits, the off-apex line model."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import FIT

__all__ = [
    "Candidate",
    "CircleFit",
    "ar1_inflation",
    "bin_average",
    "candidates",
    "circle_fit",
    "envelope_line",
    "fit_deep",
    "kasa",
    "level_line",
    "line_offset_model",
    "line_offset_params",
    "line_uncertainty",
    "on_apex_run_width",
    "rim_band",
    "robust_line",
    "robust_sigma",
    "runs",
    "theil_sen",
]


def robust_sigma(r: np.ndarray) -> float:
    """Scale of residuals from their median absolute deviation, never below the floor."""
    if len(r) == 0:
        return FIT.sigma_floor_mm
    return max(1.4826 * float(np.median(np.abs(r - np.median(r)))), FIT.sigma_floor_mm)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the True runs of ``mask``."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def envelope_line(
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
    return theil_sen(np.asarray(px), np.asarray(pz))


def theil_sen(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) of the Theil-Sen line: the median of the slopes between every pair
    of points of distinct x, the intercept median(y) - slope median(x) (as
    ``scipy.stats.theilslopes`` with its default ``method="separate"``; importing
    ``scipy.stats`` costs 1.3 s, most of a 32,000-point line's check)."""
    i, j = np.triu_indices(len(x), 1)
    dx = x[j] - x[i]
    ok = dx != 0
    slope = float(np.median((y[j] - y[i])[ok] / dx[ok])) if ok.any() else 0.0
    return slope, float(np.median(y) - slope * np.median(x))


def robust_line(
    x: np.ndarray, z: np.ndarray, start: tuple[float, float]
) -> tuple[float, float, np.ndarray]:
    """Line through land points, robust to debris and scratches: (slope, intercept, inliers)."""
    from scipy.optimize import least_squares

    x0 = float(np.mean(x))
    m0, b0 = start
    p0 = np.array([m0, b0 + m0 * x0])
    f_scale = max(3 * robust_sigma(z - (m0 * x + b0)), 1e-5)
    sol = least_squares(lambda p: z - (p[0] * (x - x0) + p[1]), p0, loss="soft_l1", f_scale=f_scale)
    m, c = sol.x
    inl = np.ones(len(x), bool)
    for _ in range(3):
        r = z - (m * (x - x0) + c)
        inl = np.abs(r - np.median(r[inl])) <= FIT.clip_sigma * robust_sigma(r[inl])
        if inl.sum() < 2:
            break
        m, c = np.polyfit(x[inl] - x0, z[inl], 1)
    return float(m), float(c - m * x0), inl


def level_line(
    x: np.ndarray, zd: np.ndarray, land: np.ndarray, env: tuple[float, float]
) -> tuple[float, float, np.ndarray, str]:
    """The land line (slope, intercept, inliers among the land points, method).

    Methods: "land" (a robust line through the land); "land offset, envelope tilt" when the
    land's inliers are too few or span too little of the scan to give the tilt; "envelope"
    when there is no land to speak of.
    """
    inl = np.zeros(0, bool)
    if int(land.sum()) < FIT.min_land_points:
        return env[0], env[1], inl, "envelope"
    m, b, inl = robust_line(x[land], zd[land], env)
    xl = x[land][inl]
    span = x[-1] - x[0]
    if xl.size < FIT.min_land_points or (xl.max() - xl.min()) < FIT.min_land_span_frac * span:
        m = env[0]
        b = float(np.median(zd[land] - m * x[land]))
        return m, b, inl, "land offset, envelope tilt"
    return m, b, inl, "land"


def kasa(x: np.ndarray, z: np.ndarray) -> tuple[float, float, float] | None:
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
        new = np.abs(d) <= FIT.clip_sigma * robust_sigma(d[keep]) + FIT.sigma_floor_mm
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
    return out


@dataclass
class CircleFit:
    """A lower arc z = zc - sqrt(R^2 - (x - x0)^2) fitted by vertical least squares."""

    x0: float
    zc: float
    R: float
    res: np.ndarray  # residuals of every point given
    inl: np.ndarray  # inliers
    cov: np.ndarray  # (3, 3) covariance of (x0, zc, R) from the residuals
    d_lateral: np.ndarray  # (3,) change of (x0, zc, R) per unit relative error of the x scale
    n_eff: float  # independent residuals (correlation of neighbours allowed for)


def ar1_inflation(r: np.ndarray) -> float:
    """Variance factor (1 + rho) / (1 - rho) of residuals whose neighbours correlate by rho
    (form error and filtered noise are not white), at least 1."""
    if len(r) < 8:
        return 1.0
    d = r - r.mean()
    den = float(np.dot(d, d))
    rho = float(np.dot(d[1:], d[:-1]) / den) if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.995)
    return min((1 + rho) / (1 - rho), len(r) / 4)


def _circle_model(p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.sqrt(np.clip(p[2] ** 2 - (u - p[0]) ** 2, 1e-18, None))
    return p[1] - s, s


def _circle_jac(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d(model)/d(x0, zc, R)."""
    _, s = _circle_model(p, u)
    return np.column_stack([-(u - p[0]) / s, np.ones_like(u), -p[2] / s])


def bin_average(x: np.ndarray, z: np.ndarray, n_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Means of consecutive runs of points, at most ``n_max`` of them (a dense line fitted
    as fast as a coarse one; a bin spans far less than the curvature changes over)."""
    k = -(-len(x) // n_max)
    if k <= 1:
        return x, z
    m = len(x) // k * k
    xb, zb = x[:m].reshape(-1, k).mean(axis=1), z[:m].reshape(-1, k).mean(axis=1)
    if m < len(x):
        xb, zb = np.append(xb, x[m:].mean()), np.append(zb, z[m:].mean())
    return xb, zb


def circle_fit(x: np.ndarray, z: np.ndarray, p0: tuple[float, float, float]) -> CircleFit:
    """Lower arc by vertical least squares, outliers clipped; with its covariance and its
    sensitivity to the lateral scale."""
    from scipy.optimize import least_squares

    xm = float(np.mean(x))
    u = x - xm

    def fun(p, uu, zz):
        return zz - _circle_model(p, uu)[0]

    def jac(p, uu, zz):
        return -_circle_jac(p, uu)

    p = np.array([p0[0] - xm, p0[1], p0[2]], float)
    r0 = fun(p, u, z)
    sol = least_squares(
        fun, p, jac=jac, args=(u, z), loss="soft_l1", f_scale=max(3 * robust_sigma(r0), 1e-5)
    )
    p = sol.x
    inl = np.ones(len(x), bool)
    for _ in range(3):
        r = fun(p, u, z)
        new = np.abs(r) <= FIT.clip_sigma * robust_sigma(r[inl]) + FIT.sigma_floor_mm
        if new.sum() < FIT.min_fit_points:
            break
        inl = new
        p = least_squares(fun, p, jac=jac, args=(u[inl], z[inl])).x
    r = fun(p, u, z)
    J = _circle_jac(p, u[inl])
    JtJ_inv = np.linalg.pinv(J.T @ J)
    ri = r[inl]
    n = len(ri)
    infl = ar1_inflation(ri)
    s2 = float(np.dot(ri, ri)) / max(n - 3, 1)
    cov = s2 * infl * JtJ_inv
    _, sq = _circle_model(p, u[inl])
    d_lat = JtJ_inv @ (J.T @ ((u[inl] - p[0]) ** 2 / sq))
    return CircleFit(float(p[0] + xm), float(p[1]), float(abs(p[2])), r, inl, cov, d_lat,
                     n / infl)


def line_uncertainty(x: np.ndarray, r: np.ndarray) -> tuple[float, float, float]:
    """(mean x, standard uncertainty of the line at it, of its slope) of a straight line
    fitted to points ``x`` with residuals ``r`` (neighbour correlation allowed for)."""
    n = len(x)
    if n < 3:
        return (float(x.mean()) if n else 0.0), math.inf, math.inf
    xb = float(x.mean())
    s2 = float(np.dot(r, r)) / (n - 2) * ar1_inflation(r)
    sxx = float(np.dot(x - xb, x - xb))
    return xb, math.sqrt(s2 / n), math.sqrt(s2 / sxx) if sxx > 0 else math.inf


def rim_band(half_chord: float, r_tip: float, step: float) -> float:
    """Width left out of the circle fit at each rim (mm)."""
    return max(FIT.rim_band_frac * half_chord, FIT.rim_band_tips * r_tip, FIT.rim_band_steps * step)


def line_offset_params(s: np.ndarray, delta: np.ndarray, dtol: float
                       ) -> tuple[float, float, float]:
    """(alpha, beta, s_mean): the offset e(s) = |alpha + beta (s - s_mean)| of a straight
    line from a straight row, fitted robustly to squared offsets ``delta``."""
    from scipy.optimize import least_squares

    sm = float(s.mean())
    t = s - sm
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
    return float(a), float(bb), sm


def line_offset_model(s: np.ndarray, delta: np.ndarray, dtol: float) -> np.ndarray:
    """Offset e(s) at each of ``s`` (see :func:`line_offset_params`)."""
    a, bb, sm = line_offset_params(s, delta, dtol)
    return np.abs(a + bb * (s - sm))


# -- candidate dimples ---------------------------------------------------------------------
@dataclass
class Candidate:
    """A run of the profile deep enough to be a dimple, and what it turned out to be."""

    i0: int
    i1: int
    kind: str = "dimple"  # dimple | partial | spike | wide | deep
    circle: tuple[float, float, float] | None = None  # (x0, zc, R) from the deep part
    half_chord: float = 0.0

    def extent(self, x: np.ndarray) -> tuple[float, float]:
        if self.circle is not None and self.half_chord > 0:
            return self.circle[0] - self.half_chord, self.circle[0] + self.half_chord
        w = x[self.i1] - x[self.i0]
        return x[self.i0] - 0.5 * w, x[self.i1] + 0.5 * w


def on_apex_run_width(radius: float, sag: float) -> float:
    """Width of a cap's run deeper than the detection depth, on a line through its apex."""
    lev = radius - (1 - FIT.detect_depth_frac) * sag
    return 2 * math.sqrt(max(radius * radius - lev * lev, 0.0))


def candidates(x: np.ndarray, r: np.ndarray, sag: float, run_width: float) -> list[Candidate]:
    """Runs of ``r`` (below the land) deeper than the detection depth of a cap of ``sag``,
    neighbours merged, each named a dimple, a spike, too wide, or too deep against
    ``run_width`` (a stretch deeper than any cap of the design as wide as a spike is a
    feature of another design, not a dropout)."""
    below = r < -FIT.detect_depth_frac * sag
    too_deep = r < -FIT.max_depth_frac * sag
    merged: list[list[int]] = []
    for i0, i1 in runs(below):
        if merged:
            j0, j1 = merged[-1]
            if x[i0] - x[j1] < 0.5 * run_width and x[i1] - x[j0] <= FIT.max_run_frac * run_width:
                merged[-1][1] = i1
                continue
        merged.append([i0, i1])
    out = []
    for i0, i1 in merged:
        w = x[i1] - x[i0]
        deep_w = max((x[b] - x[a] for a, b in runs(too_deep[i0 : i1 + 1] )), default=-1.0)
        # how much of it is deep: spikes merged across land are not a cap (a cap is deep
        # all the way across, but for debris on it)
        below_w = sum(x[i0 + b] - x[i0 + a] for a, b in runs(below[i0 : i1 + 1]))
        kind = (
            "deep"
            if deep_w >= FIT.min_run_frac * run_width
            else "spike"
            if below_w < FIT.min_run_frac * run_width  # (below_w <= w: inside the run)
            else "wide"
            if w > FIT.max_run_frac * run_width
            else "dimple"
        )
        if kind == "spike":  # each spike alone: the land between them stays land
            out += [Candidate(i0 + a, i0 + b, kind) for a, b in runs(below[i0 : i1 + 1])]
        else:
            out.append(Candidate(i0, i1, kind))
    return out


def fit_deep(c: Candidate, x: np.ndarray, r: np.ndarray, sag: float, radius: float) -> None:
    """First circle from the deep part of a run (robust algebraic fit)."""
    if c.kind in ("spike", "wide", "deep"):
        return
    sl = slice(c.i0, c.i1 + 1)
    deep = (r[sl] < -FIT.detect_depth_frac * sag) & (r[sl] > -FIT.max_depth_frac * sag)
    circ = kasa(x[sl][deep], r[sl][deep])
    if circ is None or not (0 < circ[1] < circ[2]) or circ[2] > 20 * radius:
        c.circle, c.half_chord = None, 0.0
        return
    c.circle = circ
    c.half_chord = math.sqrt(circ[2] ** 2 - circ[1] ** 2)
