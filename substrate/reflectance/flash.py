"""No flashes: the grey echo compensation never makes a dimple brighter than its target.

The discrete echo model (:mod:`.halftone`) says the light of sample ``d``'s direction enters
through one sample, ``entry(d)``, the one under the entry point of the sample's centre. The
grey compensation then solves ``t_d t_entry(d) = r_d``; where ``t_entry(d)`` is dark it puts
``t_d`` near 1, trusting the dark entry sample to hold the light back. But the directions a
sample answers span the whole sample, their entry points spread over a patch of the film,
and the printer puts every point on the nearest device pixel's centre. Where that reaches a
clear neighbour, light passes both and the dimple flashes white where it should be black
(a shadow next to a lit surface).

The rule enforced here: each cap sample ``d`` is split into ``SUB x SUB`` sub-directions
``s`` (the primary directions of points spread over the sample); ``E(d, s)`` are the samples
whose square comes within ``margin`` (half a device pixel) of the entry point of ``s``; for
every ``e`` in ``E(d, s)``: ``t_d t_e <= r(s) + step``, with ``r(s)`` the target of that
sub-direction and ``step`` one film step (1/255). One pass over the samples, lowering
``t_d`` where needed, establishes it (lowering a sample only loosens the others' rules).
The grey sweeps then run again with each sample's step clipped to the largest value the
rules allow it (:func:`upper_bound`): the film stays within them, and the error of the
directions a sample touches being convex in it, the error never rises. Last, the film is put
in film steps (:func:`quantize_within`): to the nearest step, except where rounding up would
break a rule, there the step under (rounding to the nearest alone let a real capture's coin
show 1.1 steps over its target in one frame of 20).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..model.design import Design
from ..optics import Film, lighting_map
from .sampling import SampleGrid, ink_offset, targets

__all__ = ["FILM_STEP", "SUB", "MARGIN_PX", "Reach", "RuleTable", "entry_reach", "rule_table",
           "flash_bounds", "group_bounds", "clamp_flashes", "upper_bound", "reach_and_rules",
           "quantize_within"]

#: one film step: an 8-bit grey level
FILM_STEP = 1.0 / 255.0
#: sub-directions per sample side
SUB = 5
#: the printer snaps a point to a device pixel centre: a margin of this many pixels a side
MARGIN_PX = 0.6


@dataclass(frozen=True, eq=False)
class Reach:
    """Which samples the light of each sample's sub-directions can pass (module doc)."""

    #: (J, S, 3) unit sub-directions (NaN where none)
    dirs: np.ndarray
    #: (J, S, R) samples the light can leave through towards the viewer (-1 padded)
    leave: np.ndarray
    #: (J, S, R) samples the light can enter through (-1 padded)
    enter: np.ndarray


def _box_samples(pts: np.ndarray, ok: np.ndarray, margin: float, n: int, p: float,
                 half: float) -> np.ndarray:
    """Samples (..., R) whose squares come within ``margin`` of the points (..., 2)."""
    lo, hi = pts - margin, pts + margin
    c0 = np.clip(np.floor((np.nan_to_num(lo[..., 0]) + half) / p), 0, n - 1)
    c1 = np.clip(np.floor((np.nan_to_num(hi[..., 0]) + half) / p), 0, n - 1)
    r0 = np.clip(np.floor((half - np.nan_to_num(hi[..., 1])) / p), 0, n - 1)
    r1 = np.clip(np.floor((half - np.nan_to_num(lo[..., 1])) / p), 0, n - 1)
    span = int(np.max(np.where(ok, np.maximum(c1 - c0, r1 - r0), 0), initial=0)) + 1
    g = np.arange(span)
    cols = c0[..., None, None] + g[None, None, None, :]
    rows = r0[..., None, None] + g[None, None, :, None]
    good = (cols <= c1[..., None, None]) & (rows <= r1[..., None, None]) & ok[..., None, None]
    return np.where(good, rows * n + cols, -1).reshape(*pts.shape[:-1], -1).astype(np.int64)


