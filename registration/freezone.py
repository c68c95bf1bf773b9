"""Registration features on a plate of any outline: a search of the free zone between the
dimple field and the plate edge.

The plate's bounding box is sampled on a grid of step ``h`` (0.05 mm, coarser on plates over
50 mm so the grid stays near 1000 x 1000). Two maps hold, at each grid point, the distance
inside the plate outline (negative outside) and the distance to the nearest dimple rim; a
box keeps a clearance ``c`` from the edge (or the rims) where the minimum of the map over
the grid points covering it is at least ``c + h`` (both maps are 1-Lipschitz, so the
continuous minimum is within ``h`` of the sampled one). Keep-outs hold no dimples but are no
place for a mark either (ejector pins, gates, labels): the edge map is the smaller of the
distance inside the plate and the distance outside each keep-out, so a mark keeps the same
clearance from a keep-out as from the plate edge.

Marks ``F1`` ``F2`` ``F3`` go to the feasible points farthest towards the lower-left,
lower-right and upper-left (on a rectangle: its corners, as the corner layout), the key
``F4`` farthest along a direction off the plate's axes (left and a little up), so that no
reflection maps the four onto themselves (:func:`chirality_residual` is checked, and other
key directions tried). Verniers go where their boxes fit, each as near the plate edge as it
can, the x scales on the bottom (``V1x`` left, ``V2x`` right) and top (``V3x``), the y scales
on the left (``V1y`` low, ``V3y`` high) and right (``V2y``); each gets the longest range of
:data:`VERNIER_HALVES` that fits, or is left out. Every pick is then checked exactly by
:func:`registration.rules.check`.
"""

from __future__ import annotations

import itertools
import json
import math
import types

import numpy as np

from substrate.model.design import Design
from substrate.model.outline import grid_inside

from .geometry import (
    EDGE_CLEARANCE,
    FEATURE_GAP_MM,
    FIELD_GAP_MM,
    FRAME_OUTER,
    PAGE_GAP_MM,
    RIM_CLEARANCE,
    Fiducial,
    extent_bbox,
)
from .rules import Misfit, check

__all__ = ["FreeMap", "search_marks", "search_verniers", "chirality_residual", "KEY_DIRECTIONS",
           "VERNIER_HALVES", "free_box"]

#: vernier half-ranges tried, in bars (x 5 um: +-100, +-50, +-25 um)
VERNIER_HALVES = (20, 10, 5)
#: directions the key mark F4 is pushed along, in turn, until the set is chiral
KEY_DIRECTIONS = ((-1.0, 0.35), (-1.0, -0.35), (0.35, 1.0), (1.0, 0.35))
#: (id, kind, axis_deg, outward normal, along-edge preference) of each vernier station
STATIONS = (("V1x", "vernier_x", 90.0, (0, -1), (-1, 0)),
            ("V2x", "vernier_x", 90.0, (0, -1), (1, 0)),
            ("V1y", "vernier_y", 0.0, (-1, 0), (0, -1)),
            ("V3y", "vernier_y", 0.0, (-1, 0), (0, 1)),
            ("V2y", "vernier_y", 180.0, (1, 0), (0, -1)),
            ("V3x", "vernier_x", 270.0, (0, 1), (-1, 0)))
#: weight of the along-edge preference against the outward one
ALONG = 0.25
#: picks that fail the exact check are dropped from the map and the next one tried, this often
_RETRIES = 12


