"""A map's dimple position is the distance of its centre from its site: the length of a 2-D
error. With U = 2 u it held the truth for 91 % of the good maps' dimples of
``bench/bench_verdicts.py`` (a centre at its site lies beyond 2 u of it e^-2 = 13.5 % of the
time). Here centres are drawn about their sites with a known Gaussian error in x and y, and
the registration's U must cover the true distance (zero) about 95 % of the time."""

import math

import numpy as np
import pytest
from scipy import stats

from substrate import preset
from substrate.metrology.check.areal import _register
from substrate.metrology.check.decision import K_PLANE, K
from substrate.metrology.check.result import DimpleResult


def test_the_plane_coverage_factor_is_chi_squared_of_two_degrees():
    p = stats.norm.cdf(K) - stats.norm.cdf(-K)  # what k = 2 covers on one coordinate
    assert math.isclose(K_PLANE, math.sqrt(stats.chi2.ppf(p, 2)), rel_tol=1e-9)


@pytest.mark.slow
def test_a_maps_position_u_covers_centres_drawn_about_their_sites():
    d = preset("1.0mm")
    sites = d.lattice.centers
    pick = sites[np.hypot(*(sites - sites.mean(0)).T) < 3.0]  # a map's worth: ~30 dimples
    rng = np.random.default_rng(7)
    sigma_mm = 0.6e-3  # 0.6 um per coordinate, as a 4-6 um pixel map's centre fits
    held = total = 0
    for _ in range(100):
        centres = pick + rng.normal(0.0, sigma_mm, pick.shape)
        ds = [DimpleResult(index=i, x_mm=float(x), y_mm=float(y))
              for i, (x, y) in enumerate(centres)]
        u_c = np.full(pick.shape, sigma_mm)
        _register(ds, centres, u_c, d, d.tolerances, 0.0)
        for q in (x.quantities["position_um"] for x in ds):
            held += q.value <= q.U  # the true distance is 0
            total += 1
    frac = held / total
    # about the 95.45 % k = 2 gives one coordinate (U = 2 u held 89 % of these)
    assert 0.94 <= frac <= 0.995, frac
