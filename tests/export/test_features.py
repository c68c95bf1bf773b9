"""Fiducial marks and pin holes in the plate: the STEP stays one valid closed solid and the
STL watertight, with the volume each feature adds or removes; the master mirrors them."""

import math

import numpy as np
import pytest

from registration.fiducials import Circle, outline, place_fiducials
from substrate import preset
from substrate.export.features import Feature, circle_loop, polygon_loop, slot_loop
from substrate.export.step import write_step
from substrate.export.stl import write_stl


def _features(d):
    """A cross and a dot (marks), a round hole and a slot (through), built by hand here."""
    a, L = 0.2, 0.5
    cross = np.array([(a, -a), (L, -a), (L, a), (a, a), (a, L), (-a, L), (-a, a), (-L, a),
                      (-L, -a), (-a, -a), (-a, -L), (a, -L)])
    w, h = d.size_mm
    feats = [
        Feature("c1", polygon_loop(cross + [2.5, 2.5]), "mark", 0.05),
        Feature("d1", circle_loop(w - 2.5, 2.5, 0.5), "mark", 0.05),
        Feature("h1", circle_loop(2.5, h - 2.5, 1.0), "hole"),
        Feature("s1", slot_loop(w - 2.5, h - 2.5, 1.0, 2.0, 0.3), "hole"),
    ]
    x, y = cross[:, 0], cross[:, 1]
    shoelace = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    marks = 0.05 * (shoelace + math.pi * 0.5**2)
    holes = d.base_thickness_mm * (math.pi * 1.0**2 + (1.0 * 1.0 + math.pi * 0.5**2))
    return feats, marks, holes


def _near(points, x0, y0, r):
    """Which of the (N, 3) points lie within r of (x0, y0) in plan."""
    return np.hypot(points[:, 0] - x0, points[:, 1] - y0) < r


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_features_keep_one_valid_solid_and_watertight_mesh(tmp_path, polarity, read_step,
                                                           load_stl, analytic_cap):
    d = preset("1.0mm").replace(size_mm=(20.0, 20.0), margin_mm=5.0, fiducial_kind="none")
    feats, marks, holes = _features(d)
    R, h, vcap = analytic_cap(1.0)
    s = 1 if polarity == "master" else -1
    exact = 20 * 20 * d.base_thickness_mm + s * d.dimple_count * vcap + s * marks - holes
    info = read_step(write_step(d, tmp_path / "f.step", polarity=polarity, features=feats)[0])
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == d.dimple_count
    assert info["volume"] == pytest.approx(exact, rel=1e-6)
    p, _ = write_stl(d, tmp_path / "f.stl", polarity=polarity, features=feats)
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent and (m.area_faces > 1e-12).all()
    assert m.volume == pytest.approx(exact, rel=2e-4)


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_preset_step_has_fiducials_and_unchanged_dimples(tmp_path, polarity, read_step,
                                                         load_stl, analytic_cap):
    """The preset's registration marks are part of the one solid: the volume grows (master)
    or shrinks (substrate) by each mark's outline area times its height, and the caps are all
    still there with the design radius."""
    d = preset("1.0mm").replace(pin_holes=True, margin_mm=6.0, size_mm=(34.0, 30.0))
    fids = place_fiducials(d)
    kinds = {f.kind for f in fids}
    assert {"cross"} <= kinds and {"pin_hole", "pin_slot"} <= kinds
    area_marks = 0.0
    for f in fids:
        if f.through:
            continue
        for lp in outline(f):
            if isinstance(lp, Circle):
                area_marks += math.pi * lp.r**2
            else:
                x, y = lp[:, 0], lp[:, 1]
                area_marks += 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    hole = [f for f in fids if f.kind == "pin_hole"][0]
    slot = [f for f in fids if f.kind == "pin_slot"][0]
    r_h, r_s = hole.size_mm / 2, slot.size_mm / 2
    area_holes = math.pi * r_h**2 + math.pi * r_s**2 + 2 * r_s * (slot.length_mm - slot.size_mm)
    info = read_step(write_step(d, tmp_path / "p.step", polarity=polarity)[0])
    R, h, vcap = analytic_cap(1.0)
    s = 1 if polarity == "master" else -1
    w, hh = d.size_mm
    t = d.base_thickness_mm
    exact = (w * hh * t + s * d.dimple_count * vcap + s * area_marks * d.fiducial_height_mm
             - area_holes * t)
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == d.dimple_count
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)
    assert info["volume"] == pytest.approx(exact, rel=1e-7)
    p, _ = write_stl(d, tmp_path / "p.stl", polarity=polarity)
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent


@pytest.mark.slow
def test_master_is_the_mirror_of_the_substrate(tmp_path, load_stl):
    """A cast mirrors: the master's files are mirrored (x -> W - x) so that the substrate cast
    from it, turned face up, is in part coordinates. The key mark F4, which no mirror maps
    onto another mark, stands at its mirrored place on the master and is recessed at its own
    place on the substrate."""
    d = preset("1.0mm").replace(size_mm=(34.0, 30.0))
    f4 = [f for f in place_fiducials(d) if f.id == "F4"][0]
    w, t, hf = d.size_mm[0], d.base_thickness_mm, d.fiducial_height_mm
    for pol, x_expect, z_mark in (("master", w - f4.x_mm, t + hf), ("substrate", f4.x_mm, t - hf)):
        p, _ = write_stl(d, tmp_path / f"{pol}.stl", polarity=pol)
        v = load_stl(p).vertices
        mark = v[np.abs(v[:, 2] - z_mark) < 1e-6]
        # the cross's outline at the mark's top (or floor)
        assert _near(mark, x_expect, f4.y_mm, f4.size_mm).sum() >= 12
        assert _near(mark, w - x_expect, f4.y_mm, f4.size_mm).sum() == 0  # not unmirrored
