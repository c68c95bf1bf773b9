"""A dimple displaced 10-15 um off its site, among six good ones (map 029 of
``bench/bench_verdicts.py --n 60``, seed 18). The lattice registered on all seven dimples took
up part of its offset and, through its scatter, inflated every dimple's position
uncertainty: once that uncertainty became a coverage circle (U = 2.49 u), the displaced
dimple was merely not proven in tolerance (10.4 +- 5.8 um against 5 um) and the others too.
Each dimple is now judged against the lattice registered on the others, and one proven off
its site is no reference for the rest."""

import numpy as np
import pytest

from independent import cases as cs
from independent import scenes as sc


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return sc.coupon("1.0mm").save(tmp_path_factory.mktemp("design") / "coupon.toml")


@pytest.mark.slow
def test_the_displaced_dimple_fails_and_the_others_pass(design_file, tmp_path):
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_map(np.random.default_rng(1001216507), f, "029-map-displaced",
                         "displaced").write(tmp_path)
    code, res, text = sc.run_check_here(case, design_file, "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    right, why = sc.judge(case, code, res)
    assert right, why
    pos = [d["position_um"] for d in res["dimples"]]
    bad = [p for p in pos if p["verdict"] == "fail"]
    assert len(bad) == 1 and 10 - bad[0]["U"] <= bad[0]["value"] <= 15 + bad[0]["U"]
    assert all(p["verdict"] == "pass" for p in pos if p is not bad[0]), pos
