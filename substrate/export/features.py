"""Prismatic features in the plate's border face: fiducial bosses/recesses and pin holes.

A feature is a closed outline in the plate plane (counter-clockwise, seen from +z) made of
straight lines and circular arcs, extruded between the plate top ``z0 = t`` and ``z1``:

- a *mark* stands ``h`` above the top on a master (``z1 = t + h``) and is recessed ``h``
  into it on the substrate replicated from that master (``z1 = t - h``);
- a *hole* goes through the plate (``z1 = 0``).

Every wall face is a plane (line pieces) or a cylinder (arc pieces, each under 360 deg),
bounded by four edges shared with its neighbours, the border face and the top, floor or
bottom face, so the STEP stays one closed solid and the STL stays watertight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from registration.fiducials import Circle, Stadium, outline, place_fiducials

from ..model.outline import Arc, Line, Outline, mirrored_pieces, scaled_pieces
from ..model.polarity import Polarity

__all__ = ["Line", "Arc", "Feature", "circle_loop", "polygon_loop", "slot_loop", "mirrored",
           "features_for", "scaled", "made_at"]


@dataclass(frozen=True)
class Feature:
    id: str
    pieces: tuple  # Line | Arc, counter-clockwise, each piece's end is the next one's start
    kind: str  # "mark" or "hole"
    height_mm: float = 0.0  # marks only

    def z1(self, t: float, polarity: Polarity) -> float:
        if self.kind == "hole":
            return 0.0
        return t + self.height_mm if polarity == Polarity.MASTER else t - self.height_mm

    def polyline(self, tol_mm: float) -> np.ndarray:
        """(M, 2) outline vertices, counter-clockwise, chord sagitta <= tol_mm on arcs."""
        return Outline("feature", self.pieces).polyline(tol_mm)


def circle_loop(cx: float, cy: float, r: float) -> tuple:
    """A circle as two half arcs (no seam edge needed on the cylinder wall)."""
    return (Arc((cx, cy), r, 0.0, math.pi), Arc((cx, cy), r, math.pi, 2 * math.pi))


def polygon_loop(xy: np.ndarray) -> tuple:
    xy = np.asarray(xy, float)
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    if area < 0:
        xy = xy[::-1]
    return tuple(Line(tuple(xy[i]), tuple(xy[(i + 1) % len(xy)])) for i in range(len(xy)))


def slot_loop(cx: float, cy: float, width: float, length: float, angle_rad: float) -> tuple:
    """A slot (stadium) of the given width and overall length along ``angle_rad``."""
    r = width / 2
    half = length / 2 - r
    ux, uy = math.cos(angle_rad), math.sin(angle_rad)
    a = (cx - half * ux, cy - half * uy)
    b = (cx + half * ux, cy + half * uy)
    nx, ny = -uy, ux  # left of the axis
    return (
        Line((a[0] - r * nx, a[1] - r * ny), (b[0] - r * nx, b[1] - r * ny)),
        Arc(b, r, angle_rad - math.pi / 2, angle_rad + math.pi / 2),
        Line((b[0] + r * nx, b[1] + r * ny), (a[0] + r * nx, a[1] + r * ny)),
        Arc(a, r, angle_rad + math.pi / 2, angle_rad + 3 * math.pi / 2),
    )


def mirrored(f: Feature, width_mm: float) -> Feature:
    """The feature mirrored about x = width/2, its outline still counter-clockwise."""
    return Feature(f.id, mirrored_pieces(f.pieces, width_mm), f.kind, f.height_mm)


def features_for(design) -> list[Feature]:
    """The fiducials and pin holes of a design (``registration.fiducials``) as features,
    in part coordinates."""
    out = []
    for fid in place_fiducials(design):
        kind = "hole" if fid.through else "mark"
        for j, lp in enumerate(outline(fid)):
            if isinstance(lp, Circle):
                pieces = circle_loop(lp.cx, lp.cy, lp.r)
            elif isinstance(lp, Stadium):
                dx, dy = lp.x2 - lp.x1, lp.y2 - lp.y1
                pieces = slot_loop((lp.x1 + lp.x2) / 2, (lp.y1 + lp.y2) / 2, 2 * lp.r,
                                   math.hypot(dx, dy) + 2 * lp.r, math.atan2(dy, dx))
            else:
                pieces = polygon_loop(lp)
            out.append(Feature(f"{fid.id}.{j}", pieces, kind, design.fiducial_height_mm))
    return out


def scaled(f: Feature, k: float) -> Feature:
    """The feature ``k`` times larger about the plate corner (outline and height)."""
    return Feature(f.id, scaled_pieces(f.pieces, k), f.kind, f.height_mm * k)


def made_at(design, k: float):
    """The design and its features as a generation made ``k`` times the design size (see
    :meth:`substrate.model.order.Order.scale`): ``(design, None)`` when ``k`` is 1, so the
    writers place the design's own features."""
    if k == 1.0:
        return design, None
    return design.scaled(k), [scaled(f, k) for f in features_for(design)]
