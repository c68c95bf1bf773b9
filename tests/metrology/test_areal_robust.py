"""Areal maps as other people's instruments and parts give them: unmeasured bands and
blocks across dimples, maps running over the plate edge onto the stage (or unmeasured
there), a field clipped by a keep-out. Caps drawn by ``kit.areal_map`` at the design's
lattice sites (``Design.lattice``: none in the keep-out). None of these may fail a good
part; a dimple whose centre was not measured is undecided, never judged on a sliver."""

import math

import numpy as np
import pytest

from substrate import preset
from substrate.metrology.check.areal import check_map
from substrate.metrology.scan import AreaMap

PX, N = 0.008, 900


def _map(kit, design, x0, y0, *, edit=None, seed=0):
    c = design.lattice.centers
    lo, hi = np.array([x0, y0]) - 1, np.array([x0, y0]) + N * PX + 1
    sites = c[np.all((c > lo) & (c < hi), axis=1)]
    z = kit.areal_map(sites, d_mm=1.0, x0=x0, y0=y0, nx=N, ny=N, px=PX, tilt=(2.0, 1.0),
                      noise_um=0.03, na=0.5, seed=seed)
    if edit is not None:
        edit(z)
    return AreaMap(z, PX, PX, "test", "generated", x0, y0), sites


def _truth_ok(r, sites, R):
    """Every judged dimple: at a drawn site, its R right; nothing fails."""
    for d in r.dimples:
        assert d.verdict != "fail", (d.x_mm, d.y_mm, d.reasons)
        if d.quantities:
            assert np.min(np.hypot(*(sites - (d.x_mm, d.y_mm)).T)) < 0.003
            assert d.quantities["radius_mm"].value == pytest.approx(R, rel=2e-3)


@pytest.mark.slow
def test_an_unmeasured_band_through_a_row_of_dimples(kit):
    def band(z):
        z[:, 400:420] = np.nan  # 160 um of rows lost, across the dimples of one row
    m, sites = _map(kit, preset("1.0mm"), 21.4, 21.4, edit=band)
    r = check_map(m, preset("1.0mm"))
    assert r.verdict == "pass", r.reasons
    R, _ = kit.cap70(1.0)
    _truth_ok(r, sites, R)
    cut = [d for d in r.dimples if d.aperture_fraction is not None
           and abs(d.y_mm - (21.4 + 410 * PX)) < 0.45]
    assert cut and all(d.aperture_fraction < 0.75 for d in cut)  # fitted on what was seen
    centres = [(round(d.x_mm, 2), round(d.y_mm, 2)) for d in r.dimples]
    assert len(centres) == len(set(centres))  # no dimple counted twice (its two pieces)


@pytest.mark.parametrize("block", [(slice(300, 600), slice(200, 700)),
                                   (slice(0, 450), slice(0, 450))], ids=["block", "quadrant"])
def test_a_dimple_whose_centre_is_unmeasured_is_undecided_not_failed(kit, block):
    def hole(z):
        z[block] = np.nan
    m, sites = _map(kit, preset("1.0mm"), 21.4, 21.4, edit=hole)
    r = check_map(m, preset("1.0mm"))
    assert r.verdict in ("pass", "inconclusive")
    R, _ = kit.cap70(1.0)
    _truth_ok(r, sites, R)
    for d in r.dimples:
        if d.verdict == "inconclusive" and not d.quantities:
            assert d.settle == "a map that measures this dimple"
    assert not [d for d in r.dimples if d.missing]  # unmeasured sites are not missing


@pytest.mark.parametrize("beyond", ["stage", "unmeasured"])
def test_a_map_over_the_plate_edge(kit, beyond):
    """The first 0.96 mm of the map lie off the plate: the stage 2 mm below, or NaN."""
    def edge(z):
        z[:120, :] = -2000.0 if beyond == "stage" else np.nan
    m, sites = _map(kit, preset("1.0mm"), -0.96, 20.0, edit=edge)
    r = check_map(m, preset("1.0mm"))
    assert r.verdict == "pass", r.reasons
    R, _ = kit.cap70(1.0)
    _truth_ok(r, sites, R)
    assert r.leveling["tilt_um_per_mm"] == pytest.approx([2.0, 1.0], abs=0.01)
    if beyond == "stage":
        assert any("deeper than any dimple" in s["reason"] for s in r.skipped)


@pytest.mark.slow
def test_a_round_plate_edge_and_a_keep_out(kit):
    d = preset("1.0mm").replace(
        outline={"shape": "round", "diameter_mm": 40},
        keep_outs=({"shape": "circle", "center_mm": [20, 20], "diameter_mm": 6},))
    R, _ = kit.cap70(1.0)

    def off_plate(z):
        X, Y = np.meshgrid(19.0 + np.arange(N) * PX, 0.5 + np.arange(N) * PX, indexing="ij")
        z[np.hypot(X - 20, Y - 20) > 20] = -1500.0
    m, sites = _map(kit, d, 19.0, 0.5, edit=off_plate)
    r = check_map(m, d)
    assert r.verdict == "pass", r.reasons
    _truth_ok(r, sites, R)
    # over the keep-out: a lattice hole, not missing dimples
    m, sites = _map(kit, d, 14.0, 14.0)
    r = check_map(m, d)
    assert r.verdict == "pass", r.reasons
    assert not [x for x in r.dimples if x.missing]
    _truth_ok(r, sites, R)
    assert len([x for x in r.dimples if x.quantities]) >= 20
    hole = [x for x in r.dimples if math.hypot(x.x_mm - 20, x.y_mm - 20) < 3.0]
    assert not hole


def test_a_masters_file_frame_map_is_drawn_in_part_coordinates(kit):
    """A map taken in a master's mirrored file frame (``map_frame="master"``: part x = W - x)
    is the same part as its part-frame twin: the same dimples, and the report's levelled map
    and plate-form map drawn in part coordinates, not left running backwards under
    part-coordinate axes. The plate carries a twist (x y, 4 um PV), whose picture changes
    sign when mirrored, so a map left unmirrored shows."""
    d = preset("1.0mm")
    x0, y0, n = 21.4, 21.4, 498  # whole coarse blocks (3 px) from either end
    m, _ = _map(kit, d, x0, y0)
    z = m.z_um[:n, :n].copy()
    xs = (np.arange(n) * PX - n * PX / 2) / (n * PX / 2)
    z += 2.0 * xs[:, None] * xs[None, :]  # a twist: mirrored in x, it changes sign
    part = check_map(AreaMap(z, PX, PX, "part", "generated", x0, y0), d)
    W = float(d.size_mm[0])
    xm = W - x0 - (n - 1) * PX  # the mirrored file's first column is the part's last
    mast = check_map(AreaMap(z[::-1].copy(), PX, PX, "master", "generated", xm, y0), d,
                     map_frame="master")
    assert part.verdict == mast.verdict
    got = sorted((round(q.x_mm, 3), round(q.y_mm, 3)) for q in mast.dimples)
    assert got == sorted((round(q.x_mm, 3), round(q.y_mm, 3)) for q in part.dimples)
    assert mast._overview[1] == pytest.approx(part._overview[1], abs=1e-9)
    np.testing.assert_allclose(mast._overview[0], part._overview[0], atol=1e-6,
                               equal_nan=True)
    fm, fp = mast._form_map, part._form_map
    assert np.nanmax(np.abs(fp)) > 1.5  # the twist is there to be seen
    np.testing.assert_allclose(fm, fp, atol=0.02 * np.nanmax(np.abs(fp)))
