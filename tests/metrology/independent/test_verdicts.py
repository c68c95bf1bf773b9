"""The scan check judged by scans of known truth from the independent generator.

Good parts (bows of 1-5 um, tilts up to 1 deg as a rigid rotation, stylus tips of 2 and
12.5 um, spikes, noise, drift; optical maps with NaN on steep walls, an unmeasured block, a
saddle warp) must pass; bad parts (one bad dimple, a bump, pit or scratch on a cap, a bump
or debris on the land against the order's ``land_flatness_um``, a uniform 0.5 % shrinkage)
must not pass, and must fail naming the defect. No case here may be inconclusive: each
scan holds enough land and cap to decide (the lines run over whole dimples with 0.4 mm of
land at each end, the maps hold whole dimples with most of their aperture measured).
"""

import re
import subprocess
import sys

import pytest

from independent import cases as cs
from independent import physics as ph
from independent import scenes as sc

FACTS = sc.facts(sc.coupon())
LINES = cs.line_matrix(FACTS)
MAPS = cs.map_matrix(FACTS)


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return sc.coupon().save(tmp_path_factory.mktemp("design") / "coupon.toml")


_RUNS: dict[str, tuple] = {}  # name -> (exit code, JSON): each scan is checked once


def _result(case, design_file, folder):
    if case.name not in _RUNS:
        case.write(folder)
        code, res, _ = sc.run_check_here(case, design_file)
        _RUNS[case.name] = code, res
    return _RUNS[case.name]


def _run(case, design_file, tmp_path):
    code, res = _result(case, design_file, tmp_path)
    right, why = sc.judge(case, code, res)
    return right, why, res


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LINES))
def test_line_verdict(name, design_file, tmp_path):
    right, why, _ = _run(LINES[name], design_file, tmp_path)
    assert right, f"{name}: {why}"


@pytest.mark.slow
@pytest.mark.parametrize("name", list(MAPS))
def test_map_verdict(name, design_file, tmp_path):
    right, why, _ = _run(MAPS[name], design_file, tmp_path)
    assert right, f"{name}: {why}"


def test_line_coverage_on_bowed_plates(design_file, tmp_path):
    """Value +- U holds the true sag, radius and position of the good, bowed line scans'
    dimples: at least 90 % of them (U is a 95 % interval; 24 dimples x 3 quantities), and
    no miss beyond 2 U (4 standard uncertainties: a bias, not bad luck)."""
    held, far = [], []
    for name, case in LINES.items():
        if case.truth != "pass":
            continue
        code, res = _result(case, design_file, tmp_path / re.sub(r"\W+", "_", name))
        assert res is not None, f"{name}: no JSON (exit {code})"
        for d, c in sc.match(case, res, FACTS):
            for q, v, truth in (("sag", d["sag_um"], c.sag * 1e3), ("radius", d["radius_mm"], c.R)):
                err, U = v["value"] - truth, v["U"]
                held.append(abs(err) <= U)
                if abs(err) > 2 * U:
                    far.append(f"{name}: {q} at x={d['x_mm']:.3f} off by {err:+.4g} "
                               f"= {err / U:+.1f} U")
        pos = sc.coverage(case, res, FACTS)["position"]
        held += pos
    frac = sum(held) / len(held)
    assert frac >= 0.9 and not far, f"{100 * frac:.0f} % held; " + "; ".join(far)


def _reference_row(design_file, out, name):
    """``substrate profile``'s middle row of the design, checked: (exit, JSON, text)."""
    subprocess.run([sys.executable, "-m", "substrate", "profile", str(design_file), "--line",
                    "row_x", "--polarity", "substrate", "--out", str(out)], check=True,
                   capture_output=True)
    case = sc.Case(name, "pass", ph.Part([]), ph.Setup(), "line", files=[out])
    return sc.run_check_here(case, design_file)


@pytest.mark.slow
def test_reference_profile_passes(design_file, tmp_path):
    """A perfect full-row profile made by ``substrate profile`` passes."""
    code, res, text = _reference_row(design_file, tmp_path / "ref.csv", "reference row")
    assert res is not None and res["verdict"] == "pass" and code == 0, text[-400:]


@pytest.mark.slow
def test_reference_profile_50mm_row_passes(tmp_path):
    """The full 50 mm middle row of the 1.0 mm preset, as ``substrate profile`` writes it,
    passes at the default uncertainties."""
    import substrate

    design = substrate.preset("1.0mm").save(tmp_path / "preset.toml")
    code, res, text = _reference_row(design, tmp_path / "ref50.csv", "reference 50 mm row")
    assert res is not None and res["verdict"] == "pass" and code == 0, text[-400:]


@pytest.mark.slow
def test_cap_on_apex_tilted_1deg(tmp_path):
    """Two 2.3 mm caps scanned through their apexes at a 1 deg tilt (a rotation), 2 um tip,
    5 nm noise: the form RMS the checker reports is <= 0.02 um and its apex offset <= 5 um."""
    design = sc.coupon("2.3mm")
    f = sc.facts(design)
    dfile = design.save(tmp_path / "c23.toml")
    case = sc.line_case("2.3 mm caps at 1 deg", "pass", cs.nominal(f), f, "c23.csv", n=2,
                        tilt_deg=1.0, noise_um=0.005, step_um=0.5).write(tmp_path)
    code, res, text = sc.run_check_here(case, dfile)
    assert res is not None, text[-400:]
    rms = [d["form_rms_um"]["value"] for d in res["dimples"]]
    off = [abs(d.get("apex_offset_um") or 0.0) for d in res["dimples"]]
    assert rms and max(rms) <= 0.02, f"form RMS {rms} um"
    assert max(off) <= 5.0, f"apex offset {off} um"
    assert res["verdict"] == "pass", sc.reasons_text(res)[:300]


def test_nothing_to_check_is_no_verdict(design_file, tmp_path):
    """A scan of bare land crosses no dimple: exit 2 and verdict ``none``, not a fail."""
    part = ph.Part([])
    case = sc.line_case("bare land", "pass", part, FACTS, "land.csv", n=2).write(tmp_path)
    code, res, text = sc.run_check_here(case, design_file)
    assert code == 2, text[-300:]
    assert res is None or res.get("verdict") == "none", res and res.get("verdict")
    assert not re.search(r"verdict\s+FAIL", text), text[-300:]
