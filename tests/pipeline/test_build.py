"""The build itself: stage order, the manifest and its entries, the command line's refusals,
and a failed build that leaves no partial file."""

import hashlib
import json
import os
import subprocess
import sys

import pytest
from cap_oracle import cap

from substrate import preset
from substrate.errors import ExportError
from substrate.pipeline import STAGES
from substrate.pipeline import builder as build_mod

D_MM, THETA_DEG, PITCH_MM = 1.0, 70.0, 1.05
R_MM, H_MM = cap(D_MM, THETA_DEG)[2:4]  # radius of curvature, sag


def test_order_package_stages_are_registered_and_the_spec_sheet_is_last():
    names = [n for n, _ in STAGES]
    assert {"height maps", "previews", "spec sheet"} <= set(names)
    assert names[-1] == "spec sheet"


@pytest.mark.slow
def test_manifest_meta_records_pixel_size_and_height_scale(package):
    a = package.artifacts
    assert a["heightmap_png"]["pixel_um"] == 20.0
    assert a["heightmap_png"]["height_um_per_level"] == pytest.approx(H_MM * 1e3 / 65535)
    assert a["zemax_grid_sag"]["units"] == "mm" and "region" in a["zemax_grid_sag"]
    assert a["sag_xyz"]["units"] == "um" and a["sag_xyz"]["pixel_um"] == 20.0


def test_failed_build_leaves_no_partial_file(tmp_path, monkeypatch):
    def boom(ctx):
        raise ExportError("disk full (simulated)")

    monkeypatch.setattr(build_mod, "STAGES", (*build_mod.STAGES[:1], ("boom", boom)))
    out = tmp_path / "o"
    design = preset("1.0mm").replace(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none")
    with pytest.raises(ExportError):
        build_mod.build(design, out)
    assert not (out / "manifest.json").exists()
    assert not list(out.glob("*.part"))


@pytest.mark.slow
def test_cli_build_writes_manifest_roles(small_build, analytic_cap):
    """On the run's shared command-line build of a small 1.0 mm plate (tests/conftest.py);
    `python -m substrate build` in a subprocess is run by tests/cli/test_build_command.py."""
    out = small_build
    man = json.loads((out / "manifest.json").read_text())
    for role in ("master_step", "master_stl", "substrate_step", "substrate_stl",
                 "dimple_centers_csv"):
        a = man["artifacts"][role]
        assert hashlib.sha256((out / a["path"]).read_bytes()).hexdigest() == a["sha256"]
    assert man["derived"]["dimple_count"] > 0
    assert man["derived"]["sphere_radius_mm"] == pytest.approx(analytic_cap(1.0)[0])
    assert man["design"]["dimple_diameter_mm"] == 1.0
    csv = (out / man["artifacts"]["dimple_centers_csv"]["path"]).read_text().splitlines()
    assert csv[0] == "x_mm,y_mm" and len(csv) == 1 + man["derived"]["dimple_count"]


@pytest.mark.slow
def test_cli_build_only_asked_formats_and_polarity_and_no_cache_into_home(tmp_path):
    """`python -m substrate build` in a child whose HOME is an empty folder and whose
    environment names no cache folder: it writes the asked CAD files only, and nothing into
    HOME (matplotlib's, fontconfig's, ezdxf's and Mesa's caches go to a folder of the run)."""
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("MPLCONFIGDIR", "XDG_CACHE_HOME", "MESA_SHADER_CACHE_DISABLE")}
    env["HOME"] = str(home)
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "substrate", "build", "--preset", "2.3mm",
                        "--size", "20x20", "--fiducial-kind", "none", "--polarity", "substrate",
                        "--formats", "step", "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    roles = json.loads((out / "manifest.json").read_text())["artifacts"]
    assert "substrate_step" in roles and "substrate_stl" not in roles
    assert "master_step" not in roles
    assert list(home.rglob("*")) == []


@pytest.mark.parametrize("args,needle", [
    (["build", "--size=-5x10"], "size_mm width=-5.0"),
    (["build", "--size", "3x3", "--margin", "4"], "too small for one dimple"),
    (["build", "--size", "8x8"], "the smallest plate that holds a chiral set"),
    (["build", "--pitch", "0.5"], "pitch_mm=0.5 must be >= dimple_diameter_mm=1"),
    (["build", "--stl-tolerance-um", "0"], "stl-tolerance-um=0 must be > 0"),
    (["build", "--formats", "iges"], "formats=iges"),
    (["build", "--gds-levels", "0"], "gds-levels=0 must be a whole number in 2 .. 255"),
    (["build", "--stl-vertices", "outside"], "--stl-vertices: invalid choice"),
    (["spec", "--diameter", "1.0", "--angle", "190"], "angle_deg=190"),
    (["spec", "--diameter", "1.0", "--angle", "70", "--sag", "0.05"], "do not describe one cap"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, args, needle, capsys):
    """In this process (``main``, the command line's own entry): a subprocess per case cost
    an interpreter start each; the process boundary is checked once below."""
    from substrate.cli.main import main

    out = tmp_path / "o"
    try:
        code = main([*args, *(["--out", str(out)] if args[0] == "build" else [])])
    except SystemExit as e:  # argparse's refusal (a bad choice) exits as the process would
        code = e.code
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_cli_bad_input_is_one_line_and_exit_2_from_a_process(tmp_path, run_cli):
    out = tmp_path / "o"
    r = run_cli("build", "--size=-5x10", "--out", str(out))
    assert r.returncode == 2 and "size_mm width=-5.0" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_unknown_design_key_exit_2(tmp_path, capsys):
    from substrate.cli.main import main

    f = tmp_path / "d.toml"
    f.write_text('dimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\nwidth = 3\n')
    code = main(["build", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "unknown key 'width'" in err and "Traceback" not in err
