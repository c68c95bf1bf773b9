"""The clearance rules of the registration features, measured against the plate outline
(:attr:`Design.plate_outline`, exact signed distances) and the dimple rims.

A part feature keeps ``EDGE_CLEARANCE`` sizes from the plate edge and ``RIM_CLEARANCE`` sizes
from every rim; its mask artwork keeps ``PAGE_GAP_MM`` inside the plate outline (the page is
the plate's bounding box, the film is cut along the outline) and ``FIELD_GAP_MM`` from every
rim; neighbouring features keep ``FEATURE_GAP_MM`` between their boxes. A keep-out
(``[[keep_outs]]``: ejector pins, gates, labels) is no place for a mark either: the part
feature keeps ``EDGE_CLEARANCE`` sizes and its artwork ``PAGE_GAP_MM`` outside every keep-out,
as from the plate edge. :func:`check` raises :class:`Misfit` with the first rule broken.
"""

from __future__ import annotations

import math

import numpy as np

from substrate.model.design import Design
from substrate.model.outline import Outline, box_edge_points

from .geometry import (
    EDGE_CLEARANCE,
    EPS_MM,
    FEATURE_GAP_MM,
    FIELD_GAP_MM,
    PAGE_GAP_MM,
    PIN_KINDS,
    RIM_CLEARANCE,
    Extent,
    Fiducial,
    extent_bbox,
)

__all__ = ["Misfit", "check", "what", "rim_distance", "edge_distance", "keep_out_distance",
           "SAMPLE_MM"]

#: boundary samples of a box on a non-rectangular plate, at most this far apart (mm)
SAMPLE_MM = 0.1


class Misfit(Exception):
    """A rule broken; ``margin``: a wider margin could help (rim rules), or not (plate size);
    ``final``: neither would (no search for a margin or a plate that works)."""

    def __init__(self, what: str, rule: str, *, margin: bool = True, final: bool = False):
        super().__init__(f"{what}: {rule}")
        self.what, self.rule, self.margin, self.final = what, rule, margin, final


def what(design: Design, f: Fiducial) -> str:
    """The feature as a message names it: the design fields that size it, kind and id."""
    if f.kind in PIN_KINDS:
        return (f"pin_holes=true with pin_diameter_mm={design.pin_diameter_mm:g} "
                f"({f.kind} {f.id})")
    return (f"fiducial_kind={design.fiducial_kind!r} with fiducial_size_mm="
            f"{design.fiducial_size_mm:g} ({f.kind} {f.id})")


def rim_distance(design: Design, extent: Extent) -> float:
    """Smallest distance (mm) from a circle or rectangle to any dimple rim; inf if none."""
    c = design.lattice.centers
    if len(c) == 0:
        return math.inf
    kind, e = extent
    if kind == "circle":
        d = np.hypot(c[:, 0] - e[0], c[:, 1] - e[1]) - e[2]
    else:
        dx = np.maximum.reduce([e[0] - c[:, 0], np.zeros(len(c)), c[:, 0] - e[2]])
        dy = np.maximum.reduce([e[1] - c[:, 1], np.zeros(len(c)), c[:, 1] - e[3]])
        d = np.hypot(dx, dy)
    return float(d.min() - design.cap.rim_radius_mm)


def edge_distance(plate: Outline, extent: Extent) -> float:
    """How far (mm) a circle or rectangle lies inside the plate outline (negative: it
    crosses it). Exact for circles and for boxes on an axis-rectangle plate; elsewhere the
    box edges are sampled every ``SAMPLE_MM`` (a convex plate's minimum is at a corner)."""
    kind, e = extent
    if kind == "circle":
        return float(-plate.signed_distance(np.array([[e[0], e[1]]]))[0] - e[2])
    if plate.is_axis_rectangle:
        X0, Y0, X1, Y1 = plate.bbox
        return min(e[0] - X0, e[1] - Y0, X1 - e[2], Y1 - e[3])
    return float(-plate.signed_distance(box_edge_points(e, SAMPLE_MM)).max())


