"""A good line over a master's convex caps (the generator's line 036 of
``bench/bench_verdicts.py --n 60 --polarity master``: stylus tip 12.5 um, a 0.4 mm lead-in,
five 50 um spikes) was failed, every cap reading R 2.8 % small. Two spikes in the lead-in
bent the plain least-squares start of the plate-form fit by more than the land's 5 nm noise
over most of the land; its 4-sigma clipping then kept 18 of 455 land points and the form ran
wild between them (the first cap read 30 um deep). The form fit now starts from a Huber
estimate. Those two spikes were also 0.54 % of the 369 land points judged, over the 0.5 %
bound: the bound now always allows 2 points."""

import numpy as np

from independent import cases as cs
from independent import scenes as sc
from substrate.metrology.check.reference import fit_form


def test_a_good_master_line_passes(tmp_path):
    design = sc.coupon("1.0mm").save(tmp_path / "coupon.toml")
    f = sc.facts(sc.coupon("1.0mm"))
    case = cs.random_line(np.random.default_rng(491667735), f, "036-line-good", None,
                          polarity="master").write(tmp_path)
    code, res, text = sc.run_check_here(case, design, "--lateral-u-pct", "0.01")
    assert res is not None, text[-400:]
    assert res["polarity"] == "master"
    assert code == 0 and res["verdict"] == "pass", res["reasons"][:2]
    cov = sc.coverage(case, res, f)  # value +- U holds the generator's truth
    assert len(cov["radius"]) >= 4 and all(cov["radius"]) and all(cov["sag"]), cov


def test_form_fit_keeps_the_land_beside_tall_spikes():
    """A bowed land (2 um quadratic over 5 mm, 5 nm noise) sampled densely at one end and in
    short stretches elsewhere, two 50 um spikes in the dense stretch: the form through it
    holds the bow everywhere, not only where a handful of points were kept."""
    rng = np.random.default_rng(7)
    x = np.concatenate([np.arange(0, 0.38, 1e-3)]
                       + [np.arange(a, a + 0.015, 1e-3) for a in (1.42, 2.47, 3.52, 4.57)])
    bow = 2e-3 * ((x - 2.5) / 2.5) ** 2  # mm
    z = bow + rng.normal(0, 5e-6, x.size)
    z[[120, 355]] += 0.050
    form = fit_form(x, z, 2)
    assert form.points >= x.size - 4
    xs = np.linspace(0, 4.6, 200)
    err = np.abs(form(xs) - 2e-3 * ((xs - 2.5) / 2.5) ** 2)
    assert err.max() < 0.02e-3, err.max() * 1e3
