"""STEP of both polarities, reloaded with OCC and checked as geometry."""

import re

import numpy as np
import pytest

from substrate import preset
from substrate.export.step import write_step


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_step_reloads_as_one_valid_closed_solid(tmp_path, case, polarity, cad_design, read_step,
                                                analytic_cap, file_centers):
    d = cad_design(case)
    p = write_step(d, tmp_path / "x.step", polarity=polarity)[0]
    info = read_step(p)
    R, h, vcap = analytic_cap(1.0)
    n = d.dimple_count
    assert n > 20
    assert info["solids"] == 1
    assert info["valid"]
    assert info["edge_face_counts"] == [2]  # closed: every edge between exactly two faces
    assert len(info["spheres"]) == n
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)
    # sphere centres: below the plate top by R - h on a master (mirrored frame), above on a
    # substrate
    sc = np.array(info["sphere_centers"])
    want = file_centers(d, polarity)
    zc = d.base_thickness_mm + (h - R if polarity == "master" else R - h)
    key = lambda a: np.lexsort((np.round(a[:, 1], 6), np.round(a[:, 0], 6)))  # noqa: E731
    got = sc[key(sc)]
    np.testing.assert_allclose(got[:, :2], want[key(want)], atol=1e-9)
    np.testing.assert_allclose(got[:, 2], zc, atol=1e-9)
    w, hh = d.size_mm
    plate = w * hh * d.base_thickness_mm
    expected = plate + (n if polarity == "master" else -n) * vcap
    assert info["volume"] == pytest.approx(expected, rel=1e-6)


def test_step_units_and_entities_in_text(tmp_path, cad_design):
    d = cad_design("land")
    text = write_step(d, tmp_path / "x.step")[0].read_text()
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    assert text.count("SPHERICAL_SURFACE(") == d.dimple_count
    assert text.count("MANIFOLD_SOLID_BREP(") == 1
    assert "AUTOMOTIVE_DESIGN" in text


def test_step_is_byte_identical_for_the_same_design(tmp_path, cad_design):
    d = cad_design("touching")
    a = write_step(d, tmp_path / "a.step")[0].read_bytes()
    again = preset("1.0mm").replace(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none",
                                    land_mm=0.0)
    b = write_step(again, tmp_path / "b.step")[0].read_bytes()
    assert a == b


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_step_header_and_product_say_the_frame(tmp_path, polarity, cad_design):
    """FILE_DESCRIPTION and the PRODUCT's description name the file's frame: the master is
    mirrored (x = W - x_part, a cast mirrors), the substrate in part coordinates."""
    d = cad_design("land")  # 16 mm wide
    text = write_step(d, tmp_path / "x.step", polarity=polarity)[0].read_text()
    head = text[: text.index("DATA;")]
    desc = re.search(r"FILE_DESCRIPTION\(\((.*)\),'2;1'\);", head).group(1)
    frame = ("master file frame: MIRRORED, x = 16 - x_part" if polarity == "master"
             else "part coordinates")
    assert frame in desc
    assert re.fullmatch(r"'[^']*'(,'[^']*')*", desc)  # a list of STEP strings, no stray quote
    prod = [ln for ln in text.splitlines() if ln.split("=", 1)[-1].startswith("PRODUCT(")]
    assert len(prod) == 1 and frame in prod[0]
    assert ("MIRRORED" in text) == (polarity == "master")
