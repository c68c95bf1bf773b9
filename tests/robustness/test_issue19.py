"""Issue 19, the second round of hostile inputs: nothing a user keeps is lost (``--force``),
memory is estimated before reading, no traceback from any input, time scales with the part,
signals end a run cleanly, and outputs say what they are. One test (or a few) per case."""

import fcntl
import json
import logging
import math
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from substrate import DesignError, preset
from substrate.cli import main
from substrate.errors import OutputExistsError, ScanError
from substrate.metrology.scan import allow_large, read_data, read_scan
from substrate.metrology.scan import budget as scan_budget
from substrate.pipeline import claim_out_dir

ROOT = Path(__file__).resolve().parents[2]
#: the plate of the shared build, ``small_build`` (tests/conftest.py: SMALL_BUILD_ARGS)
SMALL = ("--preset", "1.0mm", "--size", "16x14", "--margin", "4", "--fiducial-kind", "none")


def one_line(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("substrate:")]
    assert len(lines) == 1, err[-800:]
    return code, lines[0]


def _tree(folder: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


# -- 1. --force removes only what this tool provably wrote --------------------------------
def test_force_keeps_files_named_like_the_design(tmp_path):
    out = tmp_path / "o"
    (out / "small_my_measurements").mkdir(parents=True)
    (out / "small_my_measurements" / "run1.csv").write_text("mine")
    (out / ".keep.part").mkdir()
    (out / "small_notes.txt").write_text("notes")
    (out / "small.xlsx").write_bytes(b"PK")
    before = _tree(out)
    with pytest.raises(OutputExistsError) as e, claim_out_dir(out, force=True, stem="small"):
        pass
    for name in ("small_notes.txt", "small.xlsx", "small_my_measurements", ".keep.part"):
        assert name in str(e.value)
    assert _tree(out) == before


@pytest.mark.parametrize("tool", [False, True])
def test_force_trusts_no_hand_made_manifest(tmp_path, tool):
    out = tmp_path / "o"
    (out / ".git").mkdir(parents=True)
    (out / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (out / "report.docx").write_bytes(b"my report")
    (out / "_private.txt").write_text("private")
    man = {"design": {"name": ""}, "artifacts": {"r": {"path": "report.docx"},
                                                 "up": {"path": "../outside.txt"}}}
    if tool:  # this tool's header, but a sha256 that is not the file's
        man["tool"] = {"name": "substrate"}
        man["artifacts"]["r"]["sha256"] = "0" * 64
    (out / "manifest.json").write_text(json.dumps(man))
    (tmp_path / "outside.txt").write_text("outside")
    before = _tree(tmp_path)
    with pytest.raises(OutputExistsError) as e, claim_out_dir(out, force=True, stem=""):
        pass
    assert "report.docx" in str(e.value) and ".git" in str(e.value)
    assert _tree(tmp_path) == before


_KILLED_WRITER = """
import os, sys
from substrate.io import atomic_open, atomic_write_text
from substrate.pipeline import claim_out_dir
with claim_out_dir(sys.argv[1], force=False, stem="x"):
    atomic_write_text(os.path.join(sys.argv[1], "x_done.csv"), "1,2\\n")
    with atomic_open(os.path.join(sys.argv[1], "x_half.step")) as fh:
        fh.write(b"ISO-10303-21; half")
        fh.flush()
        os._exit(9)  # kill -9 in the middle of a write: no clean-up runs
"""


def test_force_removes_what_a_killed_build_wrote_and_only_that(tmp_path):
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(out)], env=env)
    assert r.returncode == 9
    left = sorted(p.name for p in out.iterdir())
    assert "x_done.csv" in left and any(n.startswith(".x_half.step.") for n in left)
    (out / "x_notes.txt").write_text("mine")  # named like the design, written by the user
    with pytest.raises(OutputExistsError, match="x_notes.txt"), \
            claim_out_dir(out, force=True, stem="x"):
        pass
    (out / "x_notes.txt").unlink()
    with claim_out_dir(out, force=True, stem="x"):
        assert [p.name for p in out.iterdir()] == [".substrate-build.json"]
    assert not any(out.iterdir())


@pytest.mark.slow
def test_a_changed_file_of_a_build_is_kept(small_build_copy, capsys):
    out = small_build_copy  # a finished build of SMALL (every format: --force may remove them)
    man = json.loads((out / "manifest.json").read_text())
    victim = out / man["artifacts"]["dimple_centers_csv"]["path"]
    victim.write_text("edited by hand\n")  # no longer what the manifest says
    capsys.readouterr()
    code, line = one_line(capsys, "build", *SMALL, "--out", out, "--formats", "step",
                          "--polarity", "master", "--force")
    assert code == 2 and victim.name in line
    assert victim.read_text() == "edited by hand\n"