class FreeMap:
    """The plate sampled on a grid: distance inside the outline (``edge``), distance to the
    nearest rim (``rim``), and the boxes taken by placed features (``taken``)."""

    def __init__(self, design: Design):
        key = _geometry_key(design)
        got = _MAPS.get(key)
        if got is None:
            got = self._sample(design)
            for a in got.values():
                if isinstance(a, np.ndarray):
                    a.flags.writeable = False  # shared by the maps of one geometry
            _MAPS[key] = got
            while len(_MAPS) > _MAPS_KEPT:
                _MAPS.pop(next(iter(_MAPS)))
        self.__dict__.update(got)
        self.taken = np.zeros(self.gx.shape, bool)
        self.design = design
        self._eroded: dict[tuple[str, tuple[int, int]], np.ndarray] = {}

    @staticmethod
    def _sample(design: Design) -> dict:
        """The grid and the two distance maps (what depends on the geometry only)."""
        from scipy.spatial import cKDTree

        self = types.SimpleNamespace()
        plate = design.plate_outline
        X0, Y0, X1, Y1 = plate.bbox
        self.h = h = max(0.05, max(X1 - X0, Y1 - Y0) / 1000)
        self.xs = X0 + h * np.arange(math.floor((X1 - X0) / h) + 1)
        self.ys = Y0 + h * np.arange(math.floor((Y1 - Y0) / h) + 1)
        gx, gy = np.meshgrid(self.xs, self.ys)
        pts = np.c_[gx.ravel(), gy.ravel()]
        inside = grid_inside(plate.polyline(1e-4), self.xs, self.ys).ravel()
        edge = _edge_distance(plate, self.xs, self.ys, h, inside)
        edge = np.where(inside, edge, -edge)
        for ko in design.keep_outs:  # positive outside the keep-out
            np.minimum(edge, ko.signed_distance(pts), out=edge)
        self.edge = edge.reshape(gx.shape).astype(np.float32)
        rim = np.full(len(pts), -np.inf, np.float32)
        c = design.lattice.centers
        if len(c):
            d, _ = cKDTree(c).query(pts[inside])
            rim[inside] = d - design.cap.rim_radius_mm
        else:
            rim[inside] = np.inf
        self.rim = rim.reshape(gx.shape)
        self.gx, self.gy = gx, gy
        return vars(self)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return (round((y - self.ys[0]) / self.h), round((x - self.xs[0]) / self.h))

    def _window(self, w: float, hgt: float) -> tuple[int, int]:
        """Odd window sizes (rows, columns) whose grid points cover a box ``w`` x ``hgt``
        centred anywhere within half a step of a grid point."""
        return (2 * math.ceil(hgt / (2 * self.h) + 0.5) + 1,
                2 * math.ceil(w / (2 * self.h) + 0.5) + 1)

    def box_ok(self, box: tuple[float, float, float, float], edge_c: float,
               rim_c: float) -> np.ndarray:
        """Where a box (x0, y0, x1, y1) given relative to a reference point can have that
        point: the box keeps ``edge_c`` inside the outline, ``rim_c`` from every rim, and
        ``FEATURE_GAP_MM`` from every taken box. Boolean map over the grid."""
        from scipy import ndimage

        x0, y0, x1, y1 = box
        size = self._window(x1 - x0, y1 - y0)
        gap = FEATURE_GAP_MM + self.h
        big = self._window(x1 - x0 + 2 * gap, y1 - y0 + 2 * gap)
        e, r = self._eroded_map("edge", size), self._eroded_map("rim", size)
        t = ndimage.maximum_filter(self.taken, size=big, mode="constant", cval=True)
        ok = (e >= edge_c + self.h) & (r >= rim_c + self.h) & ~t
        return _shift(ok, round((y0 + y1) / (2 * self.h)), round((x0 + x1) / (2 * self.h)))

    def _eroded_map(self, name: str, size: tuple[int, int]) -> np.ndarray:
        """The least of map ``name`` over a window of ``size`` around each grid point (-inf
        where the window leaves the grid); the maps do not change, so each size once."""
        from scipy import ndimage

        key = (name, size)
        if key not in self._eroded:
            self._eroded[key] = ndimage.minimum_filter(getattr(self, name), size=size,
                                                       mode="constant", cval=-np.inf)
        return self._eroded[key]

    def take(self, f: Fiducial) -> None:
        """Mark the union of a feature's part and mask boxes as taken."""
        bx = [extent_bbox(f.part_extent()), extent_bbox(f.mask_extent())]
        x0, y0 = min(b[0] for b in bx), min(b[1] for b in bx)
        x1, y1 = max(b[2] for b in bx), max(b[3] for b in bx)
        i0, j0 = self.cell(x0, y0)
        i1, j1 = self.cell(x1, y1)
        self.taken[max(i0, 0):max(i1 + 1, 0), max(j0, 0):max(j1 + 1, 0)] = True


#: the sampled maps of the last few geometries: the parts of a panel, all alike but for
#: their names, each sampled once (a 999-part panel is not 999 samplings of one plate)
_MAPS: dict[str, dict] = {}
_MAPS_KEPT = 4


def _geometry_key(design: Design) -> str:
    d = design.to_dict()
    d.pop("name", None)
    return json.dumps(d, sort_keys=True, default=str)


#: outlines of more pieces than this get the sampled distance bound of :func:`_edge_distance`
EXACT_PIECES = 64


