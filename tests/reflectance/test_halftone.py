"""Halftoning: the hexagonal dither's periods hold every level once and spread each level
evenly, the halftone keeps the local mean over a dither period, and echo reduction follows
Algorithm 1 (a literal transcription here), only clears samples and never raises the error
(counted here from the entry relation, not with the package's own model)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from substrate import preset
from substrate.reflectance import compose_film, read_reflectance, sample_grid
from substrate.reflectance.halftone import (
    dither_rank,
    echo_model,
    grey_chain,
    period_ids,
    reduce_echo_binary,
    reduce_echo_grey,
    thresholds,
)


@pytest.mark.parametrize("depth", [1, 3, 5])
def test_each_dither_period_holds_every_level_once(depth):
    d = preset("1.0mm").replace(size_mm=(120.0, 120.0))
    ax = d.lattice.axial
    rank, pid = dither_rank(ax, depth), period_ids(ax, depth)
    n = 3 ** depth
    groups = [np.sort(rank[pid == p]) for p in np.unique(pid)]
    whole = [g for g in groups if len(g) == n]
    assert len(whole) > 0.5 * len(ax) / n
    assert all(np.array_equal(g, np.arange(n)) for g in whole)
    assert max(len(g) for g in groups) == n


def test_dither_levels_are_dispersed():
    """The first third of the 27 levels lights every third dimple (a coset, sqrt(3) p apart),
    the first ninth a coset 3 p apart: no two early dots touch."""
    d = preset("1.0mm").replace(size_mm=(80.0, 80.0))
    c = d.lattice.centers
    rank = dither_rank(d.lattice.axial, 3)
    p = d.pitch_mm
    for top, gap in ((9, np.sqrt(3) * p), (3, 3 * p), (1, 3 * np.sqrt(3) * p)):
        pts = c[rank < top]
        dist, _ = cKDTree(pts).query(pts, k=2)
        assert dist[:, 1].min() == pytest.approx(gap, rel=1e-9), top
    t = thresholds(d.lattice.axial, "hex27")
    assert sorted(set(np.round(t * 54).astype(int))) == list(range(1, 54, 2))
    assert set(thresholds(d.lattice.axial, "threshold")) == {0.5}


def _targets_here(fs):
    """Each dimple's reflectance at each cap sample's primary direction, computed here."""
    g = fs.grid
    l = g.primary.reshape(-1, 3)[g.inside.ravel()]
    u, v = l[:, 0], l[:, 1]
    b = np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=1)
    return np.clip(fs.coefficients @ b.T, 0, 1)  # (M, C)


def test_halftone_keeps_the_local_mean_over_a_dither_period(gen, relief_ptm):
    d = gen.small(size_mm=(40.0, 34.0))
    rmap = read_reflectance(relief_ptm[0])
    fs = compose_film(d, rmap, halftone="hex27", echo_iterations=0)
    cap = fs.model.cap
    ht = fs.values[:, cap] >= 128
    tgt = _targets_here(fs)
    pid = period_ids(d.lattice.axial, 3)
    checked = 0
    for p in np.unique(pid):
        m = pid == p
        if m.sum() != 27 or fs.coverage[m].min() < 0.999:
            continue
        mean_ht, mean_t = ht[m].mean(axis=0), tgt[m].mean(axis=0)
        spread = tgt[m].max(axis=0) - tgt[m].min(axis=0)
        assert np.all(np.abs(mean_ht - mean_t) <= spread + 1 / 54 + 1e-12)
        checked += 1
    assert checked >= 10
    # a uniform grey: every whole period holds round(27 g) clear dimples
    for g in (0.1, 0.37, 0.52, 0.81):  # off the thresholds (r + 1/2) / 27
        c = np.zeros((rmap.height, rmap.width, 6))
        c[..., 5] = g
        flat = compose_film(d, type(rmap)(coefficients=c), halftone="hex27", echo_iterations=0)
        on = flat.values[:, cap] >= 128
        assert np.all(on.all(axis=1) | ~on.any(axis=1))  # one threshold for all of a dimple
        clear = on.mean(axis=1)
        for p in np.unique(pid):
            m = (pid == p) & (flat.coverage > 0.999)
            if m.sum() == 27:
                assert clear[m].mean() == pytest.approx(np.ceil(27 * g - 0.5) / 27, abs=1e-12)
                assert abs(clear[m].mean() - g) <= 1 / 54 + 1e-12


def _observed_here(t, grid):
    """obs_d = t_d * t_entry(d) for every cap direction of films t (M, J), from the grid's
    entry index (the light enters there and leaves through d)."""
    cap = np.flatnonzero(grid.inside.ravel())
    e = grid.entry_index.ravel()[cap]
    enter = np.where(e >= 0, t[:, np.maximum(e, 0)], 1.0)
    return t[:, cap] * enter


def _literal_algorithm_1(h, grid, echoes, iterations):
    """The seed's Algorithm 1 for one dimple, transcribed: for each opaque direction whose
    echo is transparent, flip it if the error against the standard halftone drops."""
    cap = [int(k) for k in np.flatnonzero(grid.inside.ravel())]
    entry = grid.entry_index.ravel()
    t = [float(x) for x in h]

    def obs(d):
        e = entry[d]
        return t[d] * (t[e] if e >= 0 else 1.0)

    def err(k):
        return sum(abs(h[d] - obs(d)) for d in [k] + echoes[k])

    for _ in range(iterations):
        for k in cap:
            if t[k] == 0 and any(t[d] == 1 for d in echoes[k]):
                opaque = err(k)
                t[k] = 1.0
                if not err(k) < opaque:
                    t[k] = 0.0
    return np.array(t)


def test_echo_reduction_is_algorithm_1(gen, phong_ptm):
    d = gen.small()
    rmap = read_reflectance(phong_ptm[0])
    fs = compose_film(d, rmap, halftone="hex27", echo_iterations=0)
    done = compose_film(d, rmap, halftone="hex27", echo_iterations=3)
    grid = fs.grid
    first = (fs.values >= 128).astype(float)
    differs = (done.values != fs.values).any(axis=1)
    sel = np.r_[np.flatnonzero(differs)[:8], np.flatnonzero(~differs)[::9][:8]]
    assert differs.sum() >= 2
    cap = np.flatnonzero(grid.inside.ravel())
    entry = grid.entry_index.ravel()
    echoes = {int(k): [int(x) for x in cap if entry[x] == k and x != k]
              for k in range(grid.flat)}
    model = echo_model(grid)
    got, _ = reduce_echo_binary(first[sel].T.astype(bool), first[sel].T.astype(bool), model, 3)
    for i, m in enumerate(sel):
        want = _literal_algorithm_1(first[m], grid, echoes, 3)
        assert np.array_equal(got[:, i].astype(float), want), m
        assert np.array_equal(want >= 0.5, done.values[m] >= 128)


@pytest.mark.parametrize("halftone", ["hex27", "threshold", "hex3"])
def test_echo_reduction_never_raises_the_error(gen, phong_ptm, halftone):
    d = gen.small()
    rmap = read_reflectance(phong_ptm[0])
    a = compose_film(d, rmap, halftone=halftone, echo_iterations=0)
    cap = a.model.cap
    h = (a.values >= 128).astype(float)
    errs = []
    for k in (1, 2, 6):
        b = compose_film(d, rmap, halftone=halftone, echo_iterations=k)
        t = (b.values >= 128).astype(float)
        assert np.all(t >= h)  # samples only ever turn clear
        errs.append(np.abs(_observed_here(t, a.grid) - h[:, cap]).sum(axis=1))
    e0 = np.abs(_observed_here(h, a.grid) - h[:, cap]).sum(axis=1)
    assert np.all(errs[0] <= e0) and np.all(errs[1] <= errs[0]) and np.all(errs[2] <= errs[1])
    assert errs[2].sum() < e0.sum()  # and it does something


def test_echo_reduction_on_random_films(gen):
    """Random first-stage films (no structure to help): the error, counted here, never rises."""
    grid = sample_grid(preset("1.0mm"), 24)
    model = echo_model(grid)
    rng = np.random.default_rng(11)
    for p in (0.2, 0.5, 0.8):
        h = rng.random((grid.flat, 300)) < p
        h[~model.inside] = model.land[~model.inside, None] > 0
        before = np.abs(_observed_here(h.T.astype(float), grid) - h.T[:, model.cap]).sum(axis=1)
        t, flips = reduce_echo_binary(h.copy(), h, model, 5)
        after = np.abs(_observed_here(t.T.astype(float), grid) - h.T[:, model.cap]).sum(axis=1)
        assert np.all(after <= before) and after.sum() < before.sum() and flips[0] > 0


def test_grey_echo_reduction_never_raises_the_error(gen, phong_ptm):
    d = gen.small()
    fs = compose_film(d, read_reflectance(phong_ptm[0]), halftone="grayscale",
                      echo_iterations=0)
    model = fs.model
    ideal = np.zeros((fs.grid.flat, len(fs.values)))
    ideal[model.cap] = _targets_here(fs).T
    t0 = ideal.copy()
    t0[~model.inside] = model.land[~model.inside, None]

    def sq(t):
        return ((_observed_here(t.T, fs.grid) - ideal.T[:, model.cap]) ** 2).sum(axis=1)

    t, hist = reduce_echo_grey(t0.copy(), ideal, model, 4)
    assert all(b <= a + 1e-12 for a, b in zip(hist, hist[1:], strict=False))
    assert np.all(sq(t) <= sq(t0) + 1e-12) and sq(t).sum() < 0.1 * sq(t0).sum()
    chain = grey_chain(ideal, model)
    assert np.all((chain >= 0) & (chain <= 1))
