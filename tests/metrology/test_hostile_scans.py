"""Hostile scan files: each ends with one line on stderr and exit 2 (or a verdict), never a
traceback, a hang or a half-written output. Named regressions first, then random crops and
garbage of the real instrument files (hypothesis)."""

import json
import os
import threading
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from substrate import preset
from substrate.cli import main
from substrate.metrology import scan as scan_pkg
from substrate.metrology.check import check_scan
from substrate.metrology.scan import Scan, base

DATA = Path(__file__).parents[1] / "data" / "scan-samples"
SAMPLES = sorted(p for p in DATA.iterdir() if p.name != "README.md")


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    return preset("1.0mm").save(tmp_path_factory.mktemp("d") / "design.toml")


def _run(capsys, *args):
    try:
        code = main(["check", *map(str, args)])
    except SystemExit as e:  # argparse
        code = e.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return code, out, err


def _one_line_error(capsys, *args, code=2):
    got, out, err = _run(capsys, *args)
    assert got == code, (got, err)
    assert err.count("\n") == 1 and err.startswith("substrate: error: "), err
    assert len(err) < 400, err
    return err


# -- tiny and mislabelled scans ----------------------------------------------------------
def test_three_point_scan(tmp_path, capsys, design_file):
    p = tmp_path / "three.txt"
    p.write_text("0\t0\n0.5\t-10\n1\t0\n")
    err = _one_line_error(capsys, p, "--design", design_file)
    assert "nothing to check" in err


@pytest.mark.parametrize("n,expect", [(2, "only 2 valid points"), (1, "only 1 valid points")])
def test_one_and_two_point_scans_say_how_many_points(tmp_path, capsys, design_file, n, expect):
    p = tmp_path / "few.txt"
    p.write_text("".join(f"{i * 0.1}\t{i}\n" for i in range(n)))
    assert expect in _one_line_error(capsys, p, "--design", design_file)
    assert expect in _one_line_error(capsys, p, "--design", design_file, "--x-unit", "mm",
                                     "--z-unit", "um")


def test_two_line_text_with_units_given(tmp_path, capsys, design_file):
    p = tmp_path / "two.csv"
    p.write_text("x,z\n0,1\n0.1,2\n")
    err = _one_line_error(capsys, p, "--design", design_file, "--x-unit", "mm", "--z-unit", "um")
    assert "only 2 valid points" in err


def test_x_in_um_labelled_mm(kit, tmp_path, capsys, design_file):
    x, z, _ = kit.synth()
    p = tmp_path / "um.csv"
    rows = "".join(f"{a * 1e3:.4f},{b:.5f}\n" for a, b in zip(x, z, strict=True))
    p.write_text("x [mm],z [um]\n" + rows)
    assert "x unit is wrong" in _one_line_error(capsys, p, "--design", design_file)


def test_x_in_nm_labelled_mm_does_not_hang(kit, tmp_path, capsys, design_file):
    x, z, _ = kit.synth()
    p = tmp_path / "nm.csv"
    rows = "".join(f"{a * 1e6:.1f},{b:.5f}\n" for a, b in zip(x, z, strict=True))
    p.write_text("x [mm],z [um]\n" + rows)
    assert "x unit is wrong" in _one_line_error(capsys, p, "--design", design_file)


def test_coarse_crop_of_a_scan(kit, tmp_path, capsys, design_file):
    x, z, _ = kit.synth()
    p = kit.write_kla(tmp_path / "coarse.txt", x[::400], z[::400])
    err = _one_line_error(capsys, p, "--design", design_file)
    assert "too coarse" in err


