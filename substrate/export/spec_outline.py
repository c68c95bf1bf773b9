"""The plate outline, the field outline and the keep-outs on the spec sheet: their words
(the order page and the JSON) and their drawing in the plan view.

Round parts and wafers carry their orientation feature in the outline: a locating flat or a
90 deg V notch at -y (SEMI M1 names the wafer's primary flat and notch); a rectangle keeps
the order's orientation chamfer at x = W, y = H, which is not in the CAD files.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.design import Design
from ..model.outline import NOTCH_DEPTH_MM, Outline
from ..model.plates import SHAPES, PlateShape

__all__ = ["describe", "orientation", "outline_data", "keep_out_label", "ring",
           "is_rectangle", "is_round", "flat_of"]


def _g(v: float) -> str:
    return f"{v:.4g}"


def is_rectangle(design: Design) -> bool:
    """The plain plate: an axis rectangle without rounded or chamfered corners."""
    return design.plate_outline.is_axis_rectangle


def flat_of(o: Outline) -> tuple[str, float, tuple[float, float]] | None:
    """("flat", length, midpoint) or ("notch", depth, apex) of a round outline, else None."""
    return None if o.kind is None else o.kind.mark(o)


def describe(o: Outline, *, placed: bool = False) -> str:
    """One line for an outline (``placed``: a field or keep-out, with its position): its
    shape's words (:mod:`substrate.model.plates`)."""
    return _kind(o).describe(o, placed=placed)


def _kind(o: Outline) -> PlateShape:
    return o.kind if o.kind is not None else SHAPES[o.shape]  # type: ignore[return-value]


def is_round(o: Outline) -> bool:
    """Drawn and dimensioned as a circle (its shape says so)."""
    return _kind(o).round


def orientation(design: Design) -> str | None:
    """How the part shows its orientation when the outline carries it (None: a rectangle,
    whose orientation is the order's corner chamfer)."""
    o = design.plate_outline
    if is_rectangle(design):
        return None
    kind = _kind(o)
    feat = kind.mark(o)
    std = f"{kind.standard} " if kind.standard else ""
    if feat and feat[0] == "flat":
        return (f"the {std + 'primary ' if std else 'locating '}flat, "
                f"{_g(feat[1])} mm, at -y (part face up, <<sheet:plan>>); no corner chamfer")
    if feat:
        return (f"the {std}notch, 90 deg, "
                f"{NOTCH_DEPTH_MM:g} mm deep, at -y (part face up, <<sheet:plan>>); no corner "
                "chamfer")
    if kind.round and not kind.standard:
        return ("none in the outline (a plain round part): orient by the fiducials; no "
                "corner chamfer")
    return "by the outline as drawn on <<sheet:plan>> (in the CAD files); no corner chamfer"


def keep_out_label(j: int, o: Outline) -> str:
    """Short plan-view label of keep-out ``j`` (numbered from 1), part coordinates."""
    return _kind(o).label(j, o)


def _spec(o: Outline, placed: bool = True) -> dict[str, Any]:
    return {**o.spec, "description": describe(o, placed=placed), "bbox_mm": list(o.bbox),
            "area_mm2": o.area}


def outline_data(design: Design) -> dict[str, Any]:
    """The JSON keys ``outline``, ``field_outline``, ``keep_outs``, ``clearance_mm`` and
    ``plate_area_mm2`` (part coordinates, mm)."""
    plate = design.plate_outline
    return {
        "outline": _spec(plate, placed=False),
        "field_outline": None if design.field_outline is None else _spec(design.field_outline),
        "keep_outs": [{**_spec(k), "id": f"K{j}"} for j, k in enumerate(design.keep_outs, 1)],
        "clearance_mm": design.clearance_mm,
        "plate_area_mm2": plate.area,
        "orientation": orientation(design),
    }


def ring(o: Outline, to_x, tol_mm: float) -> np.ndarray:
    """The closed polyline of ``o`` (first point repeated), x mapped through ``to_x``."""
    p = o.polyline(tol_mm)
    p = np.vstack([p, p[:1]])
    return np.column_stack([[to_x(x) for x in p[:, 0]], p[:, 1]])
