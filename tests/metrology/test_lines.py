"""Several line scans of one part: lines placed on the part (``--line``) crossing a shared
dimple fix its offsets, so what one line leaves undecided two decide. The scans are traced
by the independent generator over the design's lattice sites, along lines in plan."""

import json
import math

import numpy as np
import pytest

from substrate import preset
from substrate.cli import main


def _line_scan(kit, design, start, direction, length, *, step=0.5e-3, dsag_um=0.0,
               noise_um=0.05, seed=0):
    """Trace along start + s direction: every site within a rim radius is crossed at its
    own distance from the line. Returns (s, z_um, offsets of the crossed sites)."""
    u = np.asarray(direction, float) / np.hypot(*direction)
    nrm = np.array([-u[1], u[0]])
    R, h = kit.cap70(design.dimple_diameter_mm)
    a = design.dimple_diameter_mm / 2
    rel = design.lattice.centers - np.asarray(start)
    s_c, e_c = rel @ u, rel @ nrm
    near = (np.abs(e_c) < a) & (s_c > -a) & (s_c < length + a)
    hs = h + dsag_um * 1e-3
    rim = math.sqrt(2 * R * hs - hs * hs)
    s = np.arange(0.0, length, step)
    z = kit.trace_um(s, s_c[near], R=R, a=rim, polarity=design.polarity, e=e_c[near])
    z = z + noise_um * np.random.default_rng(seed).standard_normal(len(s))
    return s, z, dict(zip(np.round(s_c[near], 4), e_c[near], strict=True))


def _pair(kit, tmp_path, design, eA, eB, **kw):
    """Line A along the row through a central dimple, eA from its apex; line B at 60 deg
    through the same dimple, eB from it. Returns the two files and their --line values."""
    c = design.lattice.centers
    c0 = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    out = []
    for name, ang, e in (("a", 0.0, eA), ("b", 60.0, eB)):
        u = np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang))])
        nrm = np.array([-u[1], u[0]])
        start = c0 - 2.9 * u - e * nrm  # the centre lies e to the line's left
        s, z, offs = _line_scan(kit, design, start, u, 5.8, seed=len(out), **kw)
        p = kit.write_kla(tmp_path / f"{name}.txt", s, z)
        end = start + 5.8 * u
        out.append((p, [f"{v:.6f}" for v in (*start, *end)], offs))
    return out


def _check(capsys, pair, design_file, *args):
    cmd = ["check", str(pair[0][0]), str(pair[1][0]), "--design", str(design_file), "--json",
           "--line", *pair[0][1], "--line", *pair[1][1], *args]
    code = main(cmd)
    return code, json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return preset("1.0mm").save(tmp_path_factory.mktemp("d") / "design.toml")


def test_crossing_lines_decide_what_one_line_cannot(kit, tmp_path, capsys, design_file):
    """Every dimple 3 um too deep, both lines some 50 um off the apex: one line cannot tell
    (a deep dimple off the apex looks like a nominal one); the crossed dimple fails."""
    design = preset("1.0mm")
    pair = _pair(kit, tmp_path, design, 0.05, 0.045, dsag_um=3.0)
    code = main(["check", str(pair[0][0]), "--design", str(design_file), "--json",
                 "--apex-tol-um", "60"])
    one = json.loads(capsys.readouterr().out)
    assert code == 3 and one["verdict"] == "inconclusive"
    code, res = _check(capsys, pair, design_file, "--apex-tol-um", "60")
    assert code == 1 and res["verdict"] == "fail"
    shared = [d for d in res["dimples"] if len(d["scans"]) == 2]
    assert len(shared) == 1
    d = shared[0]
    assert d["verdict"] == "fail" and d["sag_um"]["verdict"] == "fail"
    R, h = kit.cap70(1.0)
    assert d["sag_um"]["value"] == pytest.approx(h * 1e3 + 3.0, abs=d["sag_um"]["U"])
    assert d["sag_um"]["U"] < 0.6
    c = design.lattice.centers
    c0 = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    assert (d["x_mm"], d["y_mm"]) == pytest.approx(tuple(c0), abs=2e-3)  # part coordinates


def test_crossing_lines_of_a_good_part_pass_and_place_the_dimples(kit, tmp_path, capsys,
                                                                  design_file):
    design = preset("1.0mm")
    pair = _pair(kit, tmp_path, design, 0.03, -0.02)
    code, res = _check(capsys, pair, design_file)
    assert code == 0 and res["verdict"] == "pass", res["reasons"]
    shared = [d for d in res["dimples"] if len(d["scans"]) == 2]
    assert len(shared) == 1
    R, h = kit.cap70(1.0)
    for d in res["dimples"]:
        assert abs(d["sag_um"]["value"] - h * 1e3) <= d["sag_um"]["U"]
        assert abs(d["radius_mm"]["value"] - R) <= d["radius_mm"]["U"]
        site = design.lattice.centers[np.argmin(np.hypot(*(design.lattice.centers
                                                           - (d["x_mm"], d["y_mm"])).T))]
        assert (d["x_mm"], d["y_mm"]) == pytest.approx(tuple(site), abs=5e-3)
    # the shared dimple's offset is fixed: its sag is known far better than the others'
    others = [d["sag_um"]["U"] for d in res["dimples"] if len(d["scans"]) == 1]
    assert shared[0]["sag_um"]["U"] < min(others)


def test_line_count_must_match_the_scans(kit, tmp_path, capsys, design_file):
    design = preset("1.0mm")
    pair = _pair(kit, tmp_path, design, 0.0, 0.0)
    code = main(["check", str(pair[0][0]), str(pair[1][0]), "--design", str(design_file),
                 "--line", *pair[0][1]])
    err = capsys.readouterr().err
    assert code == 2 and "--line is given 1 times for 2 scans" in err
    assert err.count("\n") == 1


def test_a_stated_line_moves_the_apex_tolerance_with_it(kit, tmp_path, capsys, design_file):
    """A row scanned 70 um off its apexes on purpose: stated with --line, the tolerance is
    counted from there; unstated, the same tolerance cannot cover it."""
    design = preset("1.0mm")
    (p, pts, offs), _ = _pair(kit, tmp_path, design, 0.07, 0.0)
    start = np.array([float(v) for v in pts[:2]])
    end = np.array([float(v) for v in pts[2:]])
    code = main(["check", str(p), "--design", str(design_file), "--json", "--apex-tol-um", "5"])
    alone = json.loads(capsys.readouterr().out)
    assert code == 3 and alone["verdict"] == "inconclusive"
    code = main(["check", str(p), "--design", str(design_file), "--json", "--apex-tol-um", "5",
                 "--line", *map(str, (*start, *end))])
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["verdict"] == "pass", res["reasons"]
    for d in res["dimples"]:
        lo, hi = d["apex_offset_range_um"]
        assert lo <= 70.0 <= hi and hi - lo <= 10.0 + 1e-6
