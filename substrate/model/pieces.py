"""The pieces of a plane outline: straight :class:`Line` and circular :class:`Arc` pieces,
the closed loop :class:`Outline` they make (counter-clockwise seen from +z, part
coordinates, mm), its exact signed distances and even-odd tests, and the pieces moved,
scaled and mirrored. What shape a loop is and how its design-file table reads is
:mod:`substrate.model.plates` (one module per shape); :mod:`substrate.model.outline` is the
front both are used through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

__all__ = ["Line", "Arc", "Outline", "ShapeKind", "moved_pieces", "scaled_pieces",
           "mirrored_pieces", "polygon_contains", "polygon_distance", "grid_inside",
           "box_edge_points"]


class ShapeKind(Protocol):
    """What an outline's shape (:class:`substrate.model.plates.PlateShape`) does to its
    design-file table when the loop is moved, scaled or mirrored."""

    name: str

    def moved(self, spec: dict, dx: float, dy: float) -> dict: ...

    def scaled(self, spec: dict, k: float) -> tuple[Any, dict]: ...

    def mirrored(self, spec: dict, width_mm: float) -> dict: ...

@dataclass(frozen=True)
class Line:
    p0: tuple[float, float]
    p1: tuple[float, float]

    @property
    def start(self) -> tuple[float, float]:
        return self.p0

    @property
    def end(self) -> tuple[float, float]:
        return self.p1

@dataclass(frozen=True)
class Arc:
    """Counter-clockwise arc of radius ``r`` about ``c`` from angle ``a0`` to ``a1`` (rad)."""

    c: tuple[float, float]
    r: float
    a0: float
    a1: float

    def point(self, a: float) -> tuple[float, float]:
        return (self.c[0] + self.r * math.cos(a), self.c[1] + self.r * math.sin(a))

    @property
    def start(self) -> tuple[float, float]:
        return self.point(self.a0)

    @property
    def end(self) -> tuple[float, float]:
        return self.point(self.a1)

    def distance(self, xy: np.ndarray) -> np.ndarray:
        rel = xy - np.asarray(self.c, float)
        ang = (np.arctan2(rel[:, 1], rel[:, 0]) - self.a0) % (2 * math.pi)
        on = ang <= (self.a1 - self.a0) + 1e-12
        radial = np.abs(np.hypot(rel[:, 0], rel[:, 1]) - self.r)
        ends = np.minimum(np.hypot(*(xy - np.asarray(self.start)).T),
                          np.hypot(*(xy - np.asarray(self.end)).T))
        return np.where(on, radial, ends)


def _polyline(pieces, tol_mm: float) -> np.ndarray:
    """(M, 2) vertices of the loop, arcs cut into chords of sagitta <= tol_mm."""
    pts = []
    for p in pieces:
        if isinstance(p, Line):
            pts.append(np.array([p.p0], float))
        else:
            sweep = p.a1 - p.a0
            step = 2 * math.acos(max(-1.0, 1 - tol_mm / p.r)) if tol_mm < p.r else math.pi / 2
            n = max(2, math.ceil(sweep / step))
            a = p.a0 + sweep * np.arange(n) / n
            pts.append(np.column_stack([p.c[0] + p.r * np.cos(a), p.c[1] + p.r * np.sin(a)]))
    return np.concatenate(pts)


#: point-segment pairs handled at once by the even-odd and distance kernels (bounds memory)
_CHUNK_PAIRS = 4_000_000


def _chunks(n_points: int, n_segments: int):
    step = max(1, _CHUNK_PAIRS // max(n_segments, 1))
    return (slice(j, j + step) for j in range(0, n_points, step))


def _segment_parity(a: np.ndarray, b: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Whether a ray from each point towards +x crosses an odd number of the segments
    ``a[i] -> b[i]`` (horizontal segments never count)."""
    out = np.zeros(len(xy), bool)
    if not len(a):
        return out
    x0, y0, x1, y1 = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    for sl in _chunks(len(xy), len(a)):
        px, py = xy[sl, 0:1], xy[sl, 1:2]
        cross = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        out[sl] = np.count_nonzero(cross & (px < xc), axis=1) % 2 == 1
    return out


