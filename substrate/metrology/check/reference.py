"""What every dimple is measured against: the plate's form over the scanned area (bow, warp:
a low-order polynomial through the land, reported as a field of its own) and, on it, each
dimple's own local reference (a line through the land on both sides of it, a plane through
the land annulus around it), with an uncertainty that keeps the land's smooth departure
from that reference as a systematic term (it is not divided by the square root of the
samples: neighbouring land points share it), beside the noise that averages out.

Arrays only (mm); heights with the features pointing down, the land near 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .params import FIT

__all__ = ["LocalRef", "PlateForm", "diff_sigma", "fit_form", "local_reference", "model_terms",
           "sectors_seen",
           "white_sigma"]

#: a local reference needs this many land points on a side (a line) or in a sector (a map)
MIN_SIDE_POINTS = 4
#: sectors of the land annulus around a dimple; an unseen arc this many sectors long or
#: longer (half the circle) leaves the plane through the rest an extrapolation
SECTORS = 8
MAX_UNSEEN_RUN = 4


def white_sigma(r: np.ndarray) -> float:
    """The white noise in a sequence of neighbouring residuals, from its successive
    differences (a smooth form cancels in them), robust, never below the floor."""
    r = r[np.isfinite(r)]
    if len(r) < 3:
        return FIT.sigma_floor_mm
    d = np.diff(r)
    return max(1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2),
               FIT.sigma_floor_mm)


def diff_sigma(d: np.ndarray) -> float:
    """The white noise of points from their neighbours' differences ``d``, robust."""
    d = d[np.isfinite(d)]
    if len(d) < 3:
        return FIT.sigma_floor_mm
    return max(1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2),
               FIT.sigma_floor_mm)


def _terms(u: np.ndarray, v: np.ndarray | None, deg: int) -> np.ndarray:
    """Monomials of total degree <= deg in u (and v): the columns of the form's fit."""
    if v is None:
        return np.column_stack([u**k for k in range(deg + 1)])
    return np.column_stack([u**i * v**j for k in range(deg + 1) for j in range(k + 1)
                            for i in (k - j,)])


@dataclass
class PlateForm:
    """The plate's form over the land: a polynomial of ``degree`` in (x - xc) / s (and
    (y - yc) / s), heights in mm; ``pv_um`` its departure from its own best plane (line)
    over the land it was fitted on, peak to valley; ``rms_um`` the land's residual."""

    coef: np.ndarray
    degree: int
    centre: tuple[float, ...]
    scale: float
    pv_um: float
    rms_um: float
    points: int

    def __call__(self, x: Any, y: Any = None) -> np.ndarray:
        """The form at x (, y), broadcast (a row by a column makes the grid, one term at a
        time: no (points x terms) temporary)."""
        u = (np.asarray(x, float) - self.centre[0]) / self.scale
        if y is None:
            return sum(c * u**k for k, c in enumerate(self.coef))  # type: ignore[return-value]
        v = (np.asarray(y, float) - self.centre[1]) / self.scale
        if u.ndim == 2 and v.ndim == 2 and u.shape[1] == 1 and v.shape[0] == 1:
            # a column by a row: the sum of c u^a v^b is (powers of u) C (powers of v)^T,
            # one matrix product instead of a full-grid pass per term
            n = self.degree + 1
            C = np.zeros((n, n))
            k = 0
            for deg in range(n):
                for j in range(deg + 1):
                    C[deg - j, j] = self.coef[k]
                    k += 1
            U = u[:, 0, None] ** np.arange(n)
            V = v[0, :, None] ** np.arange(n)
            return U @ C @ V.T
        out = np.zeros(np.broadcast(u, v).shape)
        k = 0
        for deg in range(self.degree + 1):
            for j in range(deg + 1):
                out += self.coef[k] * (u ** (deg - j) * v**j)
                k += 1
        return out

    def linear(self) -> tuple[float, ...]:
        """The form's slope(s) at its centre: its plane (line), the rigid tilt of the part;
        what the gradient adds elsewhere is the plate's own bow."""
        if self.degree < 1:
            return (0.0,) * len(self.centre)
        return tuple(float(c) / self.scale for c in self.coef[1 : 1 + len(self.centre)])

    def gradient(self, x: float, y: float) -> tuple[float, float]:
        """d/dx, d/dy of the form at a point (mm/mm)."""
        h = 1e-4 * self.scale
        return (float(self(x + h, y) - self(x - h, y)) / (2 * h),
                float(self(x, y + h) - self(x, y - h)) / (2 * h))

    def to_json(self) -> dict[str, object]:
        """PV, residual and the low-order terms (um, per mm^k about the centre)."""
        two = len(self.centre) == 2
        names = (["1", "x", "y", "x2", "xy", "y2", "x3", "x2y", "xy2", "y3"] if two
                 else ["1", "x", "x2", "x3", "x4"])
        powers = ([0, 1, 1, 2, 2, 2, 3, 3, 3, 3] if two else [0, 1, 2, 3, 4])
        terms = {names[k]: float(c * 1e3 / self.scale ** powers[k])
                 for k, c in enumerate(self.coef) if k < len(names)}
        return {"model": f"polynomial of degree {self.degree} through the land",
                "pv_um": round(self.pv_um, 4), "land_rms_um": round(self.rms_um, 4),
                "centre_mm": [round(c, 4) for c in self.centre], "terms_um": terms,
                "land_points": self.points}


