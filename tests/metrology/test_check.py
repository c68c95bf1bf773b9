"""`substrate check` on synthetic scans from an independent generator written here (circle
arcs from R and centre, the analytic trace of a ball-tipped stylus), on scans sampled from a
built design's surface in both polarities, and through the command line."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from substrate import Design, preset
from substrate.cli import main
from substrate.metrology.check import check_scan, write_report
from substrate.metrology.scan import Scan, read_scan
from substrate.pipeline import BuildContext, BuildOptions, write_manifest
from substrate.pipeline.stages import stage_centers, stage_profiles

DATA = Path(__file__).parents[1] / "data" / "scan-samples"


def design1(**kw):
    return preset("1.0mm").replace(**kw) if kw else preset("1.0mm")


def run(scan_path, design_path, *args, capsys):
    code = main(["check", str(scan_path), "--design", str(design_path), "--json", *args])
    out = capsys.readouterr().out
    return code, json.loads(out)


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return preset("1.0mm").save(tmp_path_factory.mktemp("d") / "design.toml")


def assert_truth(result, R, h_um, *, r_tol=0.003, sag_tol_um=0.5):
    """Every dimple's radius and sag near the truth, and the truth inside value +- U."""
    dimples = (
        result["dimples"] if isinstance(result, dict) else [d.to_json() for d in result.dimples]
    )
    assert dimples
    for d in dimples:
        r, s = d["radius_mm"], d["sag_um"]
        assert r["value"] == pytest.approx(R, rel=r_tol), d
        assert s["value"] == pytest.approx(h_um, abs=sag_tol_um), d
        assert abs(r["value"] - R) <= r["U"] and abs(s["value"] - h_um) <= s["U"], d


# -- acceptance: perturbations one at a time, then all together -----------------------------
PERTURB = {
    "clean": dict(),
    "tilt+offset": dict(tilt_um_per_mm=12.0, offset_um=-35.0),
    "noise": dict(noise_um=0.1),
    "tip 2.5 um": dict(tip_um=2.5),
    "tip 12.5 um": dict(tip_um=12.5),
    "lateral shift": dict(x_start=17.3),
    "off apex": dict(e=0.06),
    "all": dict(
        tilt_um_per_mm=-8.0, offset_um=12.0, noise_um=0.05, tip_um=5.0, x_start=3.1, e=0.045
    ),
}


@pytest.mark.parametrize("polarity", ["substrate", "master"])
@pytest.mark.parametrize("case", list(PERTURB))
def test_synthetic_scans_pass_with_the_true_shape(
    kit, case, polarity, tmp_path, capsys, design_file
):
    kw = PERTURB[case]
    x, z, centres = kit.synth(polarity=polarity, **kw)
    p = kit.write_kla(tmp_path / "scan.txt", x, z)
    extra = ["--tip-radius-um", str(kw["tip_um"])] if kw.get("tip_um") else []
    code, res = run(p, design_file, *extra, capsys=capsys)
    # 60 um off the apexes (beyond the 20 um apex tolerance) a nominal part cannot be told
    # from undersized dimples on the apex: inconclusive, never failed
    expect = ("inconclusive", 3) if case == "off apex" else ("pass", 0)
    assert (res["verdict"], code) == expect, res["reasons"]
    assert res["polarity"] == polarity
    R, h = kit.cap70(1.0)
    assert_truth(res, R, h * 1e3, sag_tol_um=2.0 if kw.get("e", 0) > 0.02 else 0.5)
    xs = [d["x_mm"] for d in res["dimples"]]
    assert xs == pytest.approx(list(centres), abs=2e-4)  # positions in the scan's own frame
    assert res["pitch"]["pitch_mm"]["value"] == pytest.approx(1.05, abs=1e-3)
    for d in res["dimples"]:
        lo, hi = d["apex_offset_range_um"]
        assert lo <= kw.get("e", 0.0) * 1e3 <= hi, d  # the true offset is in the range used
        if case == "off apex":
            assert "crossing line" in d["settle"]
    if "tilt_um_per_mm" in kw:
        assert res["leveling"]["tilt_um_per_mm"] == pytest.approx(kw["tilt_um_per_mm"], abs=0.01)
        assert res["leveling"]["offset_um"] == pytest.approx(kw["offset_um"], abs=0.1)
        assert res["leveling"]["method"] == "land"


