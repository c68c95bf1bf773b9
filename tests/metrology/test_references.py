"""Issue 18 on analytic scans drawn here: every dimple against its own land under a plate
bow, tilt as a rotation, local defects named on caps and land, the accumulated pitch, and a
map smaller than a dimple (issue 19) refused in one line with bounded memory."""

import json
import math
import resource

import numpy as np
import pytest

from substrate import preset
from substrate.cli import main
from substrate.metrology.check import check_scan
from substrate.metrology.check.areal import check_map
from substrate.metrology.scan import AreaMap, Scan


def _truth_inside(res, R, h_um):
    for d in res.dimples:
        r, s = d.quantities["radius_mm"], d.quantities["sag_um"]
        assert abs(r.value - R) <= r.U and abs(s.value - h_um) <= s.U, (d.index, r, s)


@pytest.mark.parametrize("bow_um", [-5.0, 3.0])
def test_a_bowed_line_measures_each_dimple_against_its_own_land(kit, bow_um):
    """A parabolic bow of the plate (PV over the scan) added to a tilted noisy line: every
    sag within U of the truth, the bow reported as the plate's form."""
    x, z, c = kit.synth(n=5, noise_um=0.05, tilt_um_per_mm=6.0, tip_um=2.0, lead=0.3)
    mid, half = 0.5 * (x[0] + x[-1]), 0.5 * (x[-1] - x[0])
    z = z + bow_um * ((x - mid) / half) ** 2
    r = check_scan(Scan(x, z, "t", "bow"), preset("1.0mm"), tip_radius_um=2.0)
    assert r.verdict == "pass", r.reasons
    R, h = kit.cap70(1.0)
    _truth_inside(r, R, h * 1e3)
    assert r.plate_form["pv_um"] == pytest.approx(abs(bow_um), rel=0.1)
    assert r.dimples[0].quantities["sag_um"].budget["level"] > 0


def test_a_2_3mm_cap_on_its_apex_at_1_deg(kit):
    """Tilt as a rotation: form RMS <= 0.02 um and the apex offset the sections give <= 5
    um (with a shear levelling: 0.46 um and 61 um)."""
    R, h = kit.cap70(2.3)
    x, z, _ = kit.synth(2.3, 2.4, 3, noise_um=0.005, tilt_um_per_mm=math.tan(
        math.radians(1.0)) * 1e3, lead=0.4, step=0.5e-3)
    r = check_scan(Scan(x, z, "t", "tilted"), preset("2.3mm"))
    rms = [d.form_rms_um for d in r.dimples]
    assert len(rms) == 3 and max(rms) <= 0.02, rms
    # three dimples: the line's consensus offset is reported (two give none)
    assert all(d.apex_offset_um is not None and abs(d.apex_offset_um) <= 5.0
               for d in r.dimples), [d.apex_offset_um for d in r.dimples]
    for d in r.dimples:  # and each section's own: a nominal sphere cut e off its apex
        e = math.sqrt(max(R * R - d.section_radius_mm**2, 0.0))
        assert e <= 5e-3, e
    assert r.verdict == "pass", r.reasons


def test_a_uniform_scale_error_does_not_pass(kit):
    x, z, _ = kit.synth(n=9, noise_um=0.02)
    r = check_scan(Scan(x * 1.005, z, "t", "scaled"), preset("1.0mm"))
    assert r.verdict == "fail"
    assert r.pitch["pitch_mm"].verdict == "fail"
    assert all(q["pitch_um"].verdict == "fail" for q in r.pitch["pairs"])
    assert any("local pitch" in t for t in r.reasons)


def _map(kit, defects=(), bow_um=0.0):
    d = preset("1.0mm")
    p = d.pitch_mm
    sites = [(1.0 + i * p + (0.5 * p if j % 2 else 0), 1.0 + j * p * math.sqrt(3) / 2)
             for j in range(3) for i in range(3)]
    px = 0.004
    z = kit.areal_map(sites, nx=1000, ny=800, px=px, noise_um=0.01, tilt=(2.0, -1.0))
    X, Y = np.meshgrid(np.arange(1000) * px, np.arange(800) * px, indexing="ij")
    z = z + bow_um * (((X - 2.0) / 2.0) ** 2 + ((Y - 1.6) / 1.6) ** 2) / 2
    for x0, y0, hh, w in defects:
        rho = np.hypot(X - x0, Y - y0)
        z = z + np.where(rho < w / 2, hh * np.cos(np.pi * rho / w) ** 2, 0.0)
    return AreaMap(z, px, px, "t", "map", 0.0, 0.0), sites, d


