"""``shape = "rectangle"``: ``size_mm = [w, h]``, optional ``origin_mm`` (fields and
keep-outs), ``corner_radius_mm`` or ``chamfer_mm``."""

from __future__ import annotations

import math

from ...errors import DesignError
from ..limits import check_number
from ..pieces import Arc, Line, Outline
from .base import PlateShape, check_keys, g, pair_mm

__all__ = ["Rectangle", "rectangle"]


def rectangle(w: float, h: float, *, x0: float = 0.0, y0: float = 0.0,
              corner_radius_mm: float = 0.0, chamfer_mm: float = 0.0,
              spec: dict | None = None) -> Outline:
    """An axis rectangle, optionally with its four corners rounded or chamfered."""
    x1, y1 = x0 + w, y0 + h
    r, c = corner_radius_mm, chamfer_mm
    if r > 0:
        pieces = (Line((x0 + r, y0), (x1 - r, y0)), Arc((x1 - r, y0 + r), r, -math.pi / 2, 0.0),
                  Line((x1, y0 + r), (x1, y1 - r)), Arc((x1 - r, y1 - r), r, 0.0, math.pi / 2),
                  Line((x1 - r, y1), (x0 + r, y1)),
                  Arc((x0 + r, y1 - r), r, math.pi / 2, math.pi),
                  Line((x0, y1 - r), (x0, y0 + r)),
                  Arc((x0 + r, y0 + r), r, math.pi, 1.5 * math.pi))
        pieces = tuple(p for p in pieces if not (isinstance(p, Line) and p.p0 == p.p1))
    elif c > 0:
        pts = [(x0 + c, y0), (x1 - c, y0), (x1, y0 + c), (x1, y1 - c), (x1 - c, y1),
               (x0 + c, y1), (x0, y1 - c), (x0, y0 + c)]
        pts = [p for j, p in enumerate(pts) if p != pts[j - 1]]
        pieces = tuple(Line(pts[j], pts[(j + 1) % len(pts)]) for j in range(len(pts)))
    else:
        pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        pieces = tuple(Line(pts[j], pts[(j + 1) % 4]) for j in range(4))
    return Outline("rectangle", pieces, spec or {"shape": "rectangle", "size_mm": [w, h]},
                   RECTANGLE)


class Rectangle(PlateShape):
    name = "rectangle"

    def parse(self, spec: dict, *, what: str, plate: bool) -> Outline:
        check_keys(what, spec, {"size_mm", "origin_mm", "corner_radius_mm", "chamfer_mm"})
        if "size_mm" not in spec:
            raise DesignError(f"{what}: a rectangle needs size_mm = [width, height]")
        w, h = pair_mm(f"{what}.size_mm", spec["size_mm"])
        w, h = check_number(f"{what}.size_mm width", w), check_number(f"{what}.size_mm height", h)
        x0, y0 = (0.0, 0.0) if plate else pair_mm(f"{what}.origin_mm",
                                                  spec.get("origin_mm", [0, 0]))
        if plate and "origin_mm" in spec:
            raise DesignError(f"{what}: a plate outline starts at the part origin; "
                              "origin_mm is for fields and keep-outs")
        r = check_number(f"{what}.corner_radius_mm", spec.get("corner_radius_mm", 0.0),
                         allow_zero=True)
        c = check_number(f"{what}.chamfer_mm", spec.get("chamfer_mm", 0.0), allow_zero=True)
        if r and c:
            raise DesignError(f"{what}: give corner_radius_mm or chamfer_mm, not both")
        if max(r, c) > min(w, h) / 2 + 1e-9:
            raise DesignError(f"{what}: corner_radius_mm/chamfer_mm={max(r, c):g} must be <= "
                              f"half the shorter side ({min(w, h) / 2:g} mm)")
        return rectangle(w, h, x0=x0, y0=y0, corner_radius_mm=r, chamfer_mm=c, spec=spec)

    def describe(self, o: Outline, *, placed: bool = False) -> str:
        x0, y0, x1, y1 = o.bbox
        words = f"rectangle {g(x1 - x0)} x {g(y1 - y0)} mm"
        if placed:
            words += f" from ({g(x0)}, {g(y0)})"
        if o.spec.get("corner_radius_mm"):
            words += f", corner radius {g(o.spec['corner_radius_mm'])} mm"
        if o.spec.get("chamfer_mm"):
            words += f", corner chamfer {g(o.spec['chamfer_mm'])} mm x 45 deg"
        return words

    def label(self, j: int, o: Outline) -> str:
        x0, y0, x1, y1 = o.bbox
        return f"K{j} {g(x1 - x0)} x {g(y1 - y0)} at {g(x0)}, {g(y0)}"

    def moved(self, spec: dict, dx: float, dy: float) -> dict:
        x, y = spec.get("origin_mm", [0.0, 0.0])
        return _at(spec, x + dx, y + dy)

    def mirrored(self, spec: dict, width_mm: float) -> dict:
        x, y = spec.get("origin_mm", [0.0, 0.0])
        return _at(spec, width_mm - x - spec["size_mm"][0], y)


def _at(spec: dict, x: float, y: float) -> dict:
    """The table with its lower-left corner at (x, y); a plate's (no origin_mm) stays
    without one while it stays at the part origin."""
    if "origin_mm" not in spec and x == 0 and y == 0:
        return dict(spec)
    return {**spec, "origin_mm": [x, y]}


RECTANGLE = Rectangle()
