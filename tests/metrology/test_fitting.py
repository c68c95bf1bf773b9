"""The check's numerics on plain arrays: exact shapes written here, with outliers added."""

import math

import numpy as np
import pytest

from substrate.metrology.check.fitting import (
    candidates,
    circle_fit,
    kasa,
    level_line,
    line_offset_model,
    on_apex_run_width,
    robust_line,
    runs,
)

R, X0, ZC = 0.8, 1.3, 0.7  # a lower arc z = zc - sqrt(R^2 - (x - x0)^2), mm


def arc(x):
    return ZC - np.sqrt(R * R - (x - X0) ** 2)


def test_runs_are_inclusive_index_ranges():
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], bool)
    assert runs(mask) == [(1, 2), (5, 5), (7, 9)]
    assert runs(np.zeros(4, bool)) == []


def test_circle_fits_recover_the_arc_despite_outliers():
    x = np.linspace(X0 - 0.4, X0 + 0.4, 801)
    z = arc(x)
    z[[100, 400, 650]] += [0.01, -0.02, 0.015]  # debris and dropouts
    x0, zc, r = kasa(x, z)
    assert (x0, zc, r) == pytest.approx((X0, ZC, R), abs=2e-4)
    f = circle_fit(x, z, (x0, zc, r))
    assert (f.x0, f.zc, f.R) == pytest.approx((X0, ZC, R), abs=1e-9)
    assert np.flatnonzero(~f.inl).tolist() == [100, 400, 650]
    assert np.max(np.abs(f.res[f.inl])) < 1e-9
    assert kasa(x[:2], z[:2]) is None


@pytest.mark.slow
def test_circle_fit_covariance_matches_the_scatter_of_repeated_fits():
    """The fit's covariance against the spread of 300 fits of noisy copies (white noise)."""
    x = np.linspace(X0 - 0.4, X0 + 0.4, 401)
    rng = np.random.default_rng(5)
    fits = [circle_fit(x, arc(x) + 2e-4 * rng.standard_normal(len(x)), (X0, ZC, R))
            for _ in range(300)]
    got = np.array([(f.x0, f.zc, f.R) for f in fits])
    sd = got.std(axis=0)
    claimed = np.sqrt(np.mean([np.diag(f.cov) for f in fits], axis=0))
    assert claimed == pytest.approx(sd, rel=0.2)
    # R and the centre height move together: the sag they give is known far better
    sag = got[:, 2] - got[:, 1]
    assert sag.std() < 0.3 * sd[2]


def test_circle_fit_lateral_sensitivity_is_the_change_a_stretched_x_makes():
    x = np.linspace(X0 - 0.4, X0 + 0.4, 801)
    lam = 1e-3
    stretched = X0 + (x - X0) * (1 + lam)  # the part's true positions of the samples
    f0 = circle_fit(x, arc(x), (X0, ZC, R))
    f1 = circle_fit(x, arc(stretched), (X0, ZC, R))
    change = np.array([f1.x0 - f0.x0, f1.zc - f0.zc, f1.R - f0.R])
    assert change == pytest.approx(f0.d_lateral * lam, rel=0.02, abs=1e-9)


def test_robust_line_and_levelling_ignore_debris():
    x = np.linspace(0, 10, 501)
    z = 0.003 * x - 0.02
    z[200:205] += 0.005
    m, b, inl = robust_line(x, z, (0.0, 0.0))
    assert (m, b) == pytest.approx((0.003, -0.02), abs=1e-12)
    assert (~inl).sum() == 5
    land = np.ones(len(x), bool)
    assert level_line(x, z, land, (0.0, 0.0))[3] == "land"
    land[20:] = False  # too little land to give the tilt
    m, b, _, method = level_line(x, z, land, (0.001, 0.0))
    assert method == "land offset, envelope tilt" and m == 0.001
    assert level_line(x, z, np.zeros(len(x), bool), (0.001, 0.5))[::3] == (0.001, "envelope")


def test_candidates_tell_dimples_from_spikes_and_wide_features():
    sag, radius = 0.1, 0.5
    width = on_apex_run_width(radius, sag)
    x = np.linspace(0, 10, 10001)
    r = np.zeros_like(x)
    for lo, w in ((1.0, width), (4.0, 0.1 * width), (7.0, 2 * width)):
        r[(x >= lo) & (x <= lo + w)] = -0.5 * sag
    assert [c.kind for c in candidates(x, r, sag, width)] == ["dimple", "spike", "wide"]


def test_line_offset_model_fits_a_line_crossing_the_row():
    s = np.linspace(-3, 3, 7)
    e = 0.02 + 0.004 * s  # the scan line's distance from the apexes, mm
    fitted = line_offset_model(s, e * e, dtol=1e-6)
    assert fitted == pytest.approx(np.abs(e), abs=1e-7)
    assert math.isclose(on_apex_run_width(radius=1.0, sag=0.0), 0.0)


def test_theil_sen_is_scipys_theilslopes():
    """The envelope's Theil-Sen line, written out to keep scipy.stats (1.3 s to import) out
    of a check, against scipy's own on data with outliers and repeated x."""
    from scipy.stats import theilslopes

    from substrate.metrology.check.fitting import theil_sen

    rng = np.random.default_rng(3)
    for n in (3, 4, 7, 48, 285):
        x = np.round(rng.uniform(0, 50, n), 1 if n > 10 else 3)
        y = 0.01 * x + rng.normal(0, 1e-3, n)
        y[: max(1, n // 5)] -= 0.3  # windows inside dimples
        want = theilslopes(y, x)
        got = theil_sen(x, y)
        assert np.allclose(got, (want[0], want[1]), rtol=0, atol=1e-12), (n, got, want)


def test_grow_one_is_a_3x3_binary_dilation():
    """The map edge's one-pixel growth, written with shifted ORs, against scipy's."""
    from scipy import ndimage

    from substrate.metrology.check.areal_dimple import _grow_one

    rng = np.random.default_rng(5)
    for shape in [(1, 1), (1, 7), (6, 1), (9, 8), (120, 77)]:
        m = rng.random(shape) < 0.07
        want = ndimage.binary_dilation(m, structure=np.ones((3, 3), bool))
        assert np.array_equal(_grow_one(m), want), shape


def test_plate_form_on_a_grid_is_the_form_at_each_point():
    """A column by a row (the windows' grid) against the form at every point of it."""
    from substrate.metrology.check.reference import PlateForm

    rng = np.random.default_rng(6)
    for deg in (1, 2, 3):
        f = PlateForm(rng.normal(size=(deg + 1) * (deg + 2) // 2), deg, (1.0, -2.0), 3.0,
                      0.0, 0.0, 0)
        x, y = rng.uniform(-5, 5, (13, 1)), rng.uniform(-5, 5, (1, 11))
        X, Y = np.broadcast_arrays(x, y)
        u, v = (X - 1.0) / 3.0, (Y + 2.0) / 3.0
        want = sum(c * u ** (d - j) * v ** j for c, (d, j) in zip(
            f.coef, [(d, j) for d in range(deg + 1) for j in range(d + 1)], strict=True))
        assert np.allclose(f(x, y), want, rtol=0, atol=1e-12)