def entry_reach(design: Design, grid: SampleGrid, film: Film, margin_mm: float,
                sub: int = SUB) -> Reach:
    """The :class:`Reach` of every cap sample of ``grid`` (module doc)."""
    n, p, half = grid.samples, grid.pixel_mm, grid.diameter_mm / 2
    off = (np.arange(sub) + 0.5) / sub - 0.5  # within the sample, in sample widths
    ox, oy = np.meshgrid(off * p, -off * p)
    xy = grid.local_xy_mm.reshape(-1, 1, 2) + np.stack([ox.ravel(), oy.ravel()], axis=-1)
    rim = design.cap.rim_radius_mm * (1 - 1e-6)
    r = np.hypot(xy[..., 0], xy[..., 1])
    k = np.where(r > rim, rim / np.where(r > 0, r, 1), 1.0)
    lm = lighting_map(design, xy[..., 0] * k, xy[..., 1] * k)
    ent = lm.point_mm[..., :2] + ink_offset(lm.point_mm, lm.direction, film)  # (J, S, 2)
    inside = grid.inside.ravel()
    ok = inside[:, None] & np.isfinite(ent).all(axis=-1)
    enter = _box_samples(ent, ok, margin_mm, n, p, half)
    leave = _box_samples(lm.point_mm[..., :2], ok, margin_mm, n, p, half)  # straight up
    dirs = np.where(ok[..., None], lm.direction, np.nan)
    return Reach(dirs=dirs, leave=leave, enter=enter)


def flash_bounds(coefficients: np.ndarray, reach: Reach, cap: np.ndarray,
                 step: float = FILM_STEP) -> np.ndarray:
    """``r(s) + step`` (J, S, M) float32 of every cap sample's sub-directions; 2 elsewhere."""
    j, s = reach.dirs.shape[:2]
    out = np.full((j, s, len(coefficients)), 2.0, np.float32)
    for d in cap:
        ok = np.isfinite(reach.dirs[d]).all(axis=1)
        if ok.any():
            out[d, ok] = (targets(coefficients, reach.dirs[d][ok]).T + step).astype(np.float32)
    return out


@dataclass(frozen=True, eq=False)
class RuleTable:
    """:attr:`Reach` as padded index arrays for one gather per sample. The rules a sample
    takes part in are grouped by the samples on their other side: for sample ``k`` and its
    group ``g``, ``other[k, g]`` those samples (``J`` pads), ``both[k, g]`` whether ``k`` is on
    both sides, ``count[k]`` its groups; a group's bound is the least of its rules' bounds,
    the rules ``rules[first[u]:first[u + 1]]`` of global group ``u = index[k, g]``."""

    other: np.ndarray
    both: np.ndarray
    count: np.ndarray
    index: np.ndarray
    rules: np.ndarray
    first: np.ndarray
    #: flat (d * S + s) sub-directions of each rule: ``subs[sub_first[r]:sub_first[r + 1]]``
    subs: np.ndarray
    sub_first: np.ndarray