def _huber_start(A: np.ndarray, z: np.ndarray, inl: np.ndarray, iters: int = 50) -> np.ndarray:
    """A Huber M-estimate of the coefficients (iteratively reweighted least squares, the
    scale from the residuals' MAD), from which the clipping starts. Clipping at a few sigmas
    from the plain least-squares fit collapses when a few tall spikes bend that fit by more
    than the land's noise over most of the land: the bent fit keeps a handful of points and
    the form runs wild between them (a master line with 50 um spikes in its lead-in kept 18
    of 455 land points). Huber's loss is convex, so the estimate cannot collapse, and a
    spike's pull is bounded by its weight."""
    if inl.sum() <= A.shape[1]:
        return np.zeros(A.shape[1])
    Ai, zi = A[inl], z[inl]
    coef, *_ = np.linalg.lstsq(Ai, zi, rcond=None)
    for _ in range(iters):
        r = zi - Ai @ coef
        sig = max(1.4826 * float(np.median(np.abs(r - np.median(r)))), FIT.sigma_floor_mm)
        w = np.sqrt(np.minimum(1.0, 1.345 * sig / np.maximum(np.abs(r), 1e-300)))
        new, *_ = np.linalg.lstsq(Ai * w[:, None], zi * w, rcond=None)
        done = float(np.max(np.abs(Ai @ (new - coef)))) < 1e-3 * FIT.sigma_floor_mm
        coef = new
        if done:
            break
    return coef


def fit_form(x: np.ndarray, z: np.ndarray, deg: int, y: np.ndarray | None = None,
             ) -> PlateForm:
    """The plate's form through land points (x[, y], z), robust: from a Huber estimate,
    debris and the features' edges clipped at 4 robust sigmas (up to four passes), then
    least squares over the points kept."""
    centre = (float(np.mean(x)),) if y is None else (float(np.mean(x)), float(np.mean(y)))
    ext = float(np.ptp(x)) if y is None else max(float(np.ptp(x)), float(np.ptp(y)))
    s = max(ext / 2, 1e-6)
    u = (x - centre[0]) / s
    v = None if y is None else (y - centre[1]) / s
    A = _terms(u, v, deg)
    inl = np.isfinite(z)
    coef = _huber_start(A, z, inl)
    for _ in range(4):
        if inl.sum() <= A.shape[1]:
            break
        r = z - A @ coef
        sig = max(1.4826 * float(np.median(np.abs(r[inl] - np.median(r[inl])))),
                  FIT.sigma_floor_mm)
        new = np.isfinite(z) & (np.abs(r) <= FIT.clip_sigma * sig + FIT.sigma_floor_mm)
        if np.array_equal(new, inl) or new.sum() <= A.shape[1]:
            break
        inl = new
        coef, *_ = np.linalg.lstsq(A[inl], z[inl], rcond=None)
    if inl.sum() > A.shape[1]:  # least squares over what is kept
        coef, *_ = np.linalg.lstsq(A[inl], z[inl], rcond=None)
    r = z - A @ coef
    flat = coef.copy()
    flat[len(coef) if deg < 1 else (2 if y is None else 3):] = 0.0  # the plane (line) part
    curved = A[inl] @ (coef - flat)
    lin = A[inl][:, : (2 if y is None else 3)]
    if curved.size > lin.shape[1]:
        cc, *_ = np.linalg.lstsq(lin, curved, rcond=None)
        curved = curved - lin @ cc
    pv = float(np.ptp(curved)) * 1e3 if curved.size else 0.0
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) * 1e3 if inl.any() else math.nan
    return PlateForm(coef, deg, centre, s, pv, rms, int(inl.sum()))