def test_larger_preset_and_dektak_file_with_its_stylus(kit, tmp_path, capsys):
    d = preset("2.3mm")
    dp = d.save(tmp_path / "d.toml")
    x, z, _ = kit.synth(2.3, 2.4, n=3, step=0.25e-3, tip_um=5.0, tilt_um_per_mm=3.0, noise_um=0.02)
    p = kit.write_dektak(tmp_path / "scan.csv", x, z, tip_um=5.0)
    code, res = run(p, dp, capsys=capsys)
    assert code == 0, res["reasons"]
    assert res["scan"]["format"] == "dektak-csv" and res["scan"]["tip_radius_um"] == 5.0
    assert res["scan"]["tip_radius_source"] == "file"
    R, h = kit.cap70(2.3)
    assert_truth(res, R, h * 1e3)


def test_uncorrected_tip_biases_the_radius(kit, design_file, tmp_path, capsys):
    """Leaving out the tip radius must show: a 12.5 um tip makes R 1.4 % small on a substrate."""
    x, z, _ = kit.synth(tip_um=12.5)
    p = kit.write_kla(tmp_path / "scan.txt", x, z)
    code, res = run(p, design_file, capsys=capsys)
    assert code == 1
    R = kit.cap70(1.0)[0]
    assert all(
        d["section_radius_mm"] == pytest.approx(R - 12.5e-3, abs=2e-4) for d in res["dimples"]
    )
    assert all(d["radius_dev_pct"] < -1 for d in res["dimples"])
    assert all(d["radius_mm"]["verdict"] == "fail" for d in res["dimples"])


# -- failures must be found and named ------------------------------------------------------
@pytest.mark.parametrize("variant", ["same rim, flatter sphere", "same sphere, smaller rim"])
def test_five_percent_shallow_dimple_fails_and_is_named(
    kit, variant, design_file, tmp_path, capsys
):
    R, h = kit.cap70(1.0)
    hs = 0.95 * h
    radii, rims = [R] * 5, [0.5] * 5
    if variant.startswith("same rim"):
        radii[2] = (0.25 + hs * hs) / (2 * hs)
    else:
        rims[2] = math.sqrt(2 * R * hs - hs * hs)
    x, z, centres = kit.synth(radii=radii, rims=rims, noise_um=0.05, tilt_um_per_mm=2.0)
    p = kit.write_semicolon(tmp_path / "scan.csv", x, z)
    code, res = run(p, design_file, capsys=capsys)
    assert code == 1 and res["verdict"] == "fail"
    bad = [d for d in res["dimples"] if d["verdict"] == "fail"]
    assert [d["index"] for d in bad] == [2]
    assert bad[0]["x_mm"] == pytest.approx(centres[2], abs=1e-3)
    assert any("sag" in r for r in bad[0]["reasons"])
    assert bad[0]["sag_um"]["verdict"] == "fail"
    assert bad[0]["sag_um"]["value"] == pytest.approx(hs * 1e3, abs=0.5)
    assert "#2" in " ".join(res["reasons"])
    good = [d for d in res["dimples"] if d["verdict"] == "pass"]
    assert len(good) == 4