# -- files that are not regular files, or too big --------------------------------------------
@pytest.mark.parametrize("dev", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_devices_are_refused(capsys, design_file, dev):
    if not os.path.exists(dev):
        pytest.skip(f"{dev} does not exist here")
    assert "not a regular file" in _one_line_error(capsys, dev, "--design", design_file)


def test_a_fifo_is_refused_without_blocking(tmp_path, capsys, design_file):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    result = {}
    t = threading.Thread(target=lambda: result.update(err=_one_line_error(
        capsys, fifo, "--design", design_file)), daemon=True)
    t.start()
    t.join(30)
    if t.is_alive():  # unblock the reader so the test run can end, then fail
        with open(fifo, "wb"):
            pass
        pytest.fail("reading a FIFO blocked")
    assert "FIFO" in result["err"]


def test_a_folder_is_refused(tmp_path, capsys, design_file):
    assert "folder" in _one_line_error(capsys, tmp_path, "--design", design_file)


def test_files_over_the_size_cap_are_refused_before_reading(tmp_path, capsys, design_file,
                                                          monkeypatch):
    p = tmp_path / "big.txt"
    p.write_bytes(b"0 0\n" * 1000)
    monkeypatch.setattr(base, "MAX_SCAN_BYTES", 1024)
    err = _one_line_error(capsys, p, "--design", design_file)
    assert "cap for scan files" in err and "GiB" in err
    assert scan_pkg.MAX_SCAN_BYTES == 2 * 1024**3  # the cap the README states


def test_long_values_are_cut_in_messages(tmp_path, capsys, design_file):
    p = tmp_path / "long.csv"
    p.write_text("Position " + "x" * 5000 + ",Height\n" + "".join(f"{i},{i}\n" for i in range(9)))
    _one_line_error(capsys, p, "--design", design_file)


# -- outputs --------------------------------------------------------------------------------
def test_report_onto_a_folder_or_device_is_refused_first(kit, tmp_path, capsys, design_file):
    x, z, _ = kit.synth(n=3)
    p = kit.write_kla(tmp_path / "s.txt", x, z)
    for target in (tmp_path, Path("/dev/null")):
        err = _one_line_error(capsys, p, "--design", design_file, "--report", target)
        assert str(target) in err
    assert _one_line_error(capsys, p, "--design", design_file, "--csv", p)  # a scan itself
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.txt"]


def test_a_report_that_cannot_be_written_still_prints_the_verdict(kit, tmp_path, capsys,
                                                                  design_file, monkeypatch):
    x, z, _ = kit.synth(n=3)
    p = kit.write_kla(tmp_path / "s.txt", x, z)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    err = _one_line_error(capsys, p, "--design", design_file, "--report", blocker / "r.png")
    assert "file/r.png" in err  # refused before the work: its folder is a file
    from substrate.io import atomic_write_bytes
    from substrate.metrology.check import run as run_mod

    def disk_full(path, data):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(run_mod, "atomic_write_bytes", disk_full)  # the CSV writer's output
    code, out, err = _run(capsys, p, "--design", design_file, "--csv", tmp_path / "d.csv")
    assert code == 2 and "verdict PASS" in out
    assert err.count("\n") == 1 and "No space left" in err and "verdict above stands" in err
    assert not (tmp_path / "d.csv").exists() and atomic_write_bytes


# -- long work reports progress ----------------------------------------------------------------
def test_long_scans_report_progress(kit):
    x, z, _ = kit.synth(n=3, step=2.5e-6)  # 1.4 M points
    lines = []
    r = check_scan(Scan(x, z, "t", "long"), preset("1.0mm"), progress=lines.append)
    assert r.verdict == "pass" and len(r.dimples) == 3
    assert len(lines) >= 2 and all("long" in ln for ln in lines)


# -- random crops and garbage of the real files -------------------------------------------------
def _mutations():
    cut = st.tuples(st.floats(0, 1), st.floats(0, 1))
    return st.tuples(st.sampled_from(SAMPLES), cut,
                     st.sampled_from(["crop", "flip", "garbage", "lines"]), st.integers(0, 2**31))


@pytest.mark.slow
@settings(max_examples=60, deadline=timedelta(seconds=60),
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(_mutations())
def test_random_crops_and_garbage_end_in_a_verdict_or_one_line(tmp_path, capsys, design_file,
                                                              case):
    src, (a, b), how, seed = case
    raw = src.read_bytes()
    rng = np.random.default_rng(seed)
    lo, hi = sorted((int(a * len(raw)), int(b * len(raw))))
    if how == "crop":
        data = raw[lo:hi]
    elif how == "flip":
        arr = bytearray(raw)
        for k in rng.integers(0, len(arr), 1 + seed % 20):
            arr[k] ^= 1 << int(rng.integers(0, 8))
        data = bytes(arr)
    elif how == "garbage":
        data = raw[:lo] + rng.bytes(max(hi - lo, 1) % 5000) + raw[hi:]
    else:  # keep a random run of lines
        ls = raw.splitlines(keepends=True)
        i, j = sorted((int(a * len(ls)), int(b * len(ls))))
        data = b"".join(ls[:12] + ls[i:j])
    p = tmp_path / f"mut{src.suffix}"
    p.write_bytes(data)
    code, out, err = _run(capsys, p, "--design", design_file, "--json", "--x-unit", "um",
                          "--z-unit", "um")
    assert code in (0, 1, 2, 3)
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("substrate: error: "), err
    if out:
        assert json.loads(out)["verdict"] in ("pass", "fail", "inconclusive", "none")


# -- areal maps of nothing ------------------------------------------------------------------
@pytest.mark.parametrize("what", ["unmeasured", "flat", "noise", "huge", "spikes", "one row"])
def test_maps_without_dimples_say_so_in_one_line(tmp_path, capsys, design_file, what):
    import SurfaceTopography as st

    rng = np.random.default_rng(3)
    z = {
        "unmeasured": np.full((60, 50), np.nan),
        "flat": np.zeros((60, 50)),
        "noise": rng.normal(size=(300, 300)) * 100,
        "huge": rng.normal(size=(100, 100)) * 1e12,
        "spikes": np.where(rng.random((400, 400)) < 0.01, -500.0, 0.0),
        "one row": rng.normal(size=(500, 3)),
    }[what]
    p = tmp_path / "m.x3p"
    st.Topography(np.ma.masked_invalid(z * 1e-6), (z.shape[0] * 1e-5, z.shape[1] * 1e-5),
                  unit="m").to_x3p(str(p))
    err = _one_line_error(capsys, p, "--design", design_file)
    assert "no whole dimple" in err or "too small" in err
