"""Registration that adapts to the plate: coupons of both presets, round plates and wafers.

Everything is checked here from the definitions, not from the code under test: chirality by
a brute-force search over reflections, edge clearance against the analytic outline (the
rectangle, the circle and its flat), rim clearance against the lattice centres and the
dimple radius.
"""

import itertools
import json
import math
import re

import numpy as np
import pytest

from registration.fiducials import fiducial_plan, fit_margin, outline, place_fiducials
from registration.mask import MaskOptions, mask_artwork
from substrate.cli.main import main
from substrate.errors import DesignError
from substrate.model import preset

SIZES = (10, 15, 20, 25)
PRESETS = ("1.0mm", "2.3mm")
#: part feature to plate edge and to the nearest rim, in mark sizes (the documented rules)
EDGE, RIM = 0.5, 1.0
#: mask window of a mark: dark frame out to 1.5 mark sizes, 0.1 mm from every rim
FRAME, FIELD_GAP = 1.5, 0.1


def _coupon(name, n):
    """The design ``substrate build --preset NAME --size NxN`` builds (no --margin)."""
    base = preset(name)
    d, _ = fit_margin(lambda m: base.replace(size_mm=(n, n), **({} if m is None else
                                                                 {"margin_mm": m})),
                      base.margin_mm)
    return d


def _marks(fids):
    return [f for f in fids if f.kind in ("cross", "dot")]


def _reflection_residual(p):
    """Smallest RMS residual over all permutations and all reflections (line angle on a
    0.05 deg grid, best translation in closed form) mapping the points onto themselves."""
    q = p - p.mean(axis=0)
    t = np.radians(np.arange(0.0, 180.0, 0.05))
    c, s = np.cos(2 * t), np.sin(2 * t)
    best = math.inf
    for perm in itertools.permutations(range(len(q))):
        y = q[list(perm)]
        # reflect every point about each line through the centroid: (c x + s y, s x - c y)
        rx = c[:, None] * q[None, :, 0] + s[:, None] * q[None, :, 1]
        ry = s[:, None] * q[None, :, 0] - c[:, None] * q[None, :, 1]
        res = np.sqrt(((rx - y[None, :, 0]) ** 2 + (ry - y[None, :, 1]) ** 2).mean(axis=1))
        best = min(best, float(res.min()))
    return best


def _samples(f):
    """Points on the feature's part outline (vertices and 10 points along every edge)."""
    pts = []
    for loop in outline(f, tol_mm=1e-3):
        a, b = loop, np.roll(loop, -1, axis=0)
        pts += [a + k * (b - a) for k in np.linspace(0, 1, 11)]
    return np.concatenate(pts)


def _rect_edge(pts, w, h):
    return np.minimum.reduce([pts[:, 0], pts[:, 1], w - pts[:, 0], h - pts[:, 1]])


def _round_edge(pts, d, flat):
    """Distance inside a circle of diameter d centred at (d/2, d/2) with a flat of chord
    ``flat`` at -y (negative outside)."""
    r = d / 2
    inside_circle = r - np.hypot(pts[:, 0] - r, pts[:, 1] - r)
    if not flat:
        return inside_circle
    y_flat = r - math.sqrt(r * r - (flat / 2) ** 2)
    return np.minimum(inside_circle, pts[:, 1] - y_flat)


def _assert_clearances(d, fids, edge_of):
    """Every feature from the definitions: part edge and rim clearance in mark sizes, the
    marks' mask frames inside the plate and 0.1 mm from every rim."""
    from scipy.spatial import cKDTree

    s = d.fiducial_size_mm
    tree = cKDTree(d.lattice.centers)
    r = d.dimple_diameter_mm / 2
    for f in fids:
        size = d.pin_diameter_mm if f.kind.startswith("pin") else s
        pts = _samples(f)
        assert edge_of(pts).min() >= EDGE * size - 1e-6, (f.id, edge_of(pts).min())
        rim = tree.query(pts)[0] - r
        assert rim.min() >= RIM * size - 1e-6, (f.id, rim.min())
        if f.kind in ("cross", "dot"):
            ring = f.xy + FRAME * s * np.c_[np.cos(np.linspace(0, 2 * np.pi, 721)),
                                           np.sin(np.linspace(0, 2 * np.pi, 721))]
            assert edge_of(ring).min() >= 0.1 - 1e-6, f.id
            assert tree.query(ring)[0].min() - r >= FIELD_GAP - 1e-6, f.id
    # marks' frames do not overlap one another
    m = _marks(fids)
    for a, b in itertools.combinations(m, 2):
        assert math.hypot(a.x_mm - b.x_mm, a.y_mm - b.y_mm) >= 2 * FRAME * s, (a.id, b.id)


