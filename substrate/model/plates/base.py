"""What every plate shape is: a small class that reads its design-file table (``parse``),
says what it is in words (``describe``, ``label``) and keeps the table true when its loop is
moved, scaled or mirrored. One module per shape; :data:`substrate.model.plates.SHAPES`
lists them."""

from __future__ import annotations

import math
from typing import Any

from ...errors import DesignError
from ..limits import show
from ..pieces import Outline

__all__ = ["PlateShape", "pair_mm", "check_keys", "g"]


def g(v: float) -> str:
    """A length as the spec sheet writes it (4 significant digits)."""
    return f"{v:.4g}"


def pair_mm(what: str, v: Any) -> tuple[float, float]:
    """``[x, y]`` of a design file (mm) as two floats; DesignError naming ``what`` otherwise."""
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise DesignError(f"{what}={show(v)} must be [x, y] in mm")
    for c in v:
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
            raise DesignError(f"{what}={show(v)} must be two finite numbers")
    return float(v[0]), float(v[1])


def check_keys(what: str, spec: dict, allowed: set[str]) -> None:
    extra = sorted(set(spec) - allowed - {"shape"})
    if extra:
        raise DesignError(f"{what}: unknown key {', '.join(map(repr, extra))} for shape "
                          f"{spec['shape']!r}; known: {', '.join(sorted(allowed))}")


class PlateShape:
    """A shape of ``[outline]``, ``[field_outline]`` and ``[[keep_outs]]``."""

    #: the design file's ``shape``
    name = ""
    #: drawn and dimensioned as a circle (diameter, centre), not by its box
    round = False
    #: the standard the shape's marks follow, named on the drawing ("SEMI M1"), or ""
    standard = ""

    def parse(self, spec: dict, *, what: str, plate: bool) -> Outline:
        """Validate the table ``spec`` (its ``shape`` is this one's) and build the loop;
        ``plate``: a plate outline, at the part origin; otherwise a field or keep-out."""
        raise NotImplementedError

    def describe(self, o: Outline, *, placed: bool = False) -> str:
        """One line for the outline (``placed``: a field or keep-out, with its position)."""
        raise NotImplementedError

    def label(self, j: int, o: Outline) -> str:
        """Short plan-view label of keep-out ``j`` (from 1)."""
        x0, y0, x1, y1 = o.bbox
        return f"K{j} {self.name} {g(x1 - x0)} x {g(y1 - y0)} at {g(x0)}, {g(y0)}"

    def mark(self, o: Outline) -> tuple[str, float, tuple[float, float]] | None:
        """("flat", length, midpoint) or ("notch", depth, apex) the outline carries."""
        return None

    def moved(self, spec: dict, dx: float, dy: float) -> dict:
        raise NotImplementedError

    def scaled(self, spec: dict, k: float) -> tuple[PlateShape, dict]:
        """(shape, table) ``k`` times larger: every ``*_mm`` length scaled."""
        def scale(v):
            if isinstance(v, (list, tuple)):
                return [scale(x) for x in v]
            return v * k if isinstance(v, (int, float)) and not isinstance(v, bool) else v

        return self, {key: (scale(v) if key.endswith("_mm") else v) for key, v in spec.items()}

    def mirrored(self, spec: dict, width_mm: float) -> dict:
        raise NotImplementedError