# -- 2. memory estimated before reading ---------------------------------------------------
def test_a_zip_that_inflates_past_the_budget_is_refused_unread(tmp_path, monkeypatch):
    p = tmp_path / "bomb.x3p"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("main.xml", "<ISO5436_2/>")
        zf.writestr("bindata/data.bin", bytes(16 << 20))  # 16 MB of zeros, ~16 kB stored
    assert p.stat().st_size < 1 << 20
    monkeypatch.setattr(scan_budget, "budget_bytes", lambda: (20 << 20, "a test budget"))
    with pytest.raises(ScanError, match=r"inflate to 16.8 MB.*--allow-large"):
        read_data(p)
    allow_large(True)
    try:  # past the gate: the reader itself then says what the file is
        with pytest.raises(ScanError) as e:
            read_data(p)
        assert "budget" not in str(e.value)
    finally:
        allow_large(False)


def test_the_budget_follows_an_address_space_limit():
    code = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
            "from substrate.metrology.scan.budget import budget_bytes; print(budget_bytes()[0])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert 0 < int(r.stdout) < 1.5 * 2**30


def test_the_reflectance_budget_follows_an_address_space_limit():
    """Under ``ulimit -v 4194304`` the reflectance inputs' budget was 40 % of the machine's
    memory (9.4 GiB here), so 8 .lp images of 10000 x 8000 px passed it and ran out of
    memory; it is now 40 % of the address space left."""
    code = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30)); "
            "from substrate.reflectance.budget import _budget; print(*_budget(), sep='|')")
    env = {k: v for k, v in os.environ.items() if k != "SUBSTRATE_MEMORY_BUDGET"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**env, "PYTHONPATH": str(ROOT)})
    n, what = r.stdout.strip().split("|")
    assert 0 < int(n) < 0.4 * 2**32 and "address space" in what


def test_a_small_file_under_a_large_cap_reads_under_an_address_space_limit(tmp_path):
    """read_input asked read() for the cap (a PTM's is 4.8 GB), which allocates it first: a
    2 x 2 px PTM was 'out of memory' under ``ulimit -v 4194304``."""
    p = tmp_path / "small.bin"
    p.write_bytes(b"PTM_1.2\n" * 10)
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30)); "
            "from substrate.io import read_input; "
            "raw, n = read_input(sys.argv[1], limit=6 << 30, what='file'); print(len(raw), n)")
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.stdout.split() == ["80", "80"], r.stderr[-400:]


def test_a_gib_of_zeros_is_refused_from_its_first_bytes(tmp_path):
    p = tmp_path / "zeros.bin"
    with open(p, "wb") as fh:
        fh.truncate(1 << 30)  # sparse: costs no disk
    t0 = time.perf_counter()
    with pytest.raises(ScanError, match="all zero"):
        read_scan(p)
    assert time.perf_counter() - t0 < 10  # not read: refused from its head


def test_text_without_a_line_break_is_refused_unread(tmp_path):
    p = tmp_path / "line.txt"
    p.write_text(" ".join(["1.25"] * 60_000))
    with pytest.raises(ScanError, match="no line break"):
        read_scan(p)


def _table(n: int, newline: str) -> str:
    x = np.arange(n) * 1e-3
    z = 0.1 * np.sin(x * 20)
    return newline.join(f"{a:.6f} {b:.6f}" for a, b in zip(x, z, strict=True)) + newline


@pytest.mark.parametrize("newline", ["\r", "\n"])
def test_a_header_past_the_look_ahead_and_cr_only_endings(tmp_path, newline):
    header = newline.join(f"# comment line {i} " + "-" * 500 for i in range(150))
    p = tmp_path / "long.txt"
    p.write_text(header + newline + "# x [mm] z [um]" + newline + _table(3000, newline),
                 newline="")
    assert p.stat().st_size > 64 * 1024 + 3000 * 10
    s = read_scan(p)
    assert s.points == 3000 and abs(s.x_mm[-1] - 2.999) < 1e-9