def _edge_distance(plate, xs: np.ndarray, ys: np.ndarray, h: float, inside: np.ndarray
                   ) -> np.ndarray:
    """Distance from each grid point (rows along ``ys``) to the plate outline: exact for an
    outline of few pieces. For a long one (a 2000-point polygon) a bound on the safe side
    (inside: never more than the true distance; outside: never less), so that the work is
    grid points plus samples, not grid points x pieces: points sampled along the outline
    every ``h / 8``; within a band of 4 steps of the outline the distance to the nearest
    sample (a KD-tree) less half the spacing, farther the Euclidean distance transform of
    the grid cells the samples fall in, less half a cell's diagonal and half the spacing."""
    gx, gy = np.meshgrid(xs, ys)
    pts = np.c_[gx.ravel(), gy.ravel()]
    if len(plate.pieces) <= EXACT_PIECES:
        return plate.distance(pts)
    from scipy import ndimage
    from scipy.spatial import cKDTree

    tol = 1e-4
    ring = plate.polyline(tol)
    seg = np.roll(ring, -1, axis=0) - ring
    step = h / 8
    n = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(np.int64), 1)
    k = np.repeat(np.arange(len(ring)), n)
    t = (np.arange(int(n.sum())) - np.repeat(np.r_[0, np.cumsum(n)[:-1]], n)) / n[k]
    samples = ring[k] + seg[k] * t[:, None]
    marked = np.zeros(gx.shape, bool)
    ix = np.clip(np.rint((samples[:, 0] - xs[0]) / h).astype(np.int64), 0, len(xs) - 1)
    iy = np.clip(np.rint((samples[:, 1] - ys[0]) / h).astype(np.int64), 0, len(ys) - 1)
    marked[iy, ix] = True
    slack = step / 2 + tol
    d = (ndimage.distance_transform_edt(~marked) * h).ravel()
    band = d < 4 * h
    lower = np.maximum(d - h * math.sqrt(0.5) - slack, 0.0)
    upper = d + h * math.sqrt(0.5) + slack
    near, _ = cKDTree(samples).query(pts[band])
    lower[band] = np.maximum(near - slack, 0.0)
    upper[band] = near
    return np.where(inside, lower, upper)


def _shift(a: np.ndarray, di: int, dj: int) -> np.ndarray:
    """``out[i, j] = a[i + di, j + dj]`` (False off the grid)."""
    out = np.zeros_like(a)
    n, m = a.shape
    si, sj = slice(max(0, -di), min(n, n - di)), slice(max(0, -dj), min(m, m - dj))
    ti, tj = slice(max(0, di), min(n, n + di)), slice(max(0, dj), min(m, m + dj))
    if si.start < si.stop and sj.start < sj.stop:
        out[si, sj] = a[ti, tj]
    return out


def _pick(fm: FreeMap, ok: np.ndarray, score_dir: tuple[float, float], along=(0.0, 0.0),
          make=None, placed: list[Fiducial] | None = None) -> Fiducial | None:
    """The feasible grid point of highest score whose feature passes the exact check."""
    ok = ok.copy()
    gx, gy = fm.gx, fm.gy
    score = (score_dir[0] + ALONG * along[0]) * gx + (score_dir[1] + ALONG * along[1]) * gy
    for _ in range(_RETRIES):
        if not ok.any():
            return None
        k = int(np.argmax(np.where(ok, score, -np.inf)))
        i, j = divmod(k, ok.shape[1])
        f = make(float(fm.xs[j]), float(fm.ys[i]))
        try:
            check(fm.design, (placed or []) + [f])
        except Misfit:
            ok[max(i - 2, 0):i + 3, max(j - 2, 0):j + 3] = False
            continue
        return f
    return None


def chirality_residual(p: np.ndarray) -> float:
    """Smallest RMS residual (mm) of the best improper orthogonal fit (a reflection, with
    translation) of the points ``p`` onto any permutation of themselves; 0 for a set with
    a mirror symmetry."""
    q = p - p.mean(axis=0)
    best = math.inf
    for perm in itertools.permutations(range(len(q))):
        y = q[list(perm)]
        u, _, vt = np.linalg.svd(q.T @ y)
        d = np.sign(np.linalg.det(u @ vt)) or 1.0
        r = u @ np.diag([1.0, -d]) @ vt  # best orthogonal map of determinant -1
        best = min(best, float(np.sqrt(((q @ r - y) ** 2).sum(axis=1).mean())))
    return best


