"""Areal maps checked in 3-D: maps drawn by the independent generator (``kit.areal_map``:
spherical caps at the design's lattice sites, turned and shifted, on a tilted noisy land,
unmeasured where an objective's aperture sees no light back and in dropout holes), both
polarities and designs, through the library and the command line (x, y, z text, x3p)."""

import csv
import json
import math

import numpy as np
import pytest

from substrate import preset
from substrate.cli import main
from substrate.metrology.check.areal import check_map
from substrate.metrology.scan import AreaMap

CASES = {"1.0mm": (1.0, 0.004, 1400, 1300), "2.3mm": (2.3, 0.008, 1500, 1300)}


def _field(kit, name, *, polarity="substrate", rotation_deg=0.25, shift=(0.004, -0.003),
           caps=None, displace=None, drop=(), noise_um=0.05, na=0.5, holes=4, seed=0):
    """A map around the plate centre; returns (AreaMap, the sites drawn, part origin). The
    keys of ``caps``, ``displace`` and ``drop`` count the sites whose caps lie whole in the
    map, in order."""
    d = preset(name)
    d_mm, px, nx, ny = CASES[name]
    c = d.lattice.centers
    mid = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    x0, y0 = mid - np.array([nx, ny]) * px / 2
    th = math.radians(rotation_deg)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    near = np.all(np.abs(c - mid) < np.array([nx, ny]) * px, axis=1)
    sites = (c[near] - mid) @ rot.T + mid + np.asarray(shift)
    lo, hi = np.array([x0, y0]) + 0.6 * d_mm, np.array([x0 + nx * px, y0 + ny * px]) - 0.6 * d_mm
    whole = np.flatnonzero(np.all((sites > lo) & (sites < hi), axis=1))
    for k, dxy in (displace or {}).items():
        sites[whole[k]] = sites[whole[k]] + np.asarray(dxy)
    gone = {int(whole[k]) for k in drop}
    keep = [k for k in range(len(sites)) if k not in gone]
    capmap = {keep.index(int(whole[k])): v for k, v in (caps or {}).items()}
    z = kit.areal_map(sites[keep], d_mm=d_mm, polarity=polarity, x0=x0, y0=y0, nx=nx, ny=ny,
                      px=px, tilt=(4.0, -2.5), offset_um=7.0, noise_um=noise_um, na=na,
                      holes=holes, caps=capmap, seed=seed)
    m = AreaMap(z, px, px, "test", "generated", x0, y0, meta={"drawn": sites[keep]})
    return m, sites[whole], (x0, y0)


def _at(res_dimples, xy, tol=0.05):
    for d in res_dimples:
        if math.hypot(d.x_mm - xy[0], d.y_mm - xy[1]) < tol:
            return d
    return None


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("polarity", ["substrate", "master"])
def test_nominal_caps_are_fitted_within_a_tenth_of_a_percent(kit, name, polarity):
    m, sites, _ = _field(kit, name, polarity=polarity)
    d = preset(name)
    r = check_map(m, d)
    assert r.verdict == "pass" and r.polarity == polarity, r.reasons
    assert len(r.dimples) >= 12 and r.partial
    R, h = kit.cap70(CASES[name][0])
    for dd in r.dimples:
        q = dd.quantities
        assert q["radius_mm"].value == pytest.approx(R, rel=1e-3)
        assert q["sag_um"].value == pytest.approx(h * 1e3, abs=0.3)
        assert abs(q["radius_mm"].value - R) <= q["radius_mm"].U
        assert 0.5 < dd.aperture_fraction < 0.9  # NA 0.5 loses the outer rim ring
        assert q["position_um"].value < 1.0
        drawn = m.meta["drawn"]
        assert np.min(np.hypot(*(drawn - (dd.x_mm, dd.y_mm)).T)) < 2e-3
    assert r.pitch["rotation_deg"].value == pytest.approx(0.25, abs=0.01)
    assert r.pitch["translation_um"][0] == pytest.approx(4.0, abs=1.0)
    assert r.pitch["pitch_mm"].verdict == "pass"


def test_defects_in_a_field_are_decided_and_placed(kit):
    R, h = kit.cap70(1.0)
    hs = h - 3e-3
    m, sites, _ = _field(kit, "1.0mm", caps={7: (R, math.sqrt(2 * R * hs - hs * hs))},
                         displace={12: (0.008, 0.0)})
    r = check_map(m, preset("1.0mm"))
    assert r.verdict == "fail"
    shallow, moved = _at(r.dimples, sites[7]), _at(r.dimples, sites[12])
    assert shallow.verdict == "fail" and shallow.quantities["sag_um"].verdict == "fail"
    assert shallow.quantities["sag_um"].value == pytest.approx(hs * 1e3, abs=0.3)
    assert moved.verdict == "fail" and moved.quantities["position_um"].verdict == "fail"
    assert moved.quantities["position_um"].value == pytest.approx(8.0, abs=1.0)
    others = [d for d in r.dimples if d not in (shallow, moved)]
    assert all(d.verdict == "pass" for d in others)  # the neighbours of a moved dimple too
    text = " ".join(r.reasons)
    assert f"({shallow.x_mm:.3f}, {shallow.y_mm:.3f})" in text


