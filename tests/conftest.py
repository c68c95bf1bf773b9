"""Shared by every test: the cap formulas written out independently of the code under test
(R = (d/2) / sin(t/2), h = R (1 - cos(t/2)), cap volume pi h^2 (3R - h) / 3), the command
line run in a subprocess, the small design and the package its stages build, and one
finished `substrate build` of a small plate that the build tests read or copy."""

import fcntl
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from cap_oracle import cap
from hypothesis import settings

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
ROOT = Path(__file__).resolve().parent.parent

# Hypothesis draws the same examples every run (a run's verdict and time do not depend on
# the draw; a failure reproduces as it is); HYPOTHESIS_PROFILE=explore draws new ones
settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


def pytest_configure(config):
    """With bytecode writing off (PYTHONDONTWRITEBYTECODE, as in many CI images) every
    process the tests start would compile the whole package again before it runs (0.5 s a
    start here; a full run starts at least 45 such commands): the first process of the run
    compiles it once into its ``__pycache__``, as any run with writing on does, and the
    others read it."""
    if not sys.dont_write_bytecode or hasattr(config, "workerinput"):
        return
    import compileall

    for pkg in ("substrate", "registration"):
        compileall.compile_dir(ROOT / pkg, quiet=2)


def _analytic_cap(d_mm: float, theta_deg: float = 70.0) -> tuple[float, float, float]:
    c = cap(d_mm, theta_deg)
    return c.R_mm, c.h_mm, c.volume_mm3


def _run_cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "substrate", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.fixture(scope="session")
def analytic_cap():
    """``analytic_cap(d_mm, theta_deg=70.0)``: (R, h, cap volume) from the formulas."""
    return _analytic_cap


@pytest.fixture(scope="session")
def run_cli():
    """``run_cli(*args, cwd=None)``: ``python -m substrate ARGS``, output captured as text."""
    return _run_cli


def _small_design(**kw):
    """An 8 x 8.4 mm plate of 1 mm, 70 deg caps at 1.05 mm pitch, no marks."""
    from substrate import Design

    fields = dict(name="pkg", dimple_diameter_mm=1.0, subtended_angle_deg=70.0, pitch_mm=1.05,
                  size_mm=(8.0, 8.4), margin_mm=1.0, base_thickness_mm=2.0, fiducial_kind="none")
    fields.update(kw)
    return Design(**fields)


@pytest.fixture(scope="session")
def small_design():
    """``small_design(**changes)``: an 8 x 8.4 mm plate of 1 mm, 70 deg caps at 1.05 mm."""
    return _small_design


@pytest.fixture(scope="session")
def package(tmp_path_factory):
    """Centres, height maps and the spec sheet of the small design, as the build runs them."""
    from substrate.pipeline import BuildContext, BuildOptions
    from substrate.pipeline.stages import stage_centers, stage_heightmaps, stage_spec_sheet

    out = tmp_path_factory.mktemp("pkg")
    ctx = BuildContext(design=_small_design(), out_dir=out,
                       options=BuildOptions(heightmap_pixel_um=20.0))
    ctx.extra["fiducials"] = [
        {"id": "F1", "kind": "cross", "x_mm": 0.5, "y_mm": 0.5, "size_mm": 0.4},
        {"id": "F2", "kind": "cross", "x_mm": 7.5, "y_mm": 0.5, "size_mm": 0.4},
    ]
    for fn in (stage_centers, stage_heightmaps, stage_spec_sheet):
        fn(ctx)
    return ctx


#: the small plate of the build tests: 1 mm, 70 deg caps on 16 x 14 mm, no marks
SMALL_BUILD_ARGS = ("--preset", "1.0mm", "--size", "16x14", "--margin", "4",
                    "--fiducial-kind", "none")


