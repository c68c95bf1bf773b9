"""Hostile but fair inputs: every one ends in exit 0, 1, 2, 3 or 130 with at most one line
of error, no traceback, nothing damaged, and an output folder that equals its manifest.

Each named case is one defect a hostile-input run found; the hypothesis tests at the end
throw random design values and command lines at the same entry points.
"""

import fcntl
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from substrate import Design, DesignError, OptionError, SubstrateError, preset
from substrate.cli import main
from substrate.pipeline import BuildOptions

#: the plate of the shared build, ``small_build`` (tests/conftest.py: SMALL_BUILD_ARGS)
SMALL = ("--preset", "1.0mm", "--size", "16x14", "--margin", "4", "--fiducial-kind", "none")
#: a call that must refuse does so before allocating: it may not raise the process's peak
#: resident memory by more than this (a memory bound, not a clock: unit tests time nothing)
REFUSAL_PEAK_MB = 512


def _peak_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


def run(capsys, *argv: str) -> tuple[int, str, str]:
    peak = _peak_mb()
    code = main(list(argv))
    grew = _peak_mb() - peak
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert code in (0, 1, 2, 3, 130)
    if code == 2:
        assert grew < REFUSAL_PEAK_MB, f"refusing raised the peak memory by {grew:.0f} MB"
        lines = [ln for ln in err.splitlines() if ln.startswith("substrate:")]
        assert len(lines) == 1 and len(lines[0]) < 400, err[-600:]
    return code, out, err


def folder_equals_manifest(folder: Path) -> dict:
    """Every visible file is listed, every listed file exists with its hash; no temporaries."""
    man = json.loads((folder / "manifest.json").read_text())
    listed = {a["path"] for a in man["artifacts"].values()} | {"manifest.json"}
    present = {p.name for p in folder.iterdir()}
    assert present == listed, (sorted(present - listed), sorted(listed - present))
    return man


# -- damage -------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ("profile", *SMALL, "--out", "{t}"),
    ("optics", "--preset", "1.0mm", "--plot", "{t}"),
])
@pytest.mark.parametrize("kind", ["fifo", "folder", "devnull"])
def test_outputs_never_replace_a_special_file(tmp_path, capsys, argv, kind):
    if kind == "fifo":
        target = tmp_path / "f"
        os.mkfifo(target)
    elif kind == "folder":
        target = tmp_path / "d"
        target.mkdir()
    else:
        target = Path("/dev/null")
    before = os.stat(target).st_mode
    code, _, err = run(capsys, *[a.format(t=target) for a in argv])
    assert code == 2 and str(target) in err
    assert os.stat(target).st_mode == before  # still the FIFO, folder or device


def test_a_huge_list_is_named_in_a_short_line():
    with pytest.raises(DesignError) as e:
        Design.from_dict({**preset("1.0mm").to_dict(), "size_mm": [20.0] * 1_000_000})
    assert len(str(e.value)) < 200


def test_design_save_refuses_a_device(tmp_path):
    with pytest.raises(SubstrateError, match="character device"):
        preset("1.0mm").save("/dev/null")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


# -- the folder equals its manifest ---------------------------------------------------------
@pytest.mark.slow
def test_force_with_fewer_formats_and_another_design_leaves_only_the_new_files(
        small_build_copy, capsys):
    """--force over a finished build of SMALL (every format, both polarities) with another
    design name, one CAD format and one polarity: the folder holds the new build's files and
    nothing else (no old file, under its old name or as a role the new build has not)."""
    out = small_build_copy
    old = {p.name for p in out.iterdir()}
    assert run(capsys, "build", *SMALL, "--name", "other", "--out", str(out), "--force",
               "--formats", "step", "--polarity", "substrate")[0] == 0
    man = folder_equals_manifest(out)
    assert "master_stl" not in man["artifacts"] and "substrate_step" in man["artifacts"]
    assert "substrate_stl" not in man["artifacts"] and "master_step" not in man["artifacts"]
    assert all(a["path"].startswith("other_") for a in man["artifacts"].values())
    assert not old & {p.name for p in out.iterdir()} - {"manifest.json"}