@pytest.mark.slow
def test_a_missing_dimple_fails_and_partial_ones_do_not_count(kit):
    m, sites, _ = _field(kit, "1.0mm", drop=(10,))
    r = check_map(m, preset("1.0mm"))
    miss = [d for d in r.dimples if d.missing]
    assert r.verdict == "fail" and len(miss) == 1
    assert (miss[0].x_mm, miss[0].y_mm) == pytest.approx(tuple(sites[10]), abs=0.01)
    m, _, _ = _field(kit, "1.0mm")
    r = check_map(m, preset("1.0mm"))
    assert r.partial and r.verdict == "pass"  # partial ones neither fail nor leave a doubt


def test_a_map_of_the_master_in_its_mirrored_frame(kit):
    d = preset("1.0mm")
    m, sites, (x0, y0) = _field(kit, "1.0mm", polarity="master", rotation_deg=0.0)
    W = d.size_mm[0]
    mirrored = AreaMap(m.z_um[::-1].copy(), m.dx_mm, m.dy_mm, "t", "mirrored",
                       W - (x0 + (m.shape[0] - 1) * m.dx_mm), y0)
    r = check_map(mirrored, d, map_frame="master")
    assert r.verdict == "pass" and r.polarity == "master"
    drawn = m.meta["drawn"]
    for dd in r.dimples:  # reported at their part coordinates
        assert np.min(np.hypot(*(drawn - (dd.x_mm, dd.y_mm)).T)) < 2e-3


@pytest.mark.slow
def test_the_cli_on_xyz_text_and_x3p_with_origin(kit, tmp_path, capsys):
    import SurfaceTopography as st

    m, sites, (x0, y0) = _field(kit, "1.0mm", rotation_deg=0.1)
    d = preset("1.0mm")
    dp = d.save(tmp_path / "d.toml")
    sub = m.z_um[::2, ::2]
    xyz = kit.write_xyz(tmp_path / "map.xyz", sub, x0, y0, 2 * m.dx_mm)
    code = main(["check", str(xyz), "--design", str(dp), "--json", "--csv",
                 str(tmp_path / "d.csv"), "--report", str(tmp_path / "r.png")])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["kind"] == "areal" and res["verdict"] == "pass"
    rows = list(csv.DictReader(open(tmp_path / "d.csv")))
    assert {"x_mm", "y_mm", "radius_mm", "radius_mm_u", "radius_mm_U", "radius_mm_verdict",
            "sag_um", "position_um"} <= set(rows[0])
    assert len([r for r in rows if r["verdict"] != "partial"]) == len(res["dimples"])
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"
    t = st.Topography(np.ma.masked_invalid(sub * 1e-6),
                      (sub.shape[0] * 2 * m.dx_mm * 1e-3, sub.shape[1] * 2 * m.dy_mm * 1e-3),
                      unit="m")
    t.to_x3p(str(tmp_path / "map.x3p"))
    code = main(["check", str(tmp_path / "map.x3p"), "--design", str(dp), "--json",
                 "--origin", f"{x0:.6f}", f"{y0:.6f}"])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["kind"] == "areal" and len(res["dimples"]) >= 12
    drawn = m.meta["drawn"]
    for dd in res["dimples"]:
        assert np.min(np.hypot(*(drawn - (dd["x_mm"], dd["y_mm"])).T)) < 3e-3


@pytest.mark.slow
def test_a_row_between_two_lattice_rows_no_longer_hides_the_field(kit, tmp_path, capsys):
    """The middle row of this map lies between lattice rows: as a line it crosses no whole
    dimple; the map itself holds them all."""
    m, _, (x0, y0) = _field(kit, "1.0mm", rotation_deg=0.0, shift=(0.0, 0.455))
    dp = preset("1.0mm").save(tmp_path / "d.toml")
    p = kit.write_xyz(tmp_path / "m.xyz", m.z_um[::2, ::2], x0, y0, 2 * m.dx_mm)
    code = main(["check", str(p), "--design", str(dp), "--json", "--row",
                 str(m.shape[1] // 4)])
    out = capsys.readouterr().out
    assert code == 2 and "crosses no whole dimple" in out
    code = main(["check", str(p), "--design", str(dp), "--json"])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and len(res["dimples"]) >= 15
