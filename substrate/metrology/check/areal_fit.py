"""The areal check's numerics on plain arrays (mm; heights levelled with the features
pointing down): block means of a large map, a robust plane, connected deep regions, sphere
fits on the measured points only, and the rigid registration of a lattice."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .decision import K_PLANE, Measured, measured
from .fitting import ar1_inflation, robust_sigma
from .params import FIT

__all__ = [
    "SphereFit",
    "apply_rigid",
    "block_means",
    "deep_regions",
    "fit_rigid",
    "own_region",
    "positions",
    "robust_plane",
    "sphere_fit",
]

#: rows of the full map handled at once (bounds the temporaries of a 10,000 x 10,000 map)
_STRIP_ROWS = 512


def block_means(z: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean of each b x b block over its measured pixels (NaN if none), measured fraction);
    a map's last partial blocks are left out. Works in strips: no full-size temporary."""
    nx, ny = (z.shape[0] // b) * b, (z.shape[1] // b) * b
    out = np.full((nx // b, ny // b), np.nan)
    frac = np.zeros((nx // b, ny // b))
    step = max(b, (_STRIP_ROWS // b) * b)
    for i0 in range(0, nx, step):
        blk = z[i0 : min(i0 + step, nx), :ny]
        ok = np.isfinite(blk)
        s = np.where(ok, blk, 0.0).reshape(-1, b, ny // b, b).sum(axis=(1, 3))
        n = ok.reshape(-1, b, ny // b, b).sum(axis=(1, 3))
        rows = slice(i0 // b, i0 // b + s.shape[0])
        with np.errstate(invalid="ignore", divide="ignore"):
            out[rows] = np.where(n > 0, s / np.maximum(n, 1), np.nan)
        frac[rows] = n / (b * b)
    return out, frac


def robust_plane(x: np.ndarray, y: np.ndarray, z: np.ndarray, keep: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, float]:
    """Plane z = p0 + p1 (x - xm) + p2 (y - ym) through the points, outliers (debris, the
    features left in) clipped: (coefficients with xm, ym appended, inliers, robust sigma)."""
    xm, ym = float(np.mean(x)), float(np.mean(y))
    u, v = x - xm, y - ym
    inl = np.ones(len(z), bool) if keep is None else keep.copy()
    p = np.array([float(np.median(z[inl])) if inl.any() else 0.0, 0.0, 0.0])
    for _ in range(6):
        if inl.sum() < 3:
            break
        A = np.column_stack([np.ones(int(inl.sum())), u[inl], v[inl]])
        p, *_ = np.linalg.lstsq(A, z[inl], rcond=None)
        r = z - (p[0] + p[1] * u + p[2] * v)
        sig = robust_sigma(r[inl])
        new = np.abs(r - np.median(r[inl])) <= FIT.clip_sigma * sig + FIT.sigma_floor_mm
        if np.array_equal(new, inl):
            break
        inl = new
    r = z - (p[0] + p[1] * u + p[2] * v)
    return np.array([p[0], p[1], p[2], xm, ym]), inl, robust_sigma(r[inl])


def deep_regions(mask: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Connected regions (8-neighbour) of ``mask``: (row indices, column indices) of each."""
    from scipy import ndimage

    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return []
    idx = ndimage.find_objects(lab)
    out = []
    for k, sl in enumerate(idx, start=1):
        ii, jj = np.nonzero(lab[sl] == k)
        out.append((ii + sl[0].start, jj + sl[1].start))
    return out


@dataclass
class SphereFit:
    """A lower spherical cap z = zc - sqrt(R^2 - (x - x0)^2 - (y - y0)^2) fitted by vertical
    least squares on the measured points."""

    x0: float
    y0: float
    zc: float
    R: float
    cov: np.ndarray  # (4, 4) of (x0, y0, zc, R)
    d_lateral: np.ndarray  # (4,) change per unit relative error of the lateral scale
    sigma: float  # residual RMS of the inliers
    n: int
    n_eff: float


def _model(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.sqrt(np.clip(p[3] ** 2 - (x - p[0]) ** 2 - (y - p[1]) ** 2, 1e-18, None))
    return p[2] - s, s


def _jac(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    _, s = _model(p, x, y)
    return np.column_stack([-(x - p[0]) / s, -(y - p[1]) / s, np.ones_like(x), -p[3] / s])


def algebraic_sphere(x: np.ndarray, y: np.ndarray, z: np.ndarray
                     ) -> tuple[float, float, float, float] | None:
    """Linear sphere fit (x0, y0, zc, R), or None when degenerate."""
    xm, ym, zm = float(x.mean()), float(y.mean()), float(z.mean())
    u, v, w = x - xm, y - ym, z - zm
    A = np.column_stack([u, v, w, np.ones_like(u)])
    b = -(u * u + v * v + w * w)
    try:
        (D, E, F, G), *_ = np.linalg.lstsq(A, b, rcond=None)
    except np.linalg.LinAlgError:
        return None
    cx, cy, cz = -D / 2, -E / 2, -F / 2
    r2 = cx * cx + cy * cy + cz * cz - G
    if not r2 > 0:
        return None
    return float(cx + xm), float(cy + ym), float(cz + zm), math.sqrt(r2)


def _gauss_newton(p: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                  w: np.ndarray | None, iters: int = 30) -> np.ndarray:
    """Weighted Gauss-Newton for the cap's four parameters (a 4 x 4 system an iteration)."""
    for _ in range(iters):
        m, s = _model(p, x, y)
        r = z - m
        J = np.column_stack([-(x - p[0]) / s, -(y - p[1]) / s, np.ones_like(x), -p[3] / s])
        Jw = J if w is None else J * w[:, None]
        try:
            dp = np.linalg.solve(Jw.T @ J, Jw.T @ r)
        except np.linalg.LinAlgError:
            break
        p = p + dp
        if np.all(np.abs(dp) < 1e-12 + 1e-10 * np.abs(p)):
            break
    return p


def sphere_fit(x: np.ndarray, y: np.ndarray, z: np.ndarray,
               p0: tuple[float, float, float, float]) -> tuple[SphereFit, np.ndarray]:
    """The cap through the points: Huber-weighted Gauss-Newton, then outliers (debris,
    dropouts) clipped and refitted. Returns the fit and its inlier mask."""
    xm, ym = float(x.mean()), float(y.mean())
    u, v = x - xm, y - ym
    p = np.array([p0[0] - xm, p0[1] - ym, p0[2], p0[3]], float)
    for _ in range(3):  # Huber weights: large residuals count linearly
        r = z - _model(p, u, v)[0]
        c = 1.345 * max(robust_sigma(r), FIT.sigma_floor_mm)
        w = np.minimum(1.0, c / np.maximum(np.abs(r), 1e-300))
        p = _gauss_newton(p, u, v, z, w, iters=10)
    inl = np.ones(len(z), bool)
    for _ in range(3):
        r = z - _model(p, u, v)[0]
        new = np.abs(r) <= FIT.clip_sigma * robust_sigma(r[inl]) + FIT.sigma_floor_mm
        if new.sum() < FIT.min_fit_points or np.array_equal(new, inl):
            break
        inl = new
        p = _gauss_newton(p, u[inl], v[inl], z[inl], None)
    r = (z - _model(p, u, v)[0])[inl]
    J = _jac(p, u[inl], v[inl])
    JtJ_inv = np.linalg.pinv(J.T @ J)
    infl = ar1_inflation(r)
    n = len(r)
    cov = float(r @ r) / max(n - 4, 1) * infl * JtJ_inv
    _, s = _model(p, u[inl], v[inl])
    rr = (u[inl] - p[0]) ** 2 + (v[inl] - p[1]) ** 2
    d_lat = JtJ_inv @ (J.T @ (rr / s))
    fit = SphereFit(float(p[0] + xm), float(p[1] + ym), float(p[2]), float(abs(p[3])), cov,
                    d_lat, float(np.sqrt(np.mean(r * r))), n, n / infl)
    return fit, inl


def fit_rigid(sites: np.ndarray, got: np.ndarray, weights: np.ndarray | None = None,
              scale: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Small rotation theta, translation (tx, ty) and, with ``scale``, a scale change k
    mapping ``sites`` (about their mean) onto ``got``, by linear least squares:
    got = c + (1 + k) (s - c) + theta perp(s - c) + t. Returns (params, covariance) of
    (tx, ty, theta[, k]) from the residual scatter."""
    c = sites.mean(axis=0)
    d = sites - c
    n = len(sites)
    rows = [np.column_stack([np.ones(n), np.zeros(n), -d[:, 1]]),
            np.column_stack([np.zeros(n), np.ones(n), d[:, 0]])]
    if scale:
        rows[0] = np.column_stack([rows[0], d[:, 0]])
        rows[1] = np.column_stack([rows[1], d[:, 1]])
    A = np.vstack(rows)
    b = np.concatenate([got[:, 0] - sites[:, 0], got[:, 1] - sites[:, 1]])
    w = np.ones(2 * n) if weights is None else np.concatenate([weights, weights])
    Aw, bw = A * w[:, None], b * w
    p, *_ = np.linalg.lstsq(Aw, bw, rcond=None)
    r = b - A @ p
    dof = max(2 * n - A.shape[1], 1)
    s2 = float((r * w) @ (r * w)) / dof
    cov = np.linalg.pinv(Aw.T @ Aw) * s2
    return p, cov


def own_region(mask: np.ndarray, xw: np.ndarray, yw: np.ndarray, cx: float, cy: float
                ) -> np.ndarray:
    """This cap's part of ``mask``, not a neighbour's rim that the window reaches: the
    largest connected part that comes within half the mask's reach of (cx, cy) (a defect
    ringed by unmeasured points on the apex is an island nearer the centre, not the cap)."""
    from scipy import ndimage

    lab, n = ndimage.label(mask)
    if n <= 1:
        return mask
    ii, jj = np.nonzero(mask)
    d2 = (xw[ii, 0] - cx) ** 2 + (yw[0, jj] - cy) ** 2
    central = d2 <= 0.25 * float(d2.max())
    sizes = np.bincount(lab[ii, jj], minlength=n + 1)
    near = np.unique(lab[ii[central], jj[central]])
    return lab == int(near[np.argmax(sizes[near])])


#: most dimples a map's positions are judged one by one against the others' registration
#: (beyond, one dimple moves a registration on all of them by under 1/200 of its offset)
_LEAVE_ONE_OUT = 200


def apply_rigid(prm: np.ndarray, sites: np.ndarray, c0: np.ndarray) -> np.ndarray:
    """``sites`` moved by the small rotation and translation ``prm`` about ``c0``."""
    d = sites - c0
    return sites + prm[:2] + prm[2] * np.column_stack([-d[:, 1], d[:, 0]])


def positions(sites: np.ndarray, centres: np.ndarray, u_c: np.ndarray, keep: np.ndarray,
               lat: float, cum: float) -> list[tuple[Measured, tuple[float, float]]]:
    """Each centre's distance from its site (um, with its U: the radius of its coverage
    circle) and its (dx, dy), against the lattice registered on the ``keep`` dimples; while
    one dimple still moves that registration, on the others alone: its own offset is then
    neither absorbed by the fit nor counted in the scatter its uncertainty comes from."""
    prm, cov = fit_rigid(sites[keep], centres[keep])
    c0 = sites[keep].mean(axis=0)
    alone = 4 <= keep.sum() <= _LEAVE_ONE_OUT
    out = []
    for i in range(len(sites)):
        prm_i, cov_i, c_i = prm, cov, c0
        if alone and keep[i]:
            rest = keep.copy()
            rest[i] = False
            prm_i, cov_i = fit_rigid(sites[rest], centres[rest])
            c_i = sites[rest].mean(axis=0)
        dx, dy = (centres[i] - apply_rigid(prm_i, sites[i : i + 1], c_i)[0]) * 1e3
        J = np.array([[1, 0, -(sites[i, 1] - c_i[1])], [0, 1, sites[i, 0] - c_i[0]]])
        u_reg = np.sqrt(np.clip(np.diag(J @ cov_i @ J.T), 0, None)) * 1e3
        u_lat = float(np.hypot(*(centres[i] - c0))) * lat * 1e3
        ux, uy = math.hypot(u_c[i, 0] * 1e3, u_reg[0]), math.hypot(u_c[i, 1] * 1e3, u_reg[1])
        b = {"fit": max(ux, uy), "lateral": u_lat}  # u: a coordinate's, the larger
        out.append((measured(math.hypot(dx, dy), b, None, cum,
                             U=K_PLANE * math.sqrt(sum(v * v for v in b.values()))),
                    (float(dx), float(dy))))
    return out