def _assert_chiral(d, fids):
    p = np.array([[f.x_mm, f.y_mm] for f in _marks(fids)])
    assert len(p) >= 4
    assert _reflection_residual(p) > d.fiducial_size_mm  # far above zero (0 = symmetric)


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("n", SIZES)
def test_coupons_of_both_presets_hold_a_chiral_set(name, n):
    d = _coupon(name, n)
    assert d.size_mm == (n, n) and d.margin_mm <= 4.0 and d.dimple_count >= 1
    plan = fiducial_plan(d)
    fids = plan.fiducials
    assert {f.id for f in _marks(fids)} >= {"F1", "F2", "F3", "F4"}
    assert plan.set == "reduced" and plan.dropped  # a 50 mm preset's full set does not fit
    assert all(x["what"] and x["why"] for x in plan.dropped)
    _assert_chiral(d, fids)
    _assert_clearances(d, fids, lambda p: _rect_edge(p, n, n))
    # bigger coupons keep more of the registration: verniers from 15 mm on, six from 20
    verniers = [f for f in fids if f.kind.startswith("vernier")]
    assert len(verniers) >= {10: 0, 15: 3, 20: 6, 25: 6}[n]


@pytest.mark.parametrize("name", PRESETS)
def test_presets_keep_the_full_set(name):
    plan = fiducial_plan(preset(name))
    assert plan.set == "full" and plan.layout == "corners" and plan.dropped == []
    vern = [f for f in plan.fiducials if f.kind.startswith("vernier")]
    assert len(vern) == 6 and all(f.count == 41 for f in vern)


def test_a_plate_too_small_is_refused_naming_a_size_that_builds():
    d = preset("1.0mm").replace(size_mm=(8.0, 8.0), margin_mm=3.0)
    with pytest.raises(DesignError) as ei:
        place_fiducials(d)
    msg = str(ei.value)
    assert msg.startswith("size_mm=8x8 is too small") and "chiral" in msg
    w, h = (float(v) for v in re.search(r"is ([\d.]+) x ([\d.]+) mm", msg).groups())
    fids = place_fiducials(d.replace(size_mm=(w, h)))  # the named size really holds a set
    _assert_chiral(d, fids)
    _assert_clearances(d.replace(size_mm=(w, h)), fids, lambda p: _rect_edge(p, w, h))
    with pytest.raises(DesignError):  # and it is the smallest, to the 0.5 mm step
        place_fiducials(d.replace(size_mm=(w - 0.5, h - 0.5)))


@pytest.mark.parametrize("shape,d_mm,flat,extra", [
    ("wafer", 100, 32.5, {}),
    ("round", 40, 10, {}),
    # the design-file example: a mould insert with a keep-out at the centre, 3 mm margin
    ("round", 40, 10, {"margin_mm": 3.0, "clearance_mm": 0.2, "keep_outs": [
        {"shape": "circle", "center_mm": [20, 20], "diameter_mm": 6}]}),
])
@pytest.mark.slow
def test_round_plates_and_wafers_get_marks_inside_the_outline(shape, d_mm, flat, extra):
    spec = {"shape": shape, "diameter_mm": d_mm}
    if shape == "round":
        spec["flat_mm"] = flat
    d = preset("1.0mm").replace(outline=spec, **extra)
    plan = fiducial_plan(d)
    assert plan.layout == "outline search"
    fids = plan.fiducials
    _assert_chiral(d, fids)
    _assert_clearances(d, fids, lambda p: _round_edge(p, d_mm, flat))
    assert [f for f in fids if f.kind.startswith("vernier")]  # verniers where they fit
    # the marks spread over the plate, not bunched: the L spans most of the diameter
    m = {f.id: f for f in fids}
    assert m["F2"].x_mm - m["F1"].x_mm > 0.5 * d_mm and m["F3"].y_mm - m["F1"].y_mm > 0.5 * d_mm