def search_marks(design: Design, fm: FreeMap) -> list[Fiducial] | None:
    """F1..F4 in the free zone, chiral by more than a mark size; None if they do not fit."""
    s, kind = design.fiducial_size_mm, design.fiducial_kind
    edge_c = max(FRAME_OUTER * s + PAGE_GAP_MM, (0.5 + EDGE_CLEARANCE) * s)
    rim_c = max(FRAME_OUTER * s + FIELD_GAP_MM, (0.5 + RIM_CLEARANCE) * s)
    half = FRAME_OUTER * s
    box = (-half, -half, half, half)
    base = fm.taken.copy()
    for key in KEY_DIRECTIONS:
        fm.taken[:] = base
        marks: list[Fiducial] = []
        for fid, direction in (("F1", (-1, -1)), ("F2", (1, -1)), ("F3", (-1, 1)), ("F4", key)):
            ok = fm.box_ok(box, -np.inf, -np.inf) & (fm.edge >= edge_c + fm.h) \
                & (fm.rim >= rim_c + fm.h)
            f = _pick(fm, ok, direction, make=lambda x, y, i=fid: Fiducial(i, kind, x, y, s),
                      placed=marks)
            if f is None:
                break
            marks.append(f)
            fm.take(f)
        if len(marks) == 4 and chirality_residual(np.array([m.xy for m in marks])) > s:
            return marks
    fm.taken[:] = base
    return None


def _vernier(id_: str, kind: str, x: float, y: float, axis: float, half: int) -> Fiducial:
    from .geometry import VERNIER_BAR_MM, VERNIER_LENGTH_MM, VERNIER_PITCH_MM

    return Fiducial(id_, kind, x, y, VERNIER_LENGTH_MM,
                    length_mm=2 * half * VERNIER_PITCH_MM + VERNIER_BAR_MM, axis_deg=axis,
                    pitch_mm=VERNIER_PITCH_MM, count=2 * half + 1)


def search_verniers(design: Design, fm: FreeMap, placed: list[Fiducial]
                    ) -> tuple[list[Fiducial], list[dict[str, str]]]:
    """The six verniers where they fit (each its longest range), and what was shortened
    or left out and why."""
    out: list[Fiducial] = []
    notes: list[dict[str, str]] = []
    s = design.fiducial_size_mm
    for id_, kind, axis, n, t in STATIONS:
        got = None
        for half in VERNIER_HALVES:
            proto = _vernier(id_, kind, 0.0, 0.0, axis, half)
            part, mask = extent_bbox(proto.part_extent()), extent_bbox(proto.mask_extent())
            box = (min(part[0], mask[0]), min(part[1], mask[1]),
                   max(part[2], mask[2]), max(part[3], mask[3]))
            ok = fm.box_ok(part, EDGE_CLEARANCE * s, RIM_CLEARANCE * s)  # sized as the marks
            ok &= fm.box_ok(mask, PAGE_GAP_MM, FIELD_GAP_MM)
            ok &= fm.box_ok(box, -np.inf, -np.inf)
            got = _pick(fm, ok, n, t, make=lambda x, y, i=id_, k=kind, a=axis, hb=half:
                        _vernier(i, k, x, y, a, hb), placed=placed + out)
            if got is not None:
                if half != VERNIER_HALVES[0]:
                    notes.append({"what": f"{id_}: range +-{half * 5} um ({2 * half + 1} bars) "
                                          f"instead of +-{VERNIER_HALVES[0] * 5} um",
                                  "why": "no room for the longer comb inside the outline "
                                         "clear of the rims and the other features"})
                break
        if got is None:
            notes.append({"what": f"{id_} ({kind})", "why": "no room for even a "
                          f"+-{VERNIER_HALVES[-1] * 5} um comb inside the outline clear of "
                          "the rims and the other features"})
            continue
        out.append(got)
        fm.take(got)
    return out, notes


def free_box(fm: FreeMap, height: float, gap: float) -> tuple[float, float, float, float] | None:
    """The widest box ``height`` mm high that keeps ``gap`` inside the outline, from every rim
    and from every taken box: (x0, y0, x1, y1), or None."""
    from scipy import ndimage

    rows = 2 * math.ceil(height / (2 * fm.h) + 0.5) + 1
    g = math.ceil((gap + fm.h) / fm.h)
    free = (fm.edge >= gap + fm.h) & (fm.rim >= gap + fm.h) \
        & ~ndimage.maximum_filter(fm.taken, size=2 * g + 1, mode="constant", cval=True)
    col = ndimage.minimum_filter(free.astype(np.uint8), size=(rows, 1), mode="constant",
                                 cval=0).astype(bool)
    best, where = 0, None
    for i in range(col.shape[0]):
        r = col[i]
        if not r.any():
            continue
        d = np.diff(np.r_[0, r.astype(np.int8), 0])
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        k = int(np.argmax(ends - starts))
        if ends[k] - starts[k] > best:
            best, where = ends[k] - starts[k], (i, starts[k], ends[k] - 1)
    if where is None or best < 3:
        return None
    i, j0, j1 = where
    yc = float(fm.ys[i])
    return (float(fm.xs[j0]) + fm.h, yc - height / 2, float(fm.xs[j1]) - fm.h, yc + height / 2)
