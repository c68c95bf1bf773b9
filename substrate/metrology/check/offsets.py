"""What a line's geometry says of each dimple's distance e from the line to its apex.

One straight line crosses a straight row, so the signed offsets of the dimples it crosses
are a straight-line function of position t along it: e_i = b_i + alpha + beta t_i, where
b_i is where a stated line (``--line``, stage coordinates) puts it (0 without one) and
alpha + beta t the line's placement error. The operator's apex tolerance bounds that error
at every dimple of the line; a crossing line that fixes a shared dimple's centre fixes it
there. The offsets each dimple may have are the range of e_i over every (alpha, beta) those
constraints allow (a convex polygon: its vertices give the range).

A section alone cannot tell e: the same trace is a larger sphere further off the apex. The
*consensus* below is what the line's nominal-looking dimples say the offset is if they are
nominal; it is used only to doubt the bound when it contradicts it, never to pass a dimple.
"""

from __future__ import annotations

import numpy as np

from .fitting import line_offset_params

__all__ = ["abs_range", "consensus_offsets", "offset_ranges"]


def _constraints(t: np.ndarray, e_max: float, fixed: dict[int, tuple[float, float]]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes a alpha + b beta <= c as rows (a, b) and c."""
    rows, rhs = [], []
    for tj in t:
        rows += [(1.0, tj), (-1.0, -tj)]
        rhs += [e_max, e_max]
    for k, (d, U) in fixed.items():
        rows += [(1.0, t[k]), (-1.0, -t[k])]
        rhs += [d + U, -(d - U)]
    return np.array(rows, float), np.array(rhs, float)


def _vertices(A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Vertices (alpha, beta) of the polygon A p <= c (empty if none)."""
    i, j = np.triu_indices(len(A), 1)
    det = A[i, 0] * A[j, 1] - A[i, 1] * A[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    al = (c[i] * A[j, 1] - A[i, 1] * c[j]) / det
    be = (A[i, 0] * c[j] - c[i] * A[j, 0]) / det
    P = np.column_stack([al, be])
    slack = 1e-9 * (1 + np.abs(c).max())
    keep = np.all(P @ A.T <= c + slack, axis=1)
    return P[keep]


def offset_ranges(
    t: np.ndarray,
    base: np.ndarray,
    e_max: float,
    fixed: dict[int, tuple[float, float]] | None = None,
) -> list[tuple[float, float]]:
    """(lowest, highest) signed offset of each dimple (mm).

    ``t``: positions along the line; ``base``: the stated line's offset of each lattice site
    (zeros without a stated line); ``e_max``: the apex tolerance; ``fixed``: index ->
    (offset, expanded uncertainty) where a crossing line fixed the dimple's centre.
    """
    t = np.asarray(t, float) - float(np.mean(t)) if len(t) else np.asarray(t, float)
    base = np.asarray(base, float)
    fixed = {k: (v - base[k], U) for k, v, U in ((k, *fu) for k, fu in (fixed or {}).items())}
    if not fixed:
        return [(b - e_max, b + e_max) for b in base]
    A, c = _constraints(t, e_max, fixed)
    P = _vertices(A, c)
    if len(P) == 0:  # the crossings contradict the bound: the bound gives way
        worst = max(abs(d) + U for d, U in fixed.values())
        A, c = _constraints(t, e_max + worst, fixed)
        P = _vertices(A, c)
    if len(P) == 0:
        return [(b - e_max, b + e_max) for b in base]
    vals = P[:, :1] + P[:, 1:] * t[None, :]
    return [(float(b + lo), float(b + hi))
            for b, lo, hi in zip(base, vals.min(axis=0), vals.max(axis=0), strict=True)]


def abs_range(lo: float, hi: float) -> tuple[float, float]:
    """Range of |e| over [lo, hi]."""
    if lo <= 0 <= hi:
        return 0.0, max(-lo, hi)
    return min(abs(lo), abs(hi)), max(abs(lo), abs(hi))


def consensus_offsets(
    t: np.ndarray, e2: np.ndarray, u_e2: np.ndarray, nominal: np.ndarray
) -> np.ndarray | None:
    """The offset of the line at each dimple that its nominal-looking dimples agree on
    (robust: one odd dimple does not move it), or None with fewer than three of them.

    ``e2``: each dimple's squared offset if it were nominal; ``u_e2`` its uncertainty;
    ``nominal``: whether the dimple's centre height is the design's (else it is not used).
    """
    idx = np.nonzero(nominal)[0]
    if len(idx) < 3:
        return None
    tol = float(np.median(u_e2[idx])) * 2 + 1e-12
    t = np.asarray(t, float)
    al, be, tm = line_offset_params(t[idx], np.asarray(e2, float)[idx], tol)
    return np.abs(al + be * (t - tm))