@pytest.mark.slow
def test_mask_force_without_gds_removes_the_old_gds(small_build, tmp_path, capsys):
    out = tmp_path / "m"
    m = str(small_build / "manifest.json")  # the design is read from a build's manifest
    assert run(capsys, "mask", "--design", m, "--gds", "--out", str(out))[0] == 0
    assert any(p.suffix == ".gds" for p in out.iterdir())
    assert run(capsys, "mask", "--design", m, "--out", str(out), "--force")[0] == 0
    folder_equals_manifest(out)
    assert not any(p.suffix == ".gds" for p in out.iterdir())


def test_force_refuses_files_no_build_wrote(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "thesis.tex").write_text("mine")
    code, _, err = run(capsys, "build", *SMALL, "--out", str(out), "--force")
    assert code == 2 and "thesis.tex" in err
    assert (out / "thesis.tex").read_text() == "mine"


def test_a_second_build_into_a_busy_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # what a running build holds
        code, _, err = run(capsys, "build", *SMALL, "--out", str(out), "--force")
    finally:
        os.close(fd)
    assert code == 2 and "another build" in err
    assert not any(out.iterdir())


@pytest.mark.parametrize("argv,needle", [
    (("--preset", "1.0mm", "--size", "8x8"), "smallest plate"),
    (("--preset", "1.0mm", "--stl-tolerance-um", "0.01"), "float32"),
    (("--preset", "1.0mm", "--formats", ""), "formats"),
])
def test_every_check_runs_before_the_first_file(tmp_path, capsys, argv, needle):
    out = tmp_path / "o"
    code, _, err = run(capsys, "build", *argv, "--out", str(out))
    assert code == 2 and needle in err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_force_keeps_what_only_looks_like_a_temporary(small_build_copy, capsys):
    """Temporaries a killed write left are removed from the build journal's record of them
    (tests/robustness/test_issue19.py); files and folders merely named like one are not."""
    out = small_build_copy  # a finished build of SMALL: --force may remove all its files
    (out / ".x_mask.gds.k2j3.part").write_bytes(b"not ours")
    (out / ".stale.part").mkdir()
    code, _, err = run(capsys, "build", *SMALL, "--out", str(out), "--formats", "step",
                       "--force")
    assert code == 2 and ".stale.part" in err and ".x_mask.gds.k2j3.part" in err
    assert (out / ".x_mask.gds.k2j3.part").read_bytes() == b"not ours"


def test_gds_is_written_through_a_temporary_beside_it(tmp_path, monkeypatch):
    """A GDS write that dies leaves only a hidden ``.part`` (which --force removes), never
    a folder of its own; a failed rename removes that too."""
    import substrate.io as sio
    from registration.artwork import write_gds
    from registration.mask import mask_artwork

    art, _, _ = mask_artwork(preset("1.0mm"))
    seen = []

    def full(src, dst):
        seen.append((Path(src), sorted(p.name for p in tmp_path.iterdir())))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sio.os, "replace", full)
    with pytest.raises(SubstrateError, match="No space left"):
        write_gds(art, tmp_path / "mask.gds")
    (src, present), = seen
    assert src.parent == tmp_path and src.name.startswith(".mask.gds.")
    assert present == [src.name]  # the GDS was written straight into the temporary
    assert list(tmp_path.iterdir()) == []  # and the temporary is gone


@pytest.mark.slow
def test_ctrl_c_during_the_preview_exits_130_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "substrate", "build", *SMALL, "--out", str(out),
                          "--formats", "step", "--polarity", "master"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err = []
    for line in p.stderr:  # type: ignore[union-attr]
        err.append(line)
        if "preview master: whole sheet" in line:
            time.sleep(0.3)
            p.send_signal(signal.SIGINT)
            break
    err += p.stderr.read().splitlines(keepends=True)  # type: ignore[union-attr]
    assert p.wait(timeout=120) == 130, "".join(err)
    assert "interrupted" in "".join(err) and "Traceback" not in "".join(err)
    assert not list(out.glob(".*.part")) and not (out / "manifest.json").exists()