def _segment_distance(a: np.ndarray, b: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest of the segments ``a[i] -> b[i]``."""
    out = np.full(len(xy), np.inf)
    if not len(a):
        return out
    d = b - a
    dd = np.maximum((d * d).sum(axis=1), 1e-300)
    for sl in _chunks(len(xy), len(a)):
        rel = xy[sl, None, :] - a[None]
        t = np.clip((rel * d[None]).sum(axis=2) / dd, 0.0, 1.0)
        out[sl] = np.hypot(*(rel - t[..., None] * d[None]).transpose(2, 0, 1)).min(axis=1)
    return out


def box_edge_points(box: tuple[float, float, float, float], step_mm: float) -> np.ndarray:
    """Points along the four edges of the axis box (x0, y0, x1, y1), corners included, at
    most ``step_mm`` apart."""
    x0, y0, x1, y1 = box
    nx = max(1, math.ceil((x1 - x0) / step_mm))
    ny = max(1, math.ceil((y1 - y0) / step_mm))
    xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)
    return np.concatenate([np.c_[xs, np.full_like(xs, y0)], np.c_[xs, np.full_like(xs, y1)],
                           np.c_[np.full_like(ys, x0), ys], np.c_[np.full_like(ys, x1), ys]])


def polygon_contains(corners: np.ndarray, xy) -> np.ndarray:
    """Even-odd test of points ``xy`` against the polygon of ``corners`` (either winding)."""
    c = np.asarray(corners, float)
    return _segment_parity(c, np.roll(c, -1, axis=0), np.atleast_2d(np.asarray(xy, float)))


def polygon_distance(corners: np.ndarray, xy) -> np.ndarray:
    """Distance of points ``xy`` to the edges of the polygon of ``corners``."""
    c = np.asarray(corners, float)
    return _segment_distance(c, np.roll(c, -1, axis=0), np.atleast_2d(np.asarray(xy, float)))


def grid_inside(corners: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(len(ys), len(xs)) bool: grid points inside the polygon of ``corners`` (even-odd: an
    odd number of its edges cross the row to the right of the point), row by row from the
    row's sorted crossings; a polygon of thousands of edges costs a sort per row."""
    x0, y0 = corners[:, 0], corners[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    out = np.zeros((len(ys), len(xs)), bool)
    step = max(1, _CHUNK_PAIRS // max(len(corners), 1))
    for i0 in range(0, len(ys), step):
        Y = ys[i0:i0 + step, None]
        cross = (y0 > Y) != (y1 > Y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = np.where(cross, x0 + (Y - y0) * (x1 - x0) / (y1 - y0), np.inf)
        xc.sort(axis=1)
        n = cross.sum(axis=1)
        for k, row in enumerate(xc):
            # crossings strictly right of x: those not <= x among the row's n
            out[i0 + k] = (n[k] - np.searchsorted(row[:n[k]], xs, side="right")) % 2 == 1
    return out


def _lines(pieces) -> tuple[np.ndarray, np.ndarray]:
    ends = [(p.p0, p.p1) for p in pieces if isinstance(p, Line)]
    a = np.array([e[0] for e in ends], float).reshape(-1, 2)
    b = np.array([e[1] for e in ends], float).reshape(-1, 2)
    return a, b


def _inside(pieces, xy: np.ndarray) -> np.ndarray:
    """Even-odd test on the exact pieces: a ray from each point towards +x crosses a line
    once or not, a circle's arc up to twice (no polyline: a round outline costs two pieces,
    not hundreds of chords)."""
    px, py = xy[:, 0], xy[:, 1]
    odd = _segment_parity(*_lines(pieces), xy)
    for p in pieces:
        if isinstance(p, Line):
            continue
        dy = py - p.c[1]
        h2 = p.r * p.r - dy * dy
        ok = h2 > 0
        h = np.sqrt(np.where(ok, h2, 0.0))
        for sx in (-1.0, 1.0):
            ang = (np.arctan2(dy, sx * h) - p.a0) % (2 * math.pi)
            odd ^= ok & (ang < p.a1 - p.a0) & (px < p.c[0] + sx * h)
    return odd


@dataclass(frozen=True, eq=False)
class Outline:
    """One closed loop of pieces, counter-clockwise; ``spec`` is its design-file table and
    ``kind`` its shape (the registered class that made it; None for a bare loop such as a
    feature's), which keeps ``spec`` true when the loop is moved, scaled or mirrored."""

    shape: str
    pieces: tuple
    spec: dict = field(default_factory=dict)
    kind: ShapeKind | None = field(default=None, repr=False)

    def polyline(self, tol_mm: float) -> np.ndarray:
        return _polyline(self.pieces, tol_mm)

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        pts = np.array([q for p in self.pieces for q in (p.start, p.end)], float)
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        for p in self.pieces:  # the extreme points of arcs that lie between their ends
            if isinstance(p, Arc):
                for k in range(4):
                    a = k * math.pi / 2
                    if (a - p.a0) % (2 * math.pi) <= p.a1 - p.a0:
                        x, y = p.point(a)
                        x0, y0, x1, y1 = min(x0, x), min(y0, y), max(x1, x), max(y1, y)
        return (float(x0), float(y0), float(x1), float(y1))

    @property
    def plate_size(self) -> tuple[float, float]:
        """(width, height) of a plate with this outline: its bounding box's upper-right
        corner (a plate outline starts at the part origin), rounded to 1 nm."""
        _, _, x1, y1 = self.bbox
        return (round(x1, 9), round(y1, 9))

    @property
    def area(self) -> float:
        """Exact enclosed area (mm^2): the shoelace over the chords plus each arc's segment."""
        v = np.array([p.start for p in self.pieces], float)
        w = np.roll(v, -1, axis=0)
        a = 0.5 * float(np.sum(v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]))
        for p in self.pieces:
            if isinstance(p, Arc):
                s = p.a1 - p.a0
                a += 0.5 * p.r**2 * (s - math.sin(s))
        return a

    @property
    def is_axis_rectangle(self) -> bool:
        """Four lines along x and y (the plain plate and field)."""
        return (len(self.pieces) == 4 and all(isinstance(p, Line) for p in self.pieces)
                and all(p.p0[0] == p.p1[0] or p.p0[1] == p.p1[1] for p in self.pieces))

    def distance(self, xy) -> np.ndarray:
        """Unsigned distance (mm) from each point to the outline, exact."""
        xy = np.atleast_2d(np.asarray(xy, float))
        d = _segment_distance(*_lines(self.pieces), xy)
        for p in self.pieces:
            if isinstance(p, Arc):
                np.minimum(d, p.distance(xy), out=d)
        return d

    def signed_distance(self, xy) -> np.ndarray:
        """Distance to the outline, negative inside (mm)."""
        xy = np.atleast_2d(np.asarray(xy, float))
        d = self.distance(xy)
        return np.where(_inside(self.pieces, xy), -d, d)

    def translated(self, dx: float, dy: float) -> Outline:
        """Moved by (dx, dy), its table with it."""
        spec = self.spec if self.kind is None else self.kind.moved(self.spec, dx, dy)
        return Outline(self.shape, moved_pieces(self.pieces, dx, dy), spec, self.kind)

    def scaled(self, k: float) -> Outline:
        """``k`` times larger about the part origin, its table with it (a scaled wafer is
        the round plate it is: no standard wafer)."""
        if self.kind is None:
            return Outline(self.shape, scaled_pieces(self.pieces, k), self.spec)
        kind, spec = self.kind.scaled(self.spec, k)
        return Outline(kind.name, scaled_pieces(self.pieces, k), spec, kind)

    def mirrored_x(self, width_mm: float) -> Outline:
        """Mirrored about x = width/2, still counter-clockwise, its table with it."""
        spec = self.spec if self.kind is None else self.kind.mirrored(self.spec, width_mm)
        return Outline(self.shape, mirrored_pieces(self.pieces, width_mm), spec, self.kind)


# -- pieces moved, scaled, mirrored (outlines and features alike) ---------------------------
def moved_pieces(pieces, dx: float, dy: float) -> tuple:
    out = []
    for p in pieces:
        if isinstance(p, Line):
            out.append(Line((p.p0[0] + dx, p.p0[1] + dy), (p.p1[0] + dx, p.p1[1] + dy)))
        else:
            out.append(Arc((p.c[0] + dx, p.c[1] + dy), p.r, p.a0, p.a1))
    return tuple(out)


def scaled_pieces(pieces, k: float) -> tuple:
    """``k`` times larger about the part origin."""
    out = []
    for p in pieces:
        if isinstance(p, Line):
            out.append(Line((p.p0[0] * k, p.p0[1] * k), (p.p1[0] * k, p.p1[1] * k)))
        else:
            out.append(Arc((p.c[0] * k, p.c[1] * k), p.r * k, p.a0, p.a1))
    return tuple(out)


def mirrored_pieces(pieces, width_mm: float) -> tuple:
    """Mirrored about x = width/2 (x -> width - x), the loop still counter-clockwise."""
    out = []
    for p in reversed(pieces):
        if isinstance(p, Line):
            out.append(Line((width_mm - p.p1[0], p.p1[1]), (width_mm - p.p0[0], p.p0[1])))
        else:
            out.append(Arc((width_mm - p.c[0], p.c[1]), p.r, math.pi - p.a1, math.pi - p.a0))
    return tuple(out)