def test_pitch_error_and_missing_dimple(kit, design_file, tmp_path, capsys):
    """A displaced dimple fails on its own position error; its neighbours do not."""
    x, z, centres = kit.synth(n=6, shifts=[0, 0, 0, 0.008, 0, 0])
    code, res = run(kit.write_kla(tmp_path / "a.txt", x, z), design_file, capsys=capsys)
    assert code == 1
    fails = {d["index"] for d in res["dimples"] if d["verdict"] == "fail"}
    assert fails == {3}
    d3 = res["dimples"][3]
    assert d3["position_um"]["value"] == pytest.approx(8.0, abs=1.0)
    assert d3["position_um"]["verdict"] == "fail" and "lattice site" in " ".join(d3["reasons"])
    R, h = kit.cap70(1.0)
    rims = [0.5, 0.5, 0.0, 0.5, 0.5]  # the middle one never formed: flat land
    x, z, centres = kit.synth(rims=rims)
    code, res = run(kit.write_kla(tmp_path / "b.txt", x, z), design_file, capsys=capsys)
    assert code == 1
    miss = [d for d in res["dimples"] if d["missing"]]
    assert len(miss) == 1 and miss[0]["x_mm"] == pytest.approx(centres[2], abs=1e-3)
    assert "no dimple" in miss[0]["reasons"][0]


def test_wrong_polarity_is_named(kit, design_file, tmp_path, capsys):
    x, z, _ = kit.synth(polarity="master")
    code, res = run(
        kit.write_kla(tmp_path / "m.txt", x, z), design_file, "--polarity", "substrate",
        capsys=capsys,
    )
    assert code == 1 and any("--polarity" in r for r in res["reasons"])


# -- robustness -------------------------------------------------------------------------------
def _write_tab(p, x, z):
    p.write_text("x_mm\tz_um\n" + "".join(f"{a:.7f}\t{b:.5f}\n" for a, b in zip(x, z, strict=True)))
    return p


def test_debris_and_dropouts_are_verdicts_not_outliers(kit, design_file, tmp_path, capsys):
    """Debris on the land, a stylus jump and a dropout on caps fail, each named where it
    is (issue 18: they used to be dropped as outliers, and the part passed); an optical
    dropout (NaN) at a steep rim does not break the fit."""
    x, z, c = kit.synth(n=5, noise_um=0.05, lead=0.4)
    z = z + 6.0 * np.exp(-(((x - 0.2) / 0.012) ** 2))  # a particle on the leading land
    z = z + 3.0 * np.exp(-(((x - (c[1] + 0.525)) / 0.008) ** 2))  # one on the land between
    near_rim = (x > c[2] + 0.455) & (x < c[2] + 0.47)
    z[near_rim] = np.nan  # optical dropout at the steep rim
    spike = (x > c[3] - 0.46) & (x < c[3] - 0.452)
    z[spike] += 25.0  # the stylus jumped, for 8 um
    deep = (x > c[4] + 0.3) & (x < c[4] + 0.303)
    z[deep] = -400.0  # a dropout to the bottom of the range, 3 um long
    code, res = run(_write_tab(tmp_path / "scan.txt", x, z), design_file, capsys=capsys)
    verdicts = [d["verdict"] for d in res["dimples"]]
    assert code == 1 and verdicts == ["pass", "inconclusive", "inconclusive", "fail", "fail"]
    # the particle covers the 50 um of land between dimples 1 and 2: no reference there
    assert any("land seen on its left side only" in r for r in res["dimples"][1]["reasons"])
    assert any("land seen on its right side only" in r for r in res["dimples"][2]["reasons"])
    land = res["land"]["defects"]
    assert [(q["kind"], round(q["height_um"])) for q in land] == [("bump", 6), ("bump", 3)]
    assert land[0]["x_mm"] == pytest.approx(0.2, abs=2e-3)
    bump, pit = res["dimples"][3]["defects"], res["dimples"][4]["defects"]
    assert bump[0]["kind"] == "bump" and bump[0]["height_um"] == pytest.approx(25, abs=0.5)
    assert bump[0]["from_centre_mm"] == pytest.approx(0.456, abs=5e-3)
    assert pit[0]["kind"] == "pit" and pit[0]["from_centre_mm"] == pytest.approx(0.3015, abs=3e-3)
    assert any(r.startswith("bump +25.") and "8 um wide, 0.4" in r and "mm from the apex" in r
               for r in res["dimples"][3]["reasons"])
    R, h = kit.cap70(1.0)
    res["dimples"] = res["dimples"][:1]
    assert_truth(res, R, h * 1e3)


