"""`substrate build` end to end, in a subprocess: every manifest role, byte-identical
rebuilds, --force, and a build killed with SIGKILL at several points.

The design is small (14 x 14 mm, 56 caps, no fiducials, 20 um height-map pixels) so that
one build takes seconds; the package is the same as the default build's otherwise.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

DESIGN_TOML = """\
name = "pkgtest"
dimple_diameter_mm = 1.0
subtended_angle_deg = 70.0
pitch_mm = 1.05
size_mm = [14.0, 14.0]
margin_mm = 3.0
base_thickness_mm = 2.0
fiducial_kind = "none"
"""
ORDER_ROLES = {
    "spec_sheet_pdf", "spec_sheet_json", "heightmap_png", "zemax_grid_sag", "sag_xyz",
    "preview_sheet_png", "preview_closeup_png",
}
CAD_ROLES = {"master_step", "master_stl", "substrate_step", "substrate_stl"}
ARGS = ["--heightmap-pixel-um", "20"]
#: a build may take this long on a busy 2-core machine
TIMEOUT_S = 300


def substrate(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "substrate", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def final_files(folder: Path) -> dict[str, str]:
    """sha256 of every file under its final name (temporaries are hidden ``.*.part``)."""
    return {p.name: sha(p) for p in sorted(folder.iterdir()) if not p.name.startswith(".")}


#: how each kind of file ends when it was written to the end
END_MARKERS = {".png": b"IEND\xaeB`\x82", ".pdf": b"%%EOF\n", ".step": b"END-ISO-10303-21;\n",
               ".json": b"}\n", ".dxf": b"EOF\n"}


def assert_complete(folder: Path, reference: Path) -> None:
    """Every file under its final name is whole: the size of the same file of a finished
    build (the design is the same), and the end marker of its format."""
    for p in sorted(folder.iterdir()):
        if p.name.startswith("."):
            continue
        full = reference / p.name
        assert p.stat().st_size == full.stat().st_size, f"{p.name} is incomplete after kill -9"
        marker = END_MARKERS.get(p.suffix)
        if marker:
            assert p.read_bytes().replace(b"\r\n", b"\n").endswith(marker), p.name


def assert_consistent(folder: Path) -> dict | None:
    """A manifest, when there is one, lists only complete files with the hashes it records."""
    m = folder / "manifest.json"
    if not m.exists():
        return None
    manifest = json.loads(m.read_text())
    for role, a in manifest["artifacts"].items():
        p = folder / a["path"]
        assert p.exists(), f"{role}: {a['path']} listed but missing"
        assert p.stat().st_size == a["bytes"], f"{role}: size differs from the manifest"
        assert sha(p) == a["sha256"], f"{role}: sha256 differs from the manifest"
    return manifest


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    w = tmp_path_factory.mktemp("cli")
    (w / "small.toml").write_text(DESIGN_TOML)
    return w


@pytest.fixture(scope="module")
def built(made_once) -> tuple[Path, subprocess.CompletedProcess]:
    """A finished build (``a``, beside its ``small.toml``) and its run, made once a run."""
    def make(folder: Path) -> None:
        folder.mkdir()
        (folder / "small.toml").write_text(DESIGN_TOML)
        r = substrate("build", "small.toml", "--out", "a", *ARGS, cwd=folder)
        assert r.returncode == 0, r.stderr
        (folder / "run.json").write_text(json.dumps([r.returncode, r.stdout, r.stderr]))

    folder = made_once("cli-build", make)
    code, out, err = json.loads((folder / "run.json").read_text())
    return folder / "a", subprocess.CompletedProcess(["substrate", "build"], code, out, err)


def test_build_produces_every_role_indexed_with_sha256(built):
    folder, r = built
    manifest = assert_consistent(folder)
    assert manifest is not None
    roles = set(manifest["artifacts"])
    assert ORDER_ROLES | CAD_ROLES <= roles, sorted(ORDER_ROLES | CAD_ROLES - roles)
    # every file in the folder is indexed (the manifest itself aside), nothing half-written
    listed = {a["path"] for a in manifest["artifacts"].values()}
    assert set(final_files(folder)) - {"manifest.json"} == listed
    assert not list(folder.glob(".*"))
    # the spec sheet lists every other file with the same sha256 as the manifest
    spec = json.loads((folder / manifest["artifacts"]["spec_sheet_json"]["path"]).read_text())
    others = {a["path"]: a["sha256"] for role, a in manifest["artifacts"].items()
              if not role.startswith("spec_sheet")}
    assert {f["path"]: f["sha256"] for f in spec["files"]} == others
    assert manifest["artifacts"]["heightmap_png"]["pixel_um"] == 20.0


def test_console_progress_per_stage_and_summary_table(built):
    folder, r = built
    manifest = json.loads((folder / "manifest.json").read_text())
    stages = [ln for ln in r.stderr.splitlines() if "] stage " in ln]
    assert len(stages) >= 7 and stages[-1].split("stage ")[1].startswith(
        f"{len(stages)}/{len(stages)}: spec sheet")
    table = r.stdout.splitlines()
    assert table[0].split() == ["file", "size", "role"]
    for a in manifest["artifacts"].values():
        assert any(ln.startswith(a["path"] + " ") for ln in table), a["path"]
    assert "built in" in table[-1]


def test_existing_folder_needs_force(built):
    folder, _ = built
    before = final_files(folder)
    r = substrate("build", "small.toml", "--out", "a", *ARGS, cwd=folder.parent)
    assert r.returncode == 2
    assert "--force" in r.stderr and "Traceback" not in r.stderr
    assert final_files(folder) == before  # nothing touched


def _build_and_kill(work: Path, out: str, trigger: str, delay_s: float, *extra: str) -> bool:
    """Start a build, SIGKILL it delay_s after a progress line containing trigger;
    returns whether the kill landed before the build finished."""
    p = subprocess.Popen([sys.executable, "-m", "substrate", "build", "small.toml", "--out", out,
                          *ARGS, *extra], cwd=work, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    t_end = time.monotonic() + TIMEOUT_S
    try:
        for line in p.stderr:  # type: ignore[union-attr]
            if trigger in line:
                time.sleep(delay_s)
                break
            assert time.monotonic() < t_end
        os.kill(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=TIMEOUT_S)
    return p.returncode == -signal.SIGKILL


@pytest.fixture(scope="module")
def killed_in_cad(built, work) -> tuple[Path, bool]:
    """A build SIGKILLed while it writes STEP and STL."""
    return work / "kill-CAD", _build_and_kill(work, "kill-CAD", ": CAD", 0.2)


def check_killed(folder: Path, killed: bool, reference: Path) -> None:
    manifest = assert_consistent(folder)
    if killed:
        assert manifest is None, "a manifest appeared before the build finished"
    assert_complete(folder, reference)


def test_build_killed_in_cad_leaves_a_consistent_folder(built, killed_in_cad):
    check_killed(*killed_in_cad, built[0])


@pytest.mark.parametrize(("trigger", "delay_s"), [("height map ", 0.3), ("spec sheet:", 0.1)])
def test_build_killed_later_leaves_a_consistent_folder(built, work, trigger, delay_s):
    out = "kill-" + trigger.strip(": ").replace(" ", "-")
    check_killed(work / out, _build_and_kill(work, out, trigger, delay_s), built[0])


def test_killed_rebuild_never_leaves_the_old_manifest(built, work):
    """Killed during a --force rebuild over a complete package: the old index is gone first."""
    copy = work / "rebuild"
    shutil.copytree(built[0], copy)
    check_killed(copy, _build_and_kill(work, "rebuild", ": height maps", 0.2, "--force"),
                 built[0])


def test_force_completes_a_killed_build_byte_identical_to_a_clean_one(built, killed_in_cad, work):
    """Two builds of one design hash the same (this one over the remains of a killed build)."""
    folder, _ = killed_in_cad
    if any(folder.iterdir()):
        r = substrate("build", "small.toml", "--out", folder.name, *ARGS, cwd=work)
        assert r.returncode == 2 and "--force" in r.stderr
    r = substrate("build", "small.toml", "--out", folder.name, *ARGS, "--force", cwd=work)
    assert r.returncode == 0, r.stderr
    assert assert_consistent(folder) is not None
    assert not list(folder.glob(".*")), "temporaries of the killed build were left"
    a, b = final_files(built[0]), final_files(folder)
    assert a == b, sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