# -- 3. no traceback; messages name the user's value ----------------------------------------
@pytest.mark.parametrize("sep", [" ", ",   "])
def test_units_on_a_line_of_their_own_are_read(tmp_path, sep):
    p = tmp_path / "u.txt"  # as SurfaceTopography's xy-2.txt: "µm µm", the count, the data
    p.write_text("\u00b5m \u00b5m\n400\n" + "".join(f"{i * 5.0}{sep}{math.sin(i / 9):.4f}\n"
                                                    for i in range(400)))
    s = read_scan(p)
    assert s.meta["x_unit"] == "um" and abs(s.x_mm[1] - 0.005) < 1e-12


def test_a_scan_path_that_is_a_symlink_loop(tmp_path, capsys):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    preset("1.0mm").save(tmp_path / "d.toml")
    code, line = one_line(capsys, "check", tmp_path / "a", "--design", tmp_path / "d.toml")
    assert code == 2 and "loop" in line


def test_a_file_named_with_a_newline_stays_one_line(tmp_path, capsys):
    p = tmp_path / "scan\nverdict PASS.csv"
    p.write_text("nothing here\n")
    preset("1.0mm").save(tmp_path / "d.toml")
    code, line = one_line(capsys, "check", p, "--design", tmp_path / "d.toml")
    assert code == 2 and "\\n" in line


def test_surfacetopography_failures_carry_no_internal_text(tmp_path):
    p = tmp_path / "nonsense.bin"
    p.write_bytes(bytes(range(256)) * 300)
    with pytest.raises(ScanError) as e:
        read_scan(p)
    assert "CannotDetectFileFormat" not in str(e.value) and "Reader" not in str(e.value)


@pytest.mark.slow
def test_a_librarys_log_lines_do_not_reach_the_user(tmp_path):
    """The whole command in a child (its own logging): SurfaceTopography's igor2 reader,
    trying this file, logs an ERROR carrying 1.5 kB of the file's bytes; the user sees only
    the one-line refusal (with -v, the library's line too)."""
    p = tmp_path / "nonsense.bin"
    p.write_bytes(bytes(range(256)) * 300)
    design = preset("1.0mm").save(tmp_path / "d.toml")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "substrate", "check", str(p), "--design", str(design)]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("substrate:"), \
        r.stderr[-600:]
    v = subprocess.run(cmd[:3] + ["-v"] + cmd[3:], capture_output=True, text=True, env=env,
                       timeout=120)
    assert v.returncode == 2 and "igor2" in v.stderr  # the library does log here


@pytest.mark.parametrize("extra,needle", [
    ({"clearance_mm": 1e6}, "clearance_mm"),
    ({"lattice_origin_mm": [1e300, 1e300]}, "lattice_origin_mm"),
])
def test_design_values_that_leave_no_dimple_are_refused(extra, needle):
    with pytest.raises(DesignError, match=needle):
        preset("1.0mm").replace(**extra)


def test_a_keep_out_over_the_plate_is_refused_naming_it(tmp_path, capsys):
    d = preset("1.0mm").replace(size_mm=(20.0, 20.0), keep_outs=[
        {"shape": "rectangle", "size_mm": [40, 40], "origin_mm": [-10, -10]}])
    with pytest.raises(DesignError, match="no dimple fits.*keep-out"):
        d.require_dimples()
    d.save(tmp_path / "k.toml")
    code, line = one_line(capsys, "build", tmp_path / "k.toml", "--out", tmp_path / "o")
    assert code == 2 and "keep-out" in line


def test_a_tall_sheet_from_a_lattice_origin_has_every_site():
    """A 5 x 3000 mm field from origin (0, 0): every lattice site whose rim is inside, as a
    brute-force enumeration of the infinite lattice finds them."""
    from substrate.model.lattice import lattice_from_origin

    p, d = 1.05, 1.0
    lat = lattice_from_origin(pitch_mm=p, diameter_mm=d, field_min=(0, 0),
                              field_max=(5, 3000), origin=(0.0, 0.0))
    s = p * math.sqrt(3) / 2
    r = np.arange(-2, int(3000 / s) + 3)
    q = np.arange(-int(3000 / p) - 3, 10)
    qq, rr = np.meshgrid(q, r)
    x, y = qq * p + rr * p / 2, rr * s
    ok = (x >= 0.5 - 1e-9) & (x <= 4.5 + 1e-9) & (y >= 0.5 - 1e-9) & (y <= 2999.5 + 1e-9)
    want = sorted(zip(np.round(x[ok], 9), np.round(y[ok], 9), strict=True))
    got = sorted(zip(np.round(lat.centers[:, 0], 9), np.round(lat.centers[:, 1], 9),
                     strict=True))
    assert len(got) > 10_000 and got == want


