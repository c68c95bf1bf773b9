"""Good scans of the independent generator that the check once failed.

A good optical map whose edge runs through the steep wall of a dimple beyond it: the wall
drops out (NaN) along the edge and a sliver of it, one pixel in, is measured. That sliver is
the dimple's wall, not land: the land check must not call it a scratch on the land (it did
on good maps 051, 055 and 057 of bench/bench_verdicts.py --n 60, all this way)."""

import numpy as np
import pytest

from independent import cases as cs
from independent import scenes as sc
from substrate.metrology.check.areal_dimple import measured_edge

#: good maps of ``bench_verdicts.py --n 60`` (seed 18) whose edge cuts a dimple's wall
EDGE_CUT_MAPS = {"057-map-good": 697626623, "051-map-good": 1059601181}


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return sc.coupon("1.0mm").save(tmp_path_factory.mktemp("design") / "coupon.toml")


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EDGE_CUT_MAPS))
def test_a_wall_cut_by_the_map_edge_is_not_a_land_defect(name, design_file, tmp_path):
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_map(np.random.default_rng(EDGE_CUT_MAPS[name]), f, name, None)
    case = case.write(tmp_path)
    code, res, text = sc.run_check_here(case, design_file, "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    land = [d for d in res["land"]["defects"] if d["verdict"] == "fail"]
    assert not land, land
    assert res["verdict"] == "pass" and code == 0, res["reasons"]


def test_the_measured_edge_takes_in_the_unmeasured_band_along_it_only():
    z = np.zeros((12, 12))
    z[2:7, 0:2] = np.nan  # a band joined to the map's left edge
    z[5:7, 5:7] = np.nan  # a dropout inside the map
    border = np.zeros(z.shape, bool)
    border[0], border[-1], border[:, 0], border[:, -1] = True, True, True, True
    e = measured_edge(border, z)
    assert e[border].all()
    assert e[2:7, 0:3].all()  # the band and the pixel beside it
    assert not e[3:8, 4:8].any()  # an inner dropout does not widen the edge
    assert not e[8:10, 3:9].any()


def test_spikes_on_the_lead_in_land_are_not_a_dimple(design_file, tmp_path):
    """Good line 036 of ``bench_verdicts.py --n 60``: two single-point -50 um spikes 0.23 mm
    apart on the land before the first dimple were merged into one deep stretch, taken for a
    dimple and failed as "not a circular cap" (a false fail); then, no longer a dimple, the
    merged stretch kept the first dimple's left land out of its reference and the good line
    was inconclusive. Each spike alone is dropped (within the bound) and the line passes."""
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_line(np.random.default_rng(491667735), f, "036-line-good", None)
    code, res, text = sc.run_check_here(case.write(tmp_path), design_file,
                                        "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    assert res["verdict"] == "pass" and code == 0, res["reasons"]
    assert all(d["x_mm"] > 0.5 for d in res["dimples"]), [d["x_mm"] for d in res["dimples"]]
    assert len(res["dimples"]) == 4