def test_single_point_spikes_are_dropped_within_the_bound(kit, design_file, tmp_path, capsys):
    x, z, c = kit.synth(n=3, noise_um=0.05, lead=0.4)
    rng = np.random.default_rng(4)
    k = rng.choice(len(x), 12, replace=False)
    z[k] += rng.choice([-40.0, 40.0], len(k))  # instrument spikes: one sample each
    code, res = run(_write_tab(tmp_path / "s.txt", x, z), design_file, capsys=capsys)
    assert code == 0, res["reasons"]
    dropped = sum(d["spikes"]["dropped"] for d in res["dimples"]) + res["land"]["spikes"][
        "dropped"]
    assert 6 <= dropped <= 12 and all(d["spikes"]["longest"] <= 1 for d in res["dimples"])
    R, h = kit.cap70(1.0)
    assert_truth(res, R, h * 1e3)
    z[np.arange(1000, 1400, 20)] += 40.0  # 20 spikes on one cap: beyond the 0.5 % bound
    code, res = run(_write_tab(tmp_path / "s.txt", x, z), design_file, capsys=capsys)
    assert code == 3 and any("beyond the bound" in r for d in res["dimples"]
                             for r in d["reasons"])


def test_scan_crossing_no_whole_dimple_says_so(kit, design_file, tmp_path, capsys):
    x, z, c = kit.synth(n=2)
    m = x < c[0] + 0.3
    code, res = run(kit.write_kla(tmp_path / "p.txt", x[m], z[m]), design_file, capsys=capsys)
    # nothing of the part was verified: the input does not fit the check (exit 2, not a pass
    # or a fail)
    assert code == 2 and res["dimples"] == [] and res["verdict"] == "none"
    assert "crosses no whole dimple" in res["reasons"][0]
    code, res = run(DATA / "dektak-1.csv", design_file, capsys=capsys)  # a real scan of flat ground
    assert code == 2 and "crosses no whole dimple" in res["reasons"][0]
    assert res["scan"]["points"] == 9600 and res["scan"]["tip_radius_um"] == 2.5


# -- tolerances from the command line and the design file ---------------------------------------
def test_tolerance_overrides(kit, tmp_path, capsys):
    R, h = kit.cap70(1.0)
    hs = 0.95 * h
    radii = [R, (0.25 + hs * hs) / (2 * hs), R]
    x, z, _ = kit.synth(n=3, radii=radii)
    p = kit.write_kla(tmp_path / "s.txt", x, z)
    d = preset("1.0mm")
    dp = d.save(tmp_path / "d.toml")
    assert main(["check", str(p), "--design", str(dp)]) == 1
    loose = ["--tol-sag-um", "10", "--tol-radius-pct", "5", "--tol-lighting-deg", "10"]
    assert main(["check", str(p), "--design", str(dp), *loose]) == 0
    dl = d.replace(tolerances={"sag_um": 10.0, "radius_pct": 5.0, "lighting_deg": 10.0})
    assert main(["check", str(p), "--design", str(dl.save(tmp_path / "loose.toml"))]) == 0
    assert (
        main(
            [
                "check",
                str(p),
                "--design",
                str(dl.save(tmp_path / "loose2.toml")),
                "--tol-sag-um",
                "1",
            ]
        )
        == 1
    )
    capsys.readouterr()


# -- scans of a built design: the analytic surface sampled along lines ---------------------------
def small_design(polarity):
    return Design(
        name="small",
        dimple_diameter_mm=1.0,
        pitch_mm=1.05,
        size_mm=(11.0, 9.0),
        margin_mm=1.0,
        base_thickness_mm=2.0,
        polarity=polarity,
    )