def test_an_internal_error_is_one_line_and_exit_70(monkeypatch, capsys):
    from substrate.cli import spec

    def broken(args):
        return 1 / 0

    monkeypatch.setattr(spec, "run", broken)
    code, line = one_line(capsys, "spec", "--preset", "1.0mm")
    assert code == 70 and "internal error" in line and "ZeroDivisionError" in line


def test_an_import_error_in_a_check_is_internal_not_a_corrupt_scan(monkeypatch, capsys,
                                                                   tmp_path):
    """A broken install (an ImportError inside a check step) is the tool's defect, exit 70,
    not 'the check cannot fit this scan' (exit 2, the user's file blamed)."""
    import importlib

    line_mod = importlib.import_module("substrate.metrology.check.line")
    x = np.arange(0, 5, 1e-3)
    (tmp_path / "s.txt").write_text("".join(f"{v:.4f}\t0.0\n" for v in x))
    design = preset("1.0mm").save(tmp_path / "d.toml")

    def broken(*a, **k):
        raise ImportError("No module named 'scipy.optimize'")

    monkeypatch.setattr(line_mod, "find_candidates", broken)
    code, line = one_line(capsys, "check", tmp_path / "s.txt", "--design", design)
    assert code == 70 and "internal error" in line and "ImportError" in line, (code, line)


@pytest.mark.parametrize("argv,needle", [
    (("check", "s.txt", "--design", "d.toml", "--origin", "1e300", "1e300"), "finite"),
    (("check", "--preset", "1.0mm", "s.txt"), "unrecognized arguments: --preset"),
    (("check", "s.txt", "--design", "d.toml", "--report", "r.png", "--csv", "r.png"),
     "both name"),
    (("check", "s.txt", "--design", "d.toml", "--report", "r.pdf"), "PNG"),
])
def test_check_options_are_refused_before_work(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.txt").write_text("0 0\n1 1\n2 2\n")
    preset("1.0mm").save(tmp_path / "d.toml")
    try:
        main(list(argv))
    except SystemExit as e:  # argparse's own refusal
        assert e.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "r.png").exists() and not (tmp_path / "r.pdf").exists()


