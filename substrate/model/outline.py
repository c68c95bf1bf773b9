"""Plane outlines: the plate, the dimple field and its keep-out zones, made of exact pieces.

An :class:`Outline` is one closed loop of straight :class:`Line` and circular :class:`Arc`
pieces, counter-clockwise seen from +z, in part coordinates (mm). The STEP writer turns the
pieces into planes and cylinders (exact), the STL and the artwork into polylines within a
chordal tolerance; the lattice keeps a dimple where its signed distances say its rim lies
inside the field and outside every keep-out (:meth:`Outline.signed_distance`, exact for both
kinds of piece).

Shapes, as written in a design file (``[outline]``, ``[field_outline]``, ``[[keep_outs]]``)::

    shape = "rectangle"  size_mm = [w, h]  (optional origin_mm, corner_radius_mm | chamfer_mm)
    shape = "round"      diameter_mm = D   (optional flat_mm: chord of a locating flat at -y,
                                             or notch = true: a 90 deg V notch, 1 mm deep)
    shape = "circle"     same as round; as a field or keep-out also center_mm = [x, y]
    shape = "wafer"      diameter_mm = 100 | 150 | 200 (SEMI M1 primary flat 32.5 / 57.5 mm,
                                             the 200 mm wafer a notch; notch = true or
                                             flat_mm override)
    shape = "polygon"    points_mm = [[x, y], ...]  (simple, three or more corners)

A plate outline lies with its bounding box's lower-left corner at the part origin (round
plates and wafers: the bounding box of the full circle, so the centre is at (D/2, D/2)).

This module is the front: the loop and its pieces are :mod:`substrate.model.pieces`, each
shape a class of :mod:`substrate.model.plates` (registry ``SHAPES``).
"""

from __future__ import annotations

from typing import Any

from .pieces import (
    Arc,
    Line,
    Outline,
    box_edge_points,
    grid_inside,
    mirrored_pieces,
    moved_pieces,
    polygon_contains,
    polygon_distance,
    scaled_pieces,
)
from .plates import SHAPES as _REGISTRY
from .plates import pair_mm, parse
from .plates.circular import NOTCH_DEPTH_MM, WAFER_FLATS_MM, round_outline
from .plates.polygon import polygon
from .plates.rectangle import rectangle

__all__ = ["Line", "Arc", "Outline", "outline_from", "rectangle", "round_outline", "scaled_spec",
           "moved_pieces", "scaled_pieces", "mirrored_pieces", "polygon_contains",
           "polygon_distance", "grid_inside", "box_edge_points", "pair_mm",
           "polygon", "WAFER_FLATS_MM", "NOTCH_DEPTH_MM", "SHAPES"]

#: the design file's shape names (:data:`substrate.model.plates.SHAPES` holds the classes)
SHAPES = tuple(_REGISTRY)


def outline_from(spec: Any, *, what: str, plate: bool) -> Outline:
    """Validate a design-file table and build its outline; ``plate``: a plate outline (at the
    part origin), otherwise a field or keep-out (``center_mm``/``origin_mm`` placed)."""
    return parse(spec, what=what, plate=plate)


def scaled_spec(spec: dict, k: float) -> dict:
    """A design-file table with every length ``k`` times larger; a wafer becomes the round
    plate it is (a scaled wafer is no standard wafer), its flat or notch kept."""
    kind = _REGISTRY.get(spec.get("shape"))  # type: ignore[arg-type]
    if kind is None:  # not a shape table: its lengths scaled all the same
        return _REGISTRY["polygon"].scaled(spec, k)[1]
    return kind.scaled(spec, k)[1]