# -- refuse before allocating ---------------------------------------------------------------
@pytest.mark.parametrize("argv,needle", [
    (("build", "--size", "1e4x1e4"), "dimples"),
    (("build", "--size", "1e6x1e6"), "size_mm width"),
    pytest.param(("build", "--size", "1500x1500", "--formats", "step"), "--allow-large",
                 marks=pytest.mark.slow),  # sizes a 2 m plate's lattice first (2.4 s)
    (("spec", "--size", "1e6x1e6"), "size_mm width"),
    (("optics", "--size", "1e6x1e6"), "size_mm width"),
    (("calibration", "--sheet", "1e6x1e6"), "sheet"),
    (("build", "--stl-tolerance-um", "1e9"), "half the sag"),
    (("build", "--stl-tolerance-um", "inf"), "stl-tolerance-um"),
    (("build", "--stl-tolerance-um", "1e300"), "stl-tolerance-um"),
    (("spec", "--diameter", "1e300"), "dimple_diameter_mm"),
    (("spec", "--diameter", "1e-300"), "dimple_diameter_mm"),
    (("spec", "--pitch", "nan"), "pitch_mm=nan"),
    (("profile", "--step-um", "1e9"), "step"),
    (("profile", "--tip-radius-um", "1e9"), "tip_radius_um"),
    (("optics", "--view-tilt", "1e9"), "view-tilt"),
])
def test_unphysical_sizes_and_numbers_are_refused_at_once(tmp_path, capsys, argv, needle):
    argv = (*argv, "--out", str(tmp_path / "o")) if argv[0] in ("build", "calibration") else argv
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def _design_file(tmp_path: Path, **fields) -> Path:
    base = dict(name="h", dimple_diameter_mm=1.0, pitch_mm=1.05, size_mm=[20.0, 20.0],
                base_thickness_mm=2.0)
    base.update(fields)
    p = tmp_path / "d.json"
    p.write_text(json.dumps(base))
    return p


@pytest.mark.parametrize("fields,needle", [
    ({"rows": 10**9, "columns": 10**9, "size_mm": None}, "rows"),
    ({"size_mm": [1e9, 1e9]}, "size_mm width"),
    ({"dimple_diameter_mm": 0.01, "pitch_mm": 0.0105, "size_mm": [9000.0, 9000.0]}, "dimples"),
    ({"dimple_diameter_mm": 1e-9}, "dimple_diameter_mm"),
    ({"dimple_diameter_mm": 1e-4}, "dimple_diameter_mm"),
    ({"fiducial_height_mm": 2.5}, "cut through the plate"),
    ({"fiducial_height_mm": 1e9}, "fiducial_height_mm"),
    ({"fiducial_size_mm": 1e-9}, "fiducial_size_mm"),
    ({"subtended_angle_deg": 1e-9}, "subtended_angle_deg"),
    ({"fiducial_height_mm": 1e-9}, "fiducial_height_mm"),
    ({"base_thickness_mm": 1e6}, "base_thickness_mm"),
    ({"name": "x\n"}, "name="),
    ({"name": "-rf"}, "starting with a letter or digit"),
    ({"name": "."}, "starting with a letter or digit"),
    ({"name": "n" * 5000}, "name="),
    ({"pitch_mm": "1.5"}, "must be a number"),
    ({"pitch_mm": "1_05"}, "must be a number"),
    ({"pitch_mm": 10**300}, "pitch_mm"),
    pytest.param({"size_mm": [20.0] * 16_000_000}, "too large for a design file",
                 marks=pytest.mark.slow),  # writes a 16-million-number file first (4 s)
])
def test_design_values_the_validator_used_to_let_through(tmp_path, capsys, fields, needle):
    if fields.get("size_mm", 0) is None:
        fields.pop("size_mm")
        p = _design_file(tmp_path, **fields)
        data = json.loads(p.read_text())
        del data["size_mm"]
        p.write_text(json.dumps(data))
    else:
        p = _design_file(tmp_path, **fields)
    code, _, err = run(capsys, "build", str(p), "--out", str(tmp_path / "o"))
    assert code == 2 and needle in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("content,needle", [
    (b'{"name": "a", "dimple_diameter_mm": ' + b"1" * 5000 + b"}", "not valid JSON"),
    (b'{"name": "a", "dimple_diameter_mm": ' + b"1" * 400 + b"}", "dimple_diameter_mm"),
    (b"[" * 100_000 + b"]" * 100_000, "not valid JSON"),
    (b'{"artifacts": {}}', "without its 'design' table"),
])
def test_design_files_that_are_not_designs(tmp_path, capsys, content, needle):
    p = tmp_path / "d.json"
    p.write_bytes(content)
    code, _, err = run(capsys, "build", str(p), "--out", str(tmp_path / "o"))
    assert code == 2 and needle in err


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/urandom", "fifo"])
def test_special_design_files_are_refused_without_reading(tmp_path, capsys, special):
    if special == "fifo":
        special = str(tmp_path / "d.toml")
        os.mkfifo(special)  # opening it for reading would block
    code, _, err = run(capsys, "build", special, "--out", str(tmp_path / "o"))
    assert code == 2 and "not a regular file" in err


