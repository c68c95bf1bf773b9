"""Debris on the land, taller than a cap is deep is not: map 033 of
``bench/bench_verdicts.py --n 60`` (seed 18), a ball of debris 0.05-0.08 mm across between
three dimples, of which an optical objective sees the top (about ten pixels, +65 um) ringed by
unmeasured slopes. On a substrate the land check took only points within the detection depth
(30 % of the sag) of the land, so the top was never judged; on a master the debris stands up
like a cap, was taken for a feature, and the land about it was kept out of the check. Both
passed. The part is bad: the land flatness is 1 um."""

import numpy as np
import pytest

from independent import cases as cs
from independent import scenes as sc

SEED = 788118083  # 033-map-land-debris


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return sc.coupon("1.0mm").save(tmp_path_factory.mktemp("design") / "coupon.toml")


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["substrate", "master"])
def test_debris_on_the_land_fails_the_part(polarity, design_file, tmp_path):
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_map(np.random.default_rng(SEED), f, "033-map-land-debris", "land-debris",
                         polarity=polarity).write(tmp_path)
    (d,) = case.part.defects
    code, res, text = sc.run_check_here(case, design_file, "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    assert code == 1 and res["verdict"] == "fail", res["reasons"]
    assert res["polarity"] == polarity
    found = res["land"]["defects"]
    assert found, res["land"]
    # named where it is: within its own size of the debris the generator put there
    assert min(np.hypot(g["x_mm"] - d.x, g["y_mm"] - d.y) for g in found) < 0.1, (found, d)