def keep_out_distance(keep_outs, extent: Extent) -> float:
    """How far (mm) a circle or rectangle lies outside every keep-out (negative: it enters
    one; inf: there are none). Circles exact; boxes: their edges sampled every
    ``SAMPLE_MM / 4`` less half that spacing (the distance is 1-Lipschitz along an edge), and
    a keep-out whose outline lies inside the box counts as entered that deep."""
    kind, e = extent
    out = math.inf
    for ko in keep_outs:
        if kind == "circle":
            d = float(ko.signed_distance(np.array([[e[0], e[1]]]))[0] - e[2])
        else:
            step = SAMPLE_MM / 4
            d = float(ko.signed_distance(box_edge_points(e, step)).min()) - step / 2
            ring = ko.polyline(1e-4)
            deep = np.minimum.reduce([ring[:, 0] - e[0], e[2] - ring[:, 0],
                                      ring[:, 1] - e[1], e[3] - ring[:, 1]])
            if (deep > 0).any():
                d = min(d, -float(deep.max()))
        out = min(out, d)
    return out


def check(design: Design, fids: list[Fiducial]) -> None:
    """Raise :class:`Misfit` with the first clearance rule a feature of ``fids`` breaks."""
    plate = design.plate_outline
    eps = EPS_MM
    boxes: list[tuple[Fiducial, tuple[float, float, float, float]]] = []
    for f in fids:
        size = design.pin_diameter_mm if f.through else design.fiducial_size_mm
        part, mask = f.part_extent(), f.mask_extent()
        edge = edge_distance(plate, part)
        if edge < EDGE_CLEARANCE * size - eps:
            raise Misfit(what(design, f), f"it must keep {EDGE_CLEARANCE:g} x its size "
                         f"({EDGE_CLEARANCE * size:g} mm) from the plate edge, it has "
                         f"{edge:.3g} mm", margin=False)
        for ext, need, whose in ((part, EDGE_CLEARANCE * size, "it"),
                                 (mask, PAGE_GAP_MM, "its mask artwork")):
            ko = keep_out_distance(design.keep_outs, ext)
            if ko < need - eps:
                raise Misfit(what(design, f), f"{whose} must keep {need:g} mm outside every "
                             f"keep-out, it has {ko:.3g} mm", margin=False)
        rim = rim_distance(design, part)
        if rim < RIM_CLEARANCE * size - eps:
            raise Misfit(what(design, f), f"it must keep {RIM_CLEARANCE:g} x its size "
                         f"({RIM_CLEARANCE * size:g} mm) from the nearest dimple rim, "
                         f"it has {rim:.3g} mm")
        page = edge_distance(plate, mask)
        if page < PAGE_GAP_MM - eps:
            raise Misfit(what(design, f), f"its mask artwork must keep {PAGE_GAP_MM:g} mm "
                         f"inside the plate outline, it has {page:.3g} mm", margin=False)
        mrim = rim_distance(design, mask)
        if mrim < FIELD_GAP_MM - eps:
            raise Misfit(what(design, f), f"its mask artwork must keep {FIELD_GAP_MM:g} mm "
                         f"from every dimple rim, it has {mrim:.3g} mm")
        x0, y0, x1, y1 = extent_bbox(part)
        mx0, my0, mx1, my1 = extent_bbox(mask)
        box = (min(x0, mx0), min(y0, my0), max(x1, mx1), max(y1, my1))
        for other, ob in boxes:
            gap = max(ob[0] - box[2], box[0] - ob[2], ob[1] - box[3], box[1] - ob[3])
            if gap < FEATURE_GAP_MM - eps:
                raise Misfit(what(design, f), f"it needs {FEATURE_GAP_MM:g} mm free space "
                             f"from {other.kind} {other.id} along the plate edge", margin=False)
        boxes.append((f, box))