@pytest.mark.parametrize("design", [
    pytest.param(lambda: _coupon("1.0mm", 10), id="coupon-10"),
    pytest.param(lambda: preset("1.0mm").replace(outline={"shape": "round", "diameter_mm": 40,
                                                          "flat_mm": 10}), id="round-40"),
])
@pytest.mark.slow
def test_mask_stays_inside_the_outline_and_off_the_dimples(design):
    """Every dark element but the printed outline lies inside the plate by 0.1 mm (the
    film is cut along it) and 0.1 mm from every rim; the outline follows the plate."""
    d = design()
    W, H = d.size_mm
    art, _, info = mask_artwork(d, opts=MaskOptions(toner_side="up"))
    if d.outline is None:
        edge_of = lambda p: _rect_edge(p, W, H)  # noqa: E731
    else:
        edge_of = lambda p: _round_edge(p, 40, 10)  # noqa: E731
    c, r = d.lattice.centers, d.dimple_diameter_mm / 2
    for lay in art.layers:
        for piece in lay.pieces:
            for lp in piece.loops():
                a, b = lp, np.roll(lp, -1, axis=0)
                pts = np.concatenate([a + k * (b - a) for k in np.linspace(0, 1, 6)])
                if lay.name == "outline":  # on the plate's edge, within the band width
                    assert np.abs(edge_of(pts)).max() <= 0.03 + 2e-4 + 1e-6  # + chord sag
                    continue
                assert edge_of(pts).min() >= 0.1 - 1e-6, lay.name
                dist = np.hypot(pts[:, None, 0] - c[None, :, 0], pts[:, None, 1] - c[None, :, 1])
                assert dist.min() - r >= 0.1 - 1e-6, lay.name
    assert any(lay.name == "text" and lay.pieces for lay in art.layers)  # a print line
    assert "mask_dropped" in info  # the scale bars do not fit: said


def test_cli_coupon_margin_rule():
    """--size without --margin: a plate that holds the full set keeps the preset margin; a
    coupon gets a smaller one, said in a note."""
    from substrate.cli.common import design_and_notes, design_from_args

    class Args:
        design_file, preset, pitch, margin, name, fiducial_kind = None, "1.0mm", None, None, \
            None, None

    a = Args()
    a.size = (60.0, 40.0)
    d, notes = design_and_notes(a)
    assert d.margin_mm == 4.0 and notes == ()
    a.size = (10.0, 10.0)
    d, notes = design_and_notes(a)
    assert d.margin_mm < 4.0 and "margin_mm=4" in notes[0]
    a.margin = 3.5  # an explicit margin is kept
    assert design_from_args(a).margin_mm == 3.5


@pytest.mark.slow
def test_build_a_coupon_end_to_end(tmp_path, capsys):
    out = tmp_path / "c"
    code = main(["build", "--preset", "2.3mm", "--size", "10x10", "--out", str(out),
                 "--formats", "step", "--polarity", "substrate"])
    assert code == 0
    err = capsys.readouterr().err
    assert "registration: reduced set" in err and "margin_mm=4 (the preset's)" in err
    man = json.loads((out / "manifest.json").read_text())
    reg = man["registration"]
    assert reg["set"] == "reduced" and reg["marks"] == ["F1", "F2", "F3", "F4"]
    assert reg["dropped"] and all({"what", "why"} <= set(x) for x in reg["dropped"])
    assert "margin_mm=4" in reg["notes"][0]
    assert man["design"]["size_mm"] == [10.0, 10.0] and man["design"]["margin_mm"] < 4.0
    assert {f["id"] for f in man["fiducials"]} >= {"F1", "F2", "F3", "F4"}
    assert "substrate_step" in man["artifacts"] and "mask_pdf" in man["artifacts"]


def test_a_round_plate_too_small_is_refused_naming_a_diameter_that_builds():
    d = preset("1.0mm").replace(outline={"shape": "round", "diameter_mm": 12})
    with pytest.raises(DesignError) as ei:
        place_fiducials(d)
    msg = str(ei.value)
    assert msg.startswith("round outline diameter_mm=12 is too small") and "free zone" in msg
    dia = float(re.search(r"is diameter ([\d.]+) mm", msg).group(1))
    assert dia > 12
    big = d.replace(outline={"shape": "round", "diameter_mm": dia})
    fids = place_fiducials(big)
    _assert_chiral(big, fids)
    _assert_clearances(big, fids, lambda p: _round_edge(p, dia, 0))


def test_pins_on_a_round_plate_are_refused_at_once():
    d = preset("1.0mm").replace(outline={"shape": "round", "diameter_mm": 20}, pin_holes=True)
    with pytest.raises(DesignError, match=r"pin_holes=true with pin_diameter_mm=2 .*keep-outs"):
        place_fiducials(d)