def built(tmp_path, polarity):
    d = small_design(polarity)
    ctx = BuildContext(
        design=d,
        out_dir=tmp_path,
        options=BuildOptions(polarities=("master", "substrate")),
    )
    stage_centers(ctx)
    stage_profiles(ctx)
    write_manifest(ctx)
    return d, tmp_path / "manifest.json", ctx


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_scans_of_a_built_design(kit, polarity, tmp_path, capsys):
    from substrate.model.surface import surface_height

    d, manifest, ctx = built(tmp_path, polarity)
    c = d.lattice.centers
    mid = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    rng = np.random.default_rng(3)
    R, h = d.cap.radius_mm, d.cap.sag_mm
    for ang, off in ((0.0, 0.0), (60.0, 0.0), (0.0, 0.04)):
        u = np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang))])
        nrm = np.array([-u[1], u[0]])
        s = np.arange(-2.9, 2.9, 0.5e-3)
        pts = mid + s[:, None] * u + off * nrm
        z_um = (surface_height(d, pts[:, 0], pts[:, 1], polarity) - d.base_thickness_mm) * 1e3
        z_um = z_um + 4.0 * s + 0.03 * rng.standard_normal(len(s))
        p = kit.write_semicolon(tmp_path / f"scan_{ang:g}_{off:g}.csv", s + 3.0, z_um)
        code, res = run(
            p, manifest if ang == 0 else manifest.parent, capsys=capsys
        )  # or its folder
        assert code == 0, (ang, off, res["reasons"])
        assert res["polarity"] == polarity and len(res["dimples"]) == 5
        assert_truth(res, R, h * 1e3)
        for dd in res["dimples"]:
            lo, hi = dd["apex_offset_range_um"]
            assert lo <= off * 1e3 <= hi
    # the build's own reference cross-sections check out too
    other = "master" if polarity == "substrate" else "substrate"
    for role in ("profile_reference_row_x", f"profile_reference_row_60_{other}"):
        code, res = run(tmp_path / ctx.artifacts[role]["path"], manifest, capsys=capsys)
        assert code == 0 and len(res["dimples"]) >= 7


# -- output -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_json_schema_and_report_png(kit, design_file, tmp_path, capsys):
    import matplotlib.image as mpimg

    x, z, _ = kit.synth(n=3, noise_um=0.05)
    png = tmp_path / "r.png"
    code, res = run(
        kit.write_kla(tmp_path / "s.txt", x, z), design_file, "--report", str(png), capsys=capsys
    )
    assert code == 0
    assert {"verdict", "dimples", "pitch", "leveling", "scan", "apex_tol_um"} <= set(res)
    assert res["apex_tol_um"] == 20.0
    assert {"format", "points", "tip_radius_um"} <= set(res["scan"])
    for d in res["dimples"]:
        assert {
            "x_mm",
            "radius_mm",
            "sag_um",
            "width_mm",
            "form_rms_um",
            "lighting_deg",
            "position_um",
            "verdict",
            "reasons",
        } <= set(d)
        for q in ("radius_mm", "sag_um", "form_rms_um", "lighting_deg", "position_um"):
            assert {"value", "u", "U", "verdict"} <= set(d[q]), q
            assert d[q]["U"] == pytest.approx(2 * d[q]["u"], rel=1e-6) or q == "lighting_deg"
        assert d["form_pv_um"] >= d["form_rms_um"]["value"] > 0
        assert d["width_mm"] == pytest.approx(1.0, abs=2e-3)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(png)
    assert img.shape[0] > 500 and img.shape[1] > 1000
    # the library call writes the same report
    r = check_scan(read_scan(tmp_path / "s.txt"), preset("1.0mm"))
    assert write_report(r, tmp_path / "lib.png").stat().st_size > 10_000
    assert r.exit_code == 0 and isinstance(Scan, type)