def test_a_bump_on_an_apex_and_a_bump_on_the_land_fail_named(kit):
    m, sites, d = _map(kit, bow_um=2.0)
    r = check_map(m, d)
    assert r.verdict == "pass", r.reasons
    assert r.plate_form["pv_um"] > 1.0
    (sx, sy), q = sites[4], d.pitch_mm
    m, _, _ = _map(kit, [(sx, sy, 20.0, 0.1), (sx + q / 2, sy + q / (2 * math.sqrt(3)), 3.0,
                                               0.06)], bow_um=2.0)
    r = check_map(m, d)
    assert r.verdict == "fail"
    bad = [dd for dd in r.dimples if dd.verdict == "fail"]
    assert len(bad) == 1 and math.hypot(bad[0].x_mm - sx, bad[0].y_mm - sy) < 0.01
    text = " ".join(bad[0].reasons)
    assert text.startswith(("bump +19.", "bump +20.")) and "mm from the apex" in text
    land = r.land["defects"]
    assert len(land) == 1 and land[0]["kind"] == "bump" and land[0]["verdict"] == "fail"
    assert land[0]["height_um"] == pytest.approx(3.0, abs=0.2)
    assert any("on the land at" in t for t in r.reasons)


def test_a_map_smaller_than_a_dimple_ends_in_one_line(tmp_path, capsys):
    """An AFM-sized map (64 x 64 px of 0.1 um) against the 2.3 mm design: no whole dimple,
    exit 2 in one line; the land levelling's memory is bounded by the map, not by
    (dimple / map)^2 (the binary dilation asked for 436 GiB)."""
    import SurfaceTopography as st

    z = np.random.default_rng(1).normal(size=(64, 64)) * 1e-3
    p = tmp_path / "afm.x3p"
    st.Topography(z * 1e-6, (64e-7, 64e-7), unit="m").to_x3p(str(p))
    dp = preset("2.3mm").save(tmp_path / "d.toml")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code = main(["check", str(p), "--design", str(dp), "--json"])
    cap = capsys.readouterr()
    grown = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) * 1024
    assert code == 2 and json.loads(cap.out)["verdict"] == "none"
    assert cap.err.count("\n") == 1 and "no whole dimple" in cap.err
    assert grown < 200e6


@pytest.mark.parametrize("px_mm, code", [(0.15, 2), (0.05, 0)])
def test_a_map_too_coarse_for_a_dimple_is_refused_not_undecided(tmp_path, capsys, px_mm, code):
    """A coarse overview (frt-2.frt of SurfaceTopography's examples: 0.2 mm pixels) against
    the 1.0 mm design came back inconclusive, as if a finer map would settle a part it never
    imaged. A pixel over a fifth of the rim radius (under ten pixels across a dimple) is
    refused in one line, exit 2, as a line's step is; a map of the same caps at 50 um is
    judged. The caps are drawn here from R = (d/2)/sin 35 deg on the lattice's pitch."""
    import SurfaceTopography as st

    R = 0.5 / math.sin(math.radians(35))
    pitch, a = 1.05, 0.5
    n = int(round(6.3 / px_mm))
    xs = (np.arange(n) + 0.5) * px_mm
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    z = np.zeros_like(X)
    for i in range(-1, 8):
        for j in range(-1, 9):
            cx, cy = i * pitch + (j % 2) * pitch / 2, j * pitch * math.sqrt(3) / 2
            r2 = (X - cx) ** 2 + (Y - cy) ** 2
            cap = np.sqrt(np.clip(R * R - r2, 0, None)) - math.sqrt(R * R - a * a)
            z = np.where(r2 < a * a, -cap, z)
    d = preset("1.0mm")
    dp = d.save(tmp_path / "d.toml")
    p = tmp_path / "overview.x3p"
    st.Topography(z * 1e-3, (n * px_mm * 1e-3, n * px_mm * 1e-3), unit="m").to_x3p(str(p))
    got = main(["check", str(p), "--design", str(dp), "--origin", "0", "0"])
    err = capsys.readouterr().err
    if code == 2:
        assert got == 2 and err.count("\n") == 1, err
        assert "150 um is too coarse" in err and "1 mm across" in err
    else:
        assert got != 2 and "too coarse" not in err, err