# -- 4. time scales with the part ---------------------------------------------------------
def test_the_free_zone_of_a_2000_point_plate_is_a_safe_bound():
    """The sampled distance map of a 2000-point outline never promises more room than the
    exact distance (inside) and is within two grid steps of it near the edge."""
    from registration.freezone import FreeMap

    n = 2000
    t = 2 * np.pi * np.arange(n) / n
    rad = 5.0 * (1 + 0.08 * np.sin(7 * t))
    pts = np.c_[rad * np.cos(t), rad * np.sin(t)]
    pts -= pts.min(axis=0)
    pts = np.round(pts, 6)
    w, h = pts.max(axis=0)
    d = preset("1.0mm").replace(size_mm=(float(w), float(h)), margin_mm=1.5,
                                outline={"shape": "polygon", "points_mm": pts.tolist()})
    fm = FreeMap(d)
    rng = np.random.default_rng(19)
    i = rng.integers(0, fm.edge.shape[0], 3000)
    j = rng.integers(0, fm.edge.shape[1], 3000)
    xy = np.c_[fm.xs[j], fm.ys[i]]
    a, b = pts, np.roll(pts, -1, axis=0)  # exact distance to the polygon, written here
    ab = b - a
    tt = np.clip(((xy[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    exact = np.hypot(*(xy[:, None, :] - (a + tt[..., None] * ab)).transpose(2, 0, 1)).min(1)
    got = fm.edge[i, j]
    inside = got > 0
    assert inside.sum() > 1000
    assert (got[inside] <= exact[inside] + 1e-6).all()
    near = inside & (exact < 3 * fm.h)
    assert (exact[near] - got[near] < 2 * fm.h).all()
    out = got < 0
    assert out.sum() > 100 and (-got[out] >= exact[out] - 1e-6).all()


def test_a_warning_is_said_once_per_kind(capsys):
    from substrate.cli.main import _OncePerKind

    h = logging.StreamHandler(sys.stderr)
    h.addFilter(_OncePerKind())
    log = logging.getLogger("substrate.test19")
    log.addHandler(h)
    log.propagate = False
    try:
        for _ in range(50):
            log.warning("only 8 mm free for the x scale bar; none drawn")
        log.warning("another kind")
    finally:
        log.removeHandler(h)
    err = capsys.readouterr().err
    assert err.count("scale bar") == 1 and err.count("another kind") == 1


# -- 5. signals, locks --------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_end_a_build_like_ctrl_c(tmp_path, sig, code):
    out = tmp_path / "o"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("MPLCONFIGDIR", "XDG_CACHE_HOME")}
    env.update(PYTHONPATH=str(ROOT), TMPDIR=str(tmp))
    p = subprocess.Popen([sys.executable, "-m", "substrate", "build", *SMALL, "--out",
                          str(out), "--formats", "step", "--polarity", "master"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    for line in p.stderr:  # type: ignore[union-attr]
        if "stage 2/" in line:
            p.send_signal(sig)
            break
    err = p.stderr.read()  # type: ignore[union-attr]
    assert p.wait(timeout=120) == code, err
    assert "Traceback" not in err
    assert not list(out.glob(".*.part")) and not (out / "manifest.json").exists()
    assert not list(tmp.glob("substrate-cache-*"))


def test_an_interrupt_as_a_temporary_is_made_leaves_nothing(tmp_path, monkeypatch, capsys):
    """The race behind the leftover ``.part`` of a build killed by SIGTERM: the signal is
    delivered to another thread of the process (OpenBLAS's), whatever the main thread's
    mask, and Python raises it at the main thread's next bytecode, here just after the
    temporary's ``open`` returned and before its name reached the writer."""
    import substrate.io

    real_open, fds = os.open, []

    def open_then_interrupted(path, flags, *a, **k):
        fd = real_open(path, flags, *a, **k)
        if str(path).endswith(".part"):
            fds.append(fd)
            raise KeyboardInterrupt
        return fd

    out = tmp_path / "t"
    monkeypatch.setattr(substrate.io.os, "open", open_then_interrupted)
    try:
        code = main(_tiles_args(out))
    finally:
        monkeypatch.undo()
        for fd in fds:
            os.close(fd)
    assert fds and code == 130 and "interrupted" in capsys.readouterr().err
    assert not list(out.glob(".*.part"))


#: the command of the test below, run in a process of its own: a ``substrate spec`` whose
#: run raises the signal inside a weak reference's callback
_WEAKREF_SIGNAL = """
import signal, sys, time, weakref
from substrate.cli import main, spec

sig = signal.Signals(int(sys.argv[1]))

def run(args):
    class Thing:
        pass

    x = Thing()
    ref = weakref.ref(x, lambda _: signal.raise_signal(sig))  # kept alive
    del x  # the callback runs; the handler's KeyboardInterrupt is raised in it
    for _ in range(2000):  # up to 10 s (cut short when it arrives)
        time.sleep(0.005)  # ... and is delivered again here
    return 0

spec.run = run
sys.exit(main(["spec", "--preset", "1.0mm"]))
"""


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupt_landing_in_a_weakref_callback_is_not_lost(sig, code):
    """A signal whose handler raises in a weak reference's callback (fiducial_plan's cache,
    at stage 1 of a 999-part panel) was printed as "Exception ignored in ..." with its
    traceback, and the run went on. Here the signal is raised inside such a callback, in a
    command's own process, as a user's run is."""
    # Ctrl-C as in a foreground run: a suite started in the background (`... &`) hands its
    # processes SIGINT ignored, which Python then keeps, and an ignored signal is no interrupt
    p = subprocess.run([sys.executable, "-c", _WEAKREF_SIGNAL, str(int(sig))],
                       capture_output=True, text=True, timeout=120,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.returncode == code, p.stderr[-600:]
    assert "Exception ignored" not in p.stderr and "Traceback" not in p.stderr


def test_a_killed_runs_cache_folder_is_swept(tmp_path):
    from substrate.cli.main import _sweep_caches

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    gone, mine, alive = (tmp_path / f"substrate-cache-{n}-x" for n in ("1", "2", "3"))
    for p, pid in ((gone, dead.pid), (alive, os.getpid())):
        p.mkdir()
        (p / ".substrate-cache").write_text(f"{pid}\n")
    mine.mkdir()  # no mark: not a cache folder this tool made
    _sweep_caches(tmp_path)
    assert not gone.exists() and mine.exists() and alive.exists()


def _tiles_args(out: Path) -> list[str]:
    return ["tiles", "--preset", "1.0mm", "--size", "60x60", "--tile-size", "30x30",
            "--out", str(out), "--plan-only"]


def test_tiles_locks_its_folder(tmp_path, capsys):
    out = tmp_path / "t"
    out.mkdir()
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, line = one_line(capsys, *_tiles_args(out))
    finally:
        os.close(fd)
    assert code == 2 and "another tiles run" in line and not any(out.iterdir())


@pytest.mark.slow
def test_tiles_force_keeps_a_folder_no_tile_job_wrote(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(_tiles_args(out)) == 0
    index = json.loads((out / "tiles.json").read_text())
    mine = out / index["tiles"][0]["name"]
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    capsys.readouterr()
    code, line = one_line(capsys, *_tiles_args(out)[:-1], "--tile-size", "40x40",
                          "--plan-only", "--force")
    assert code == 2 and mine.name in line and (mine / "notes.txt").read_text() == "mine"


def test_tile_names_are_checked_when_the_sheet_is_planned():
    from substrate.pipeline.tiles import plan_tiles

    sheet = preset("1.0mm").replace(size_mm=(60.0, 60.0), name="s" * 75)
    with pytest.raises(DesignError, match="at most 71"):
        plan_tiles(sheet, (30.0, 30.0))


@pytest.mark.slow
def test_pool_workers_stop_with_their_parent(tmp_path):
    out = tmp_path / "t"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen([sys.executable, "-m", "substrate", "tiles", "--preset", "1.0mm",
                          "--size", "200x200", "--tile-size", "40x40", "--out", str(out),
                          "--jobs", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True, env=env)
    for line in p.stderr:  # type: ignore[union-attr]
        if "done in" in line:
            break
    kids = [int(x) for x in subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True,
                                           text=True).stdout.split()]
    p.send_signal(signal.SIGTERM)
    err = p.stderr.read()  # type: ignore[union-attr]
    assert p.wait(timeout=120) == 143 and "Traceback" not in err, err
    time.sleep(1)
    alive = [k for k in kids if os.path.exists(f"/proc/{k}")
             and "Z" not in open(f"/proc/{k}/stat").read().split()[2]]
    assert not alive
    assert not list(out.glob(".*.part"))
    n = len(list(out.glob("tile-*")))
    time.sleep(3)
    assert len(list(out.glob("tile-*"))) == n  # nobody writes tiles any more


@pytest.mark.parametrize("busy", [False, True])
def test_a_pool_worker_stopped_outside_a_tile_exits_quietly(busy):
    """SIGTERM to a tile worker starting up or between tiles ends it at once with 143 and
    nothing printed (it was raised in the pool's initializer: 'Exception in initializer:' and
    a traceback, 1 run in 6); inside a tile it is raised, for the tile's own clean-up."""
    code = ("import os, signal, sys\n"
            "from substrate.pipeline import tile_jobs as tj\n"
            "for s in (signal.SIGTERM, signal.SIGHUP):\n"
            "    signal.signal(s, tj._stop)\n"
            f"tj._WORKER['busy'] = {busy}\n"
            "try:\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    import time; time.sleep(5)\n"
            "except tj._Stopped as e:\n"
            "    print('raised', e.args[0]); sys.exit(0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    if busy:
        assert r.returncode == 0 and r.stdout.strip() == "raised 15", r
    else:
        assert r.returncode == 143 and r.stdout == "" and r.stderr == "", r


def test_a_utf32_table_is_read_as_text(tmp_path):
    p = tmp_path / "u32.txt"
    p.write_bytes(("x [mm]\tz [um]\n" + "".join(f"{i * 0.01:.2f}\t{i % 7}\n"
                                                for i in range(500))).encode("utf-32"))
    s = read_scan(p)
    assert s.points == 500 and abs(s.x_mm[-1] - 4.99) < 1e-12 and s.z_um[8] == 1.0


def test_a_grid_a_header_announces_is_checked_before_it_is_read(monkeypatch):
    """SurfaceTopography's reader says the grid size before it reads the heights: a header
    announcing more than the budget is refused then (a real file: the x3p of tests/data)."""
    import substrate.metrology.scan as scan

    monkeypatch.setattr(scan, "check_memory", lambda *a, **k: None)  # past the file's gate
    monkeypatch.setattr(scan_budget, "budget_bytes", lambda: (1000, "a test budget"))
    with pytest.raises(ScanError, match=r"announces a grid of \d+ x \d+ points"):
        read_data(ROOT / "tests" / "data" / "scan-samples" / "x3p-2.x3p")
