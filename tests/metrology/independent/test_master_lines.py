"""A known defect, open: a good line over a master's convex caps (the generator's line 036 of
``bench/bench_verdicts.py --n 60 --polarity master``, stylus tip 12.5 um) is failed, every
dimple reading R 2.8 % small. It fails with no spikes and no tilt too. The first candidate
pass traces the caps right (R + r = 0.8842 mm); the pass on the levelled profile reads the
first cap only 30 um deep, as if the land line were lifted there. 29 other master lines of
that run are right. Marked xfail until mended, so the suite shows it."""

import numpy as np
import pytest

from independent import cases as cs
from independent import scenes as sc


@pytest.mark.xfail(reason="open defect: a master line with a 12.5 um tip, a 0.4 mm lead-in "
                   "and flat land is failed (R -2.8 %)", strict=False)
def test_a_good_master_line_passes(tmp_path):
    design = sc.coupon("1.0mm").save(tmp_path / "coupon.toml")
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_line(np.random.default_rng(491667735), f, "036-line-good", None,
                          polarity="master").write(tmp_path)
    code, res, text = sc.run_check_here(case, design, "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    assert res["polarity"] == "master"
    assert code == 0 and res["verdict"] == "pass", res["reasons"][:2]