def model_terms(c: float, bow_slope: float) -> tuple[float, float]:
    """Standard uncertainties (position, sag; mm) of not knowing whether a cap on a bowed
    plate is turned with the land under it (the plate bent after the caps were made) or
    stands upright on it (caps made on the bowed plate): the foot of its centre moves by
    c beta, its sag by c beta^2 / 2 between the two (rectangular)."""
    b = abs(bow_slope)
    return c * b / math.sqrt(3), c * b * b / 2 / math.sqrt(3)


@dataclass
class LocalRef:
    """A dimple's own reference (features-down frame, mm): its height ``h0`` at the dimple's
    centre and its slope(s); ``u_stat`` the noise's share of the uncertainty of h0 (averages
    over the land points), ``u_smooth`` the land's smooth departure from it (systematic);
    ``points`` the land points used; ``why`` set when there is too little land to say."""

    h0: float
    slope: tuple[float, ...]
    u_stat: float
    u_smooth: float
    points: int
    why: str | None = None

    @property
    def u(self) -> float:
        return math.hypot(self.u_stat, self.u_smooth)

    def at(self, x: np.ndarray, x0: float, y: np.ndarray | None = None,
           y0: float = 0.0) -> np.ndarray:
        out = self.h0 + self.slope[0] * (x - x0)
        return out if y is None else out + self.slope[1] * (y - y0)


def local_reference(x: np.ndarray, z: np.ndarray, x0: float, noise: float,
                    y: np.ndarray | None = None, y0: float = 0.0) -> LocalRef:
    """The line (plane with ``y``) through land points about a dimple at x0 (, y0), robust;
    ``noise``: the white noise of one land point (its share averages, the rest does not)."""
    u = x - x0
    cols = [np.ones_like(u), u] + ([] if y is None else [y - y0])
    A = np.column_stack(cols)
    inl = np.isfinite(z)
    p = np.zeros(A.shape[1])
    for _ in range(4):
        if inl.sum() <= A.shape[1]:
            return LocalRef(0.0, (0.0,) * (A.shape[1] - 1), math.inf, math.inf, int(inl.sum()),
                            "too few land points beside it")
        p, *_ = np.linalg.lstsq(A[inl], z[inl], rcond=None)
        r = z - A @ p
        sig = max(1.4826 * float(np.median(np.abs(r[inl] - np.median(r[inl])))), noise,
                  FIT.sigma_floor_mm)
        new = np.isfinite(z) & (np.abs(r) <= FIT.clip_sigma * sig + FIT.sigma_floor_mm)
        if np.array_equal(new, inl):
            break
        inl = new
    r = (z - A @ p)[inl]
    n = int(inl.sum())
    cov0 = float(np.linalg.pinv(A[inl].T @ A[inl])[0, 0])
    u_stat = noise * math.sqrt(max(cov0, 1.0 / n))
    u_smooth = math.sqrt(max(float(np.mean(r * r)) - noise * noise, 0.0))
    return LocalRef(float(p[0]), tuple(float(v) for v in p[1:]), u_stat, u_smooth, n)


def sectors_seen(dx: np.ndarray, dy: np.ndarray) -> tuple[int, int]:
    """(sectors of the annulus holding land, longest circular run of sectors without)."""
    ang = np.floor((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * SECTORS).astype(int)
    counts = np.bincount(np.clip(ang, 0, SECTORS - 1), minlength=SECTORS)
    seen = counts >= MIN_SIDE_POINTS
    if seen.all():
        return SECTORS, 0
    if not seen.any():
        return 0, SECTORS
    ring = np.concatenate([seen, seen])
    run = best = 0
    for s in ring:
        run = 0 if s else run + 1
        best = max(best, run)
    return int(seen.sum()), min(best, SECTORS)