def _shared_root(tmp_path_factory) -> Path:
    """A folder all the test processes of this run share: under pytest-xdist the parent of
    each worker's temporary folder (made anew for every run), else this process's own."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def made_once(tmp_path_factory):
    """``made_once(name, make)``: the folder ``make(folder)`` made, once a run: the first
    test process to ask runs it under a file lock, the others wait and read the folder
    (under pytest-xdist a module's tests can land on both processes). Read it only."""

    def get(name: str, make) -> Path:
        root = _shared_root(tmp_path_factory)
        folder, done = root / name, root / f"{name}.done"
        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed
            if not done.exists():
                shutil.rmtree(folder, ignore_errors=True)  # what a failed maker left
                make(folder)
                done.touch()
        return folder

    return get


@pytest.fixture(scope="session")
def small_build(made_once) -> Path:
    """The folder of ``substrate build SMALL_BUILD_ARGS`` (every format, both polarities),
    built once a run (``made_once``). Read it only; copy it (``small_build_copy``) to change
    anything."""
    from substrate.cli import main

    def make(out: Path) -> None:
        assert main(["build", *SMALL_BUILD_ARGS, "--out", str(out)]) == 0

    return made_once("small-build", make)


@pytest.fixture
def small_build_copy(small_build, tmp_path) -> Path:
    """A copy of ``small_build`` in this test's own folder (``tmp_path / "o"``), to change."""
    return Path(shutil.copytree(small_build, tmp_path / "o"))


#: render at 1270 dpi: >= 1200 dpi and exactly 50 px/mm, so a 50 mm page is 2500 px
DPI = 1270


def _render(pdf_path, dpi=DPI):
    """Grey PDFium raster as darkness in [0, 1], and the page size in mm from the PDF."""
    pdfium = pytest.importorskip("pypdfium2")
    doc = pdfium.PdfDocument(str(pdf_path))
    try:
        page = doc[0]
        w_pt, h_pt = page.get_size()
        n = round(w_pt * dpi / 72)
        # a hair under n / w_pt so PDFium's bitmap is n pixels wide, not n + 1 (it rounds up
        # and stretches the page over the whole bitmap)
        bitmap = page.render(scale=n / w_pt * (1 - 1e-6), grayscale=True)
        a = bitmap.to_numpy()
        page.close()
    finally:
        doc.close()
    a = a[..., 0] if a.ndim == 3 else a
    return 1.0 - a.astype(float) / 255.0, (w_pt / 72 * 25.4, h_pt / 72 * 25.4)


@pytest.fixture
def render():
    """``render(pdf_path, dpi=1270)``: (darkness raster, page size in mm) by PDFium."""
    return _render


def _read_step(path):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GeomAbs import GeomAbs_Sphere
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    r = STEPControl_Reader()
    assert r.ReadFile(str(path)) == IFSelect_RetDone
    r.TransferRoots()
    shape = r.OneShape()
    out = {"solids": 0, "spheres": [], "faces": 0}
    ex = TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        out["solids"] += 1
        ex.Next()
    out["valid"] = BRepCheck_Analyzer(shape).IsValid()
    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g)
    out["volume"] = g.Mass()
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out["faces"] += 1
        a = BRepAdaptor_Surface(TopoDS.Face_s(ex.Current()))
        if a.GetType() == GeomAbs_Sphere:
            out["spheres"].append(a.Sphere().Radius())
            c = a.Sphere().Location()
            out.setdefault("sphere_centers", []).append((c.X(), c.Y(), c.Z()))
        ex.Next()
    m = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, m)
    out["edge_face_counts"] = sorted({m.FindFromIndex(i).Size() for i in range(1, m.Extent() + 1)})
    return out


@pytest.fixture(scope="session")
def read_step():
    """``read_step(path)``: solids, validity, volume, spheres (radii and centres), faces and
    the number of faces on each edge (2 everywhere: closed), read back by OCC."""
    return _read_step


_HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@pytest.fixture(autouse=True)
def _signal_handlers_unchanged():
    """A test leaves the process's signal handlers and unraisable hook as it found them: a
    handler left behind (Ctrl-C ignored or held) would make a later test of the interrupt
    paths fail in its place, in whichever test process runs it next."""
    before = {s: signal.getsignal(s) for s in _HANDLED}
    hook = sys.unraisablehook
    yield
    after = {s: signal.getsignal(s) for s in _HANDLED}
    changed = {signal.Signals(s).name: (before[s], after[s]) for s in _HANDLED
               if after[s] is not before[s]}
    for s in _HANDLED:
        signal.signal(s, before[s])
    left_hook = sys.unraisablehook is not hook
    sys.unraisablehook = hook
    assert not changed and not left_hook, f"left behind: {changed or 'sys.unraisablehook'}"