def rule_table(reach: Reach) -> RuleTable:
    """The :class:`RuleTable` of ``reach``: sub-directions of one sample with the same
    samples on both sides are one rule (bound: the least of their targets); every (sample,
    rule) where the sample leaves or enters, grouped by the other side's samples."""
    j, s = reach.dirs.shape[:2]
    lv = np.sort(reach.leave, axis=2).reshape(j * s, -1)
    en = np.sort(reach.enter, axis=2).reshape(j * s, -1)
    live = (lv >= 0).any(axis=1) & (en >= 0).any(axis=1)
    flat = np.flatnonzero(live)
    combos, cinv = np.unique(np.column_stack([flat // s, lv[flat], en[flat]]), axis=0,
                             return_inverse=True)
    cinv = cinv.ravel()
    corder = np.argsort(cinv, kind="stable")
    cfirst = np.searchsorted(cinv[corder], np.arange(len(combos) + 1))
    w = lv.shape[1]
    clv, cen = combos[:, 1:1 + w], combos[:, 1 + w:]
    parts = []
    for role, sets in ((0, clv), (1, cen)):
        ci, e = np.nonzero(sets >= 0)
        parts.append(np.stack([sets[ci, e], ci, np.full(len(ci), role)], axis=1))
    key = np.unique(np.concatenate(parts), axis=0)
    k, ci, role = key.T
    rows = np.where((role == 0)[:, None], cen[ci], clv[ci])
    mine = rows == k[:, None]
    rows = np.sort(np.where(mine | (rows < 0), j, rows), axis=1)
    groups, inv = np.unique(np.column_stack([k, rows, mine.any(axis=1)]), axis=0,
                            return_inverse=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    first = np.searchsorted(inv[order], np.arange(len(groups) + 1))
    gk = groups[:, 0]
    count = np.bincount(gk, minlength=j)
    gmax = int(count.max(initial=0)) or 1
    gq = np.arange(len(groups)) - np.r_[0, np.cumsum(count)[:-1]][gk]
    other = np.full((j, gmax, rows.shape[1]), j, np.int64)
    both = np.zeros((j, gmax), bool)
    index = np.full((j, gmax), -1, np.int64)
    other[gk, gq] = groups[:, 1:-1]
    both[gk, gq] = groups[:, -1].astype(bool)
    index[gk, gq] = np.arange(len(groups))
    return RuleTable(other=other, both=both, count=count, index=index, rules=ci[order],
                     first=first, subs=flat[corder], sub_first=cfirst)


def group_bounds(bound_flat: np.ndarray, table: RuleTable, block: int = 1 << 14
                 ) -> np.ndarray:
    """The bound of every group (U, M) float32: the least bound of its rules, a rule's the
    least of its sub-directions'."""
    rule_b = np.minimum.reduceat(bound_flat[table.subs], table.sub_first[:-1], axis=0)
    u = len(table.first) - 1
    out = np.empty((u, bound_flat.shape[1]), np.float32)
    for a in range(0, u, block):
        b = min(a + block, u)
        lo, hi = table.first[a], table.first[b]
        out[a:b] = np.minimum.reduceat(rule_b[table.rules[lo:hi]], table.first[a:b] - lo,
                                       axis=0)
    return out


@functools.lru_cache(maxsize=4)
def reach_and_rules(design: Design, samples: int, film: Film, margin_mm: float
                    ) -> tuple[Reach, RuleTable]:
    """:func:`entry_reach` and :func:`rule_table` of a design's sample grid, kept."""
    from .sampling import sample_grid

    reach = entry_reach(design, sample_grid(design, samples, film), film, margin_mm)
    return reach, rule_table(reach)


def upper_bound(t_ext: np.ndarray, k: int, gbound: np.ndarray, table: RuleTable
                ) -> np.ndarray:
    """The largest ``t_k`` (M,) keeping every rule it takes part in, the others held:
    ``t_k`` times the brightest sample on the other side of each rule, ``t_k^2`` where it is
    on both. ``t_ext`` is the film (J + 1, M) with a zero row last; ``gbound`` the groups'
    bounds (U, M) (:func:`group_bounds`)."""
    n = table.count[k]
    if not n:
        return np.ones(t_ext.shape[1])
    b = gbound[table.index[k, :n]].astype(np.float64)  # (G, M)
    m = t_ext[table.other[k, :n]].max(axis=1)  # (G, M)
    lim = np.where(m > 0, b / np.where(m > 0, m, 1), 1.0)
    both = table.both[k, :n]
    if both.any():
        lim[both] = np.minimum(lim[both], np.sqrt(np.clip(b[both], 0, None)))
    return np.clip(lim.min(axis=0), 0.0, 1.0)


def clamp_flashes(t_ext: np.ndarray, gbound: np.ndarray, table: RuleTable) -> int:
    """Lower the grey film ``t_ext`` (J + 1, M; the last row zero) in place until every rule
    holds (module doc); returns the number of (sample, dimple) values lowered."""
    lowered = 0
    for d in np.flatnonzero(table.count):
        new = np.minimum(t_ext[d], upper_bound(t_ext, d, gbound, table))
        lowered += int(np.count_nonzero(new < t_ext[d]))
        t_ext[d] = new
    return lowered


def quantize_within(t_ext: np.ndarray, gbound: np.ndarray, table: RuleTable) -> np.ndarray:
    """The grey film ``t_ext`` (J + 1, M; the last row zero, every rule holding) in whole
    film steps: each value to the nearest step, except that a value the nearest step would
    round up stays one step under where going up would break a rule. From the film rounded
    down (every rule holds: no value rose), each sample in turn is raised where the nearest
    step is up and its rules, with the others as they then are, allow it; so every rule
    holds at the end, and each value is within one step under its own, half a step over."""
    scaled = t_ext * 255.0
    q = np.floor(scaled + 1e-9) / 255.0
    near = np.rint(scaled) / 255.0
    free = table.count[: len(q) - 1] == 0
    q[:-1][free] = near[:-1][free]
    q[-1] = 0.0
    for d in np.flatnonzero(table.count):
        up = near[d] > q[d]
        if up.any():
            ok = up & (near[d] <= upper_bound(q, d, gbound, table) + 1e-12)
            q[d] = np.where(ok, near[d], q[d])
    return q