def test_oversized_design_file_is_refused(tmp_path, capsys):
    p = tmp_path / "d.toml"
    p.write_bytes(b"# " + b"x" * (2 << 20) + b"\n")
    code, _, err = run(capsys, "build", str(p))
    assert code == 2 and "too large" in err


# -- errors and messages -------------------------------------------------------------------
@pytest.mark.parametrize("where", ["file", "under_file", "proc"])
def test_output_places_the_system_refuses(tmp_path, capsys, where):
    f = tmp_path / "f"
    f.write_text("x")
    out = {"file": f, "under_file": f / "o", "proc": Path("/proc/substrate-out")}[where]
    code, _, err = run(capsys, "build", *SMALL, "--out", str(out))
    assert code == 2 and str(out) in err
    assert f.read_text() == "x"


def test_no_space_left_leaves_no_temporary_and_no_manifest(tmp_path, monkeypatch):
    import substrate.io as sio

    real = sio.os.replace

    def full(src, dst):
        if str(dst).endswith(".stl"):
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(sio.os, "replace", full)
    d = preset("1.0mm").replace(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none")
    import substrate

    with pytest.raises(SubstrateError, match="No space left"):
        substrate.build(d, tmp_path / "o", BuildOptions(formats={"stl"}))
    left = {p.name for p in (tmp_path / "o").iterdir()}
    assert "manifest.json" not in left and not [n for n in left if n.endswith(".part")]


@pytest.mark.slow
def test_large_pitch_builds_without_blaming_an_option_nobody_gave(tmp_path, capsys):
    # the sag tables cover two pitches (40 mm) whatever the plate: a 42 mm plate holds them
    code, _, err = run(capsys, "build", "--preset", "1.0mm", "--pitch", "20", "--size", "42x42",
                       "--out", str(tmp_path / "o"), "--formats", "step", "--polarity", "master")
    assert code == 0 and "coarsened" in err and "heightmap-pixel-um" not in err


# -- random inputs --------------------------------------------------------------------------
NASTY = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), -1.0, 0.0, 1e9, 1e-9, 10**400,
                     True, False, "1.5", "", [], [1.0], {}, None, 2**63]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**6, max_value=10**6),
    st.text(max_size=20),
)
FIELDS = ["dimple_diameter_mm", "subtended_angle_deg", "pitch_mm", "land_mm", "polarity",
          "size_mm", "rows", "columns", "margin_mm", "base_thickness_mm", "lattice_angle_deg",
          "fiducial_kind", "fiducial_size_mm", "fiducial_height_mm", "pin_holes",
          "pin_diameter_mm", "name"]


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes=st.dictionaries(st.sampled_from(FIELDS), NASTY, min_size=1, max_size=3))
def test_random_design_values_are_a_design_or_one_design_error(changes):
    data = {**preset("1.0mm").to_dict(), **changes}
    try:
        d = Design.from_dict(data)
    except DesignError as e:
        assert len(str(e)) < 400
        return
    try:
        BuildOptions().check(d)
    except (DesignError, OptionError) as e:
        assert len(str(e)) < 400


ARGS = st.lists(st.sampled_from(
    ["--size", "1e6x1e6", "10x10", "0x0", "nanxnan", "--pitch", "nan", "-1", "1e300", "0.9",
     "--margin", "1e9", "--diameter", "--angle", "--sag", "--radius", "0", "70", "1",
     "--preset", "2.3mm", "--json", "--view-tilt", "89", "--film-um", "--gap-um",
     "--fiducial-kind", "dot", "--name", "a b", "--line", "row_60", "--step-um", "--through",
     "-5", "99999"]), max_size=8)


@pytest.mark.slow
@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(command=st.sampled_from(["spec", "optics", "profile"]), argv=ARGS)
def test_random_command_lines_end_in_an_exit_code(capsys, command, argv):
    try:
        code = main([command, *argv])
    except SystemExit as e:  # argparse: usage errors exit 2
        code = e.code
    err = capsys.readouterr().err
    assert code in (0, 1, 2, 3) and "Traceback" not in err
