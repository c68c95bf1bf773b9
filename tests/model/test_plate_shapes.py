"""Plate shapes are registered classes (``substrate.model.plates.SHAPES``): a moved, scaled or
mirrored outline keeps a design-file table that parses back into the same loop (the table and
the pieces are transformed by separate code, so a stale table shows), and a shape registered
in a test, and nowhere else, is read from a design file, described and moved."""

import math

import numpy as np
import pytest

from substrate.export import spec_outline
from substrate.model.outline import outline_from
from substrate.model.pieces import Line, Outline
from substrate.model.plates import SHAPES, PlateShape, parse
from substrate.model.plates.base import check_keys, g, pair_mm

#: (table, plate?) of every registered shape, as fields/keep-outs and as plates
TABLES = [
    ({"shape": "rectangle", "size_mm": [6, 4], "origin_mm": [2, 3], "corner_radius_mm": 1}, False),
    ({"shape": "rectangle", "size_mm": [6, 4], "chamfer_mm": 0.5}, True),
    ({"shape": "circle", "diameter_mm": 5, "center_mm": [7, 4], "flat_mm": 2}, False),
    ({"shape": "round", "diameter_mm": 30, "flat_mm": 10}, True),
    ({"shape": "wafer", "diameter_mm": 100}, True),
    ({"shape": "polygon", "points_mm": [[1, 1], [9, 2], [5, 7]]}, False),
]


def _same_loop(a: Outline, b: Outline) -> None:
    """Every polyline point of each loop lies on the other's exact pieces."""
    assert a.shape == b.shape and len(a.pieces) == len(b.pieces)
    assert b.distance(a.polyline(1e-3)).max() < 1e-9, (a.spec, b.spec)
    assert a.distance(b.polyline(1e-3)).max() < 1e-9, (a.spec, b.spec)
    assert a.area == pytest.approx(b.area, rel=1e-9)


def test_every_registered_shape_is_covered():
    assert {t["shape"] for t, _ in TABLES} == set(SHAPES)


@pytest.mark.parametrize("table,plate", TABLES, ids=lambda v: v["shape"] if isinstance(v, dict)
                         else str(v))
def test_moved_mirrored_scaled_tables_parse_back_into_the_loop(table, plate):
    o = outline_from(table, what="t", plate=plate)
    assert o.kind is SHAPES[table["shape"]]
    moved = o.translated(3.5, -1.25)
    _same_loop(moved, outline_from(moved.spec, what="t", plate=False))
    W = o.bbox[2] + 4.0
    mirrored = o.mirrored_x(W)
    assert np.allclose(mirrored.bbox, (W - o.bbox[2], o.bbox[1], W - o.bbox[0], o.bbox[3]))
    _same_loop(mirrored, outline_from(mirrored.spec, what="t", plate=False))
    scaled = o.scaled(1.02)
    assert scaled.area == pytest.approx(o.area * 1.02**2, rel=1e-9)
    again = outline_from(scaled.spec, what="t", plate=plate)
    _same_loop(scaled, again)
    if table["shape"] == "wafer":  # a scaled wafer is no standard wafer: the round it is
        assert scaled.shape == "round" and scaled.spec["flat_mm"] == pytest.approx(32.5 * 1.02)


def test_a_plate_mirrored_about_its_width_keeps_a_plate_table():
    for table, plate in TABLES:
        if plate:
            o = outline_from(table, what="outline", plate=True)
            m = o.mirrored_x(o.plate_size[0])
            outline_from(m.spec, what="outline", plate=True)  # no origin_mm, no center_mm


class Hexagon(PlateShape):
    """A regular hexagon, flats at +-y: ``across_flats_mm``, ``center_mm`` (placed)."""

    name = "hexagon"

    def parse(self, spec, *, what, plate):
        check_keys(what, spec, {"across_flats_mm", "center_mm"})
        s = float(spec["across_flats_mm"])
        r = s / math.sqrt(3)  # circumradius
        cx, cy = (r, s / 2) if plate else pair_mm(f"{what}.center_mm", spec["center_mm"])
        pts = [(cx + r * math.cos(k * math.pi / 3), cy + r * math.sin(k * math.pi / 3))
               for k in range(6)]
        return Outline(self.name, tuple(Line(pts[k], pts[(k + 1) % 6]) for k in range(6)),
                       spec, self)

    def describe(self, o, *, placed=False):
        return f"hexagon {g(float(o.spec['across_flats_mm']))} mm across flats"

    def moved(self, spec, dx, dy):
        r = float(spec["across_flats_mm"]) / math.sqrt(3)
        x, y = spec.get("center_mm", (r, float(spec["across_flats_mm"]) / 2))
        return {**spec, "center_mm": [x + dx, y + dy]}

    def mirrored(self, spec, width_mm):
        r = float(spec["across_flats_mm"]) / math.sqrt(3)
        x, y = spec.get("center_mm", (r, float(spec["across_flats_mm"]) / 2))
        return {**spec, "center_mm": [width_mm - x, y]}


def test_a_shape_registered_in_one_line_is_read_described_and_moved(monkeypatch, small_design):
    monkeypatch.setitem(SHAPES, "hexagon", Hexagon())
    ko = {"shape": "hexagon", "across_flats_mm": 2.0, "center_mm": [4.0, 4.2]}
    d = small_design(keep_outs=[ko])
    (k,) = d.keep_outs
    assert k.kind.name == "hexagon"
    assert k.area == pytest.approx(math.sqrt(3) / 2 * 2.0**2)  # (sqrt 3 / 2) s^2
    assert spec_outline.describe(k, placed=True) == "hexagon 2 mm across flats"
    assert spec_outline.keep_out_label(1, k) == "K1 hexagon 2.309 x 2 at 2.845, 3.2"  # 2s/sqrt3
    near = np.hypot(*(d.lattice.centers - (4.0, 4.2)).T).min()
    assert near > 1.0  # the keep-out (and its clearance) took the middle dimples
    moved = k.translated(1.0, 0.0)
    assert moved.spec["center_mm"] == [5.0, 4.2]
    assert parse(moved.spec, what="k", plate=False).bbox == pytest.approx(moved.bbox)


def test_an_unknown_shape_names_the_registry():
    from substrate.errors import DesignError

    with pytest.raises(DesignError, match=r"outline.shape='oval' must be one of rectangle, "
                                          r"round, circle, wafer, polygon"):
        outline_from({"shape": "oval"}, what="outline", plate=True)
