"""``shape = "polygon"``: ``points_mm = [[x, y], ...]``, simple, three to 2,000 corners (a
plate's smallest x and y at 0)."""

from __future__ import annotations

import numpy as np

from ...errors import DesignError
from ..pieces import Line, Outline
from .base import PlateShape, check_keys, g, pair_mm

__all__ = ["Polygon", "polygon"]

#: corners a polygon outline may hold
MAX_POINTS = 2_000


def polygon(points, *, spec: dict | None = None) -> Outline:
    """A polygon of three or more corners (either winding; stored counter-clockwise)."""
    xy = np.asarray(points, float)
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    if area < 0:
        xy = xy[::-1]
    pieces = tuple(Line(tuple(map(float, xy[i])), tuple(map(float, xy[(i + 1) % len(xy)])))
                   for i in range(len(xy)))
    return Outline("polygon", pieces, spec or {"shape": "polygon", "points_mm": xy.tolist()},
                   POLYGON)


def _simple(what: str, xy: np.ndarray) -> None:
    """Refuse repeated corners and crossing edges."""
    n = len(xy)
    a, b = xy, np.roll(xy, -1, axis=0)
    if np.any(np.hypot(*(b - a).T) < 1e-6):
        raise DesignError(f"{what}: two consecutive points coincide")

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    for i in range(n - 2):
        j = np.arange(i + 2, n if i else n - 1)
        if not len(j):
            continue
        hit = ((orient(a[i], b[i], a[j]) != orient(a[i], b[i], b[j]))
               & (orient(a[j], b[j], a[i]) != orient(a[j], b[j], b[i])))
        if hit.any():
            raise DesignError(f"{what}: edges {i} and {int(j[hit][0])} cross; a polygon "
                              "outline must be simple (no self-intersection)")


class Polygon(PlateShape):
    name = "polygon"

    def parse(self, spec: dict, *, what: str, plate: bool) -> Outline:
        check_keys(what, spec, {"points_mm"})
        pts = spec.get("points_mm")
        if not isinstance(pts, (list, tuple)) or len(pts) < 3:
            raise DesignError(f"{what}: a polygon needs points_mm = [[x, y], ...], 3 or more")
        xy = np.array([pair_mm(f"{what}.points_mm[{j}]", p) for j, p in enumerate(pts)])
        if len(xy) > MAX_POINTS:
            raise DesignError(f"{what}: a polygon holds at most 2,000 points, not {len(xy)}")
        _simple(what, xy)
        out = polygon(xy, spec=spec)
        if abs(out.area) < 1e-6:
            raise DesignError(f"{what}: the polygon encloses no area")
        if plate:
            x0, y0 = xy.min(axis=0)
            if abs(x0) > 1e-9 or abs(y0) > 1e-9:
                raise DesignError(f"{what}.points_mm: the smallest x and y must be 0 (part "
                                  f"coordinates start at the plate's lower-left), not "
                                  f"{x0:g}, {y0:g}")
        return out

    def describe(self, o: Outline, *, placed: bool = False) -> str:
        x0, y0, x1, y1 = o.bbox
        return (f"polygon of {len(o.pieces)} corners (design file points_mm), "
                f"{g(x1 - x0)} x {g(y1 - y0)} mm box from ({g(x0)}, {g(y0)})")

    def moved(self, spec: dict, dx: float, dy: float) -> dict:
        return {**spec, "points_mm": [[x + dx, y + dy] for x, y in spec["points_mm"]]}

    def mirrored(self, spec: dict, width_mm: float) -> dict:
        return {**spec, "points_mm": [[width_mm - x, y] for x, y in spec["points_mm"]]}


POLYGON = Polygon()
