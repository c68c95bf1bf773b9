"""Plate shapes: one module per shape, each a small :class:`PlateShape` (parse, describe,
label, its orientation mark, and its design-file table moved, scaled and mirrored with the
loop). :data:`SHAPES` is the registry the design file's ``shape`` is looked up in; a new
shape is its module plus one line here.
"""

from __future__ import annotations

from typing import Any

from ...errors import DesignError
from ..limits import show
from ..pieces import Outline
from . import circular, polygon, rectangle
from .base import PlateShape, pair_mm

__all__ = ["SHAPES", "PlateShape", "parse", "pair_mm"]

#: ``shape`` name -> the shape, in the order error messages list them (one line each)
SHAPES: dict[str, PlateShape] = {s.name: s for s in (
    rectangle.RECTANGLE,
    circular.KINDS["round"],
    circular.KINDS["circle"],
    circular.KINDS["wafer"],
    polygon.POLYGON,
)}


def parse(spec: Any, *, what: str, plate: bool) -> Outline:
    """Validate a design-file table and build its outline; ``plate``: a plate outline (at the
    part origin), otherwise a field or keep-out (``center_mm``/``origin_mm`` placed)."""
    if isinstance(spec, Outline):
        return spec
    if not isinstance(spec, dict) or "shape" not in spec:
        raise DesignError(f"{what} must be a table with a shape ({', '.join(SHAPES)})")
    shape = spec["shape"]
    if not isinstance(shape, str) or shape not in SHAPES:
        raise DesignError(f"{what}.shape={show(shape)} must be one of {', '.join(SHAPES)}")
    return SHAPES[shape].parse(dict(spec), what=what, plate=plate)
