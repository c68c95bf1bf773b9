"""How FreeCAD imports the instanced master STEP (``<name>_master_instanced.step``): crash or
not, seconds, objects and solids, for the default design, a 15 mm coupon of the 2.3 mm preset
and an A4 sheet, against baselines measured in the same run.

Each file is imported in a fresh FreeCAD process with a private, empty user configuration
(``FREECAD_USER_HOME`` in the work folder: FreeCAD's own defaults, as on a fresh install; the
preferences of the machine's user are neither read nor changed), three ways:

* ``Import.insert(path, doc)``: the App module's importer, what ``FreeCADCmd``, macros and
  scripts call (``FreeCAD.insert`` of a ``.step`` without the GUI);
* ``Import.insert(path, doc, merge=False)``: the same without the "merge compound" default;
* ``ImportGui.insert(path, doc)``: what File > Import calls in the GUI (the GUI swaps the STEP
  importer for this one), run in ``freecad`` under ``xvfb-run`` when that is installed.

Baselines in the same run: OCC's XDE reader (``STEPCAFControl_Reader``, the reader under all
three) on the same file, FreeCAD on the default's single-solid master (``write_step``), and
reference files that no code of ours wrote, which tell FreeCAD's handling of any assembly
from that of our file (``--skip-reference`` leaves them out):

* ``occ-3part``: the smallest assembly OCC's own ``STEPCAFControl_Writer`` writes (a box and
  two placed spheres), and ``occ-plain``: two placed spheres without colours, names, layers
  or properties (the writer's modes off);
* ``freecad-asm``: an assembly FreeCAD 0.20 wrote itself (``Import.export`` of an
  ``App::Part`` holding a box and two ``App::Link`` of one sphere), ``freecad-part``: an
  ``App::Part`` of two plain features, and ``freecad-compound``: one ``Part::Feature``
  holding a compound of three solids (no assembly: the control that imports);
* ``cq-assembly``: cadquery's ``Assembly.save`` and ``cq-stepmeta``: its ``exportStepMeta``;
* ``two-roots``: two solids as two root products and no assembly at all.

Why ``Import.insert`` crashes (FreeCAD 0.20.2, ``src/Mod/Import/App/AppImportPy.cpp`` and
``ImportOCAF2.cpp``): the App module's importer records every ``Part::Feature`` it creates in
``ImportOCAFExt::partColors`` (``createObject`` calls ``applyFaceColors`` on each one, whether
the file has colours or not). With "merge compound" on (``ReadShapeCompoundMode``, set true
by the Import module's ``Init.py`` on a fresh install), ``loadShapes`` folds a result that is
not a single ``Part::Feature`` (an assembly, or more than one root shape) into one new feature
and removes the objects it made; the importer then walks ``partColors`` and calls
``getPyObject()`` on the removed features: a use after free (gdb: SIGSEGV at a virtual call
inside ``Import::Module::importer``, after the progress bar reached 100 %). So the rule is
the file's import result, not its entities: one ``Part::Feature`` (a single solid or a plain
compound) survives, anything else crashes. The GUI's ``ImportGui`` applies the colours to the
GUI's File > Import (``ImportGui.insert``) did not crash on any file here; ``merge=False``
never folds.

Our instanced master avoids it (``step_cell._occurrence_colour``): its top product holds the
master assembly as one occurrence with a colour of its own, which FreeCAD wraps in a
``Part::Compound2`` (a ``Part::Feature``) and collapses the one-component top to; nothing is
folded. The reference rows ``the same as one occurrence`` (crashes) and ``the same,
occurrence coloured`` (opens) show that it is the colour that does it.
FreeCAD is never needed by the test suite; this is a benchmark.

    apt-get install -y freecad xvfb        # Debian's FreeCAD 0.20.2; xvfb for the GUI path
    .venv/bin/python bench/bench_freecad.py                     # about 5 minutes
    .venv/bin/python bench/bench_freecad.py --cases default --skip-single --skip-gui
    .venv/bin/python bench/bench_freecad.py --cases "" --skip-single   # reference files only
    .venv/bin/python bench/bench_freecad.py --cases wafer-150 --skip-single   # 80 row lengths
    .venv/bin/python bench/bench_freecad.py --json /tmp/bench_freecad.json
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: runs inside FreeCAD's own Python (freecadcmd, or freecad under Xvfb): import one file,
#: write what came in to FC_OUT as JSON
_FC_WORKER = r'''
import json, os, time
import FreeCAD
out = os.environ["FC_OUT"]
res = {"version": ".".join(FreeCAD.Version()[:3])}
with open(out + ".start", "w") as fh:  # the version, in case the import kills the process
    json.dump(res, fh)
try:
    doc = FreeCAD.newDocument()
    kw = json.loads(os.environ.get("FC_KW", "{}"))
    if os.environ["FC_HOW"] == "gui":
        import ImportGui as mod
    else:
        import Import as mod
    t = time.perf_counter()
    mod.insert(os.environ["FC_PATH"], doc.Name, **kw)
    res["seconds"] = time.perf_counter() - t
    kinds = {}
    for o in doc.Objects:
        kinds[o.TypeId] = kinds.get(o.TypeId, 0) + 1
    res["objects"] = len(doc.Objects)
    res["kinds"] = kinds
    res["solids"] = sum(len(o.Shape.Solids) for o in doc.RootObjects
                        if hasattr(o, "Shape") and not o.Shape.isNull())
    res["ok"] = True
except Exception as e:  # noqa: BLE001 - reported, not raised
    res["ok"] = False
    res["error"] = repr(e)
with open(out, "w") as fh:
    json.dump(res, fh)
os._exit(0)
'''


def _occ_worker(path: str) -> None:
    """Print OCC's XDE read of ``path`` as JSON: seconds, free shapes, leaf occurrences."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    t = time.perf_counter()
    r = STEPCAFControl_Reader()
    r.SetNameMode(True)
    ok = r.ReadFile(path) == IFSelect_RetDone and r.Transfer(doc)
    dt = time.perf_counter() - t
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    free = TDF_LabelSequence()
    tool.GetFreeShapes(free)

    def leaves(label) -> int:
        if not XCAFDoc_ShapeTool.IsAssembly_s(label):
            return 1
        comps, n = TDF_LabelSequence(), 0
        XCAFDoc_ShapeTool.GetComponents_s(label, comps, False)
        for i in range(1, comps.Length() + 1):
            ref = TDF_Label()
            XCAFDoc_ShapeTool.GetReferredShape_s(comps.Value(i), ref)
            n += leaves(ref)
        return n

    n = sum(leaves(free.Value(i)) for i in range(1, free.Length() + 1))
    print(json.dumps({"ok": bool(ok), "seconds": dt, "free": free.Length(), "solids": n}))


def occ_open(path: Path, timeout: float) -> dict:
    try:
        p = subprocess.run([sys.executable, __file__, "--occ-worker", str(path)],
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"ok": False, "timed_out": True}
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    return json.loads(line[-1]) if line else {"ok": False, "error": p.stderr[-300:]}


def freecad_import(path: Path, how: str, work: Path, timeout: float, kw: dict | None = None
                   ) -> dict:
    """Import ``path`` in a fresh FreeCAD with a fresh user configuration; ``crash`` when the
    process died on a signal (or printed FreeCAD's SIGSEGV notice) without a result."""
    home = Path(tempfile.mkdtemp(prefix="fchome-", dir=work))
    out = work / f"fc-{os.getpid()}-{time.perf_counter_ns()}.json"
    worker = work / "fc_worker.py"
    worker.write_text(_FC_WORKER)
    env = {**os.environ, "FREECAD_USER_HOME": str(home), "FC_OUT": str(out),
           "FC_PATH": str(path), "FC_HOW": how, "FC_KW": json.dumps(kw or {}),
           "QTWEBENGINE_DISABLE_SANDBOX": "1"}
    if how == "gui":
        cmd = ["xvfb-run", "-a", "freecad", str(worker)]
    else:
        cmd = ["freecadcmd", str(worker)]
    t = time.perf_counter()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, errors="replace",
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"ok": False, "timed_out": True, "crash": False, "wall_s": timeout}
    finally:
        shutil.rmtree(home, ignore_errors=True)
    wall = time.perf_counter() - t
    start = Path(str(out) + ".start")
    res = json.loads(start.read_text()) if start.exists() else {}
    res.update(json.loads(out.read_text()) if out.exists() else {"ok": False})
    out.unlink(missing_ok=True)
    start.unlink(missing_ok=True)
    segv = "SIGSEGV" in (p.stdout + p.stderr) or p.returncode in (-11, 139)
    res.update(wall_s=wall, returncode=p.returncode, crash=bool(segv and "seconds" not in res))
    return res


def occ_reference_assembly(path: Path, wrap: str = "") -> Path:
    """The smallest assembly OCC's own STEPCAFControl_Writer writes: a box and two placed
    occurrences of one sphere part (to tell FreeCAD's handling of any assembly from ours).
    ``wrap="plain"`` puts it as the one occurrence of a top assembly, ``wrap="coloured"``
    gives that occurrence a surface colour of its own (the form of our instanced master)."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    top = tool.NewShape()
    box = tool.AddShape(BRepPrimAPI_MakeBox(5.0, 5.0, 1.0).Shape(), False)
    ball = tool.AddShape(BRepPrimAPI_MakeSphere(0.5).Shape(), False)
    for x, y, z, part in ((0, 0, 0, box), (1, 1, 1, ball), (3, 1, 1, ball)):
        t = gp_Trsf()
        t.SetTranslation(gp_Vec(x, y, z))
        tool.AddComponent(top, part, TopLoc_Location(t))
    if wrap:
        from OCP.Quantity import Quantity_Color, Quantity_TOC_RGB
        from OCP.XCAFDoc import XCAFDoc_ColorSurf

        outer = tool.NewShape()
        occurrence = tool.AddComponent(outer, top, TopLoc_Location())
        if wrap == "coloured":
            XCAFDoc_DocumentTool.ColorTool_s(doc.Main()).SetColor(
                occurrence, Quantity_Color(0.5, 0.5, 0.55, Quantity_TOC_RGB), XCAFDoc_ColorSurf)
    tool.UpdateAssemblies()
    w = STEPCAFControl_Writer()
    w.Transfer(doc, STEPControl_AsIs)
    w.Write(str(path))
    return path


def occ_plain_assembly(path: Path) -> Path:
    """Two placed occurrences of one sphere part, written by OCC's XDE writer with colours,
    names, layers and properties off: an assembly and nothing else."""
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    top = tool.NewShape()
    ball = tool.AddShape(BRepPrimAPI_MakeSphere(0.5).Shape(), False)
    for x in (1.0, 3.0):
        t = gp_Trsf()
        t.SetTranslation(gp_Vec(x, 1.0, 1.0))
        tool.AddComponent(top, ball, TopLoc_Location(t))
    tool.UpdateAssemblies()
    w = STEPCAFControl_Writer()
    for mode in (w.SetColorMode, w.SetNameMode, w.SetLayerMode, w.SetPropsMode):
        mode(False)
    w.Transfer(doc, STEPControl_AsIs)
    w.Write(str(path))
    return path


def two_roots(path: Path) -> Path:
    """Two solids transferred as two roots by OCC's plain STEPControl_Writer: two products,
    no assembly, no instance."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    t = gp_Trsf()
    t.SetTranslation(gp_Vec(1.0, 1.0, 1.0))
    ball = BRepBuilderAPI_Transform(BRepPrimAPI_MakeSphere(0.5).Shape(), t, True).Shape()
    w = STEPControl_Writer()
    w.Transfer(BRepPrimAPI_MakeBox(5.0, 5.0, 1.0).Shape(), STEPControl_AsIs)
    w.Transfer(ball, STEPControl_AsIs)
    w.Write(str(path))
    return path


def cadquery_assemblies(work: Path) -> list[tuple[str, Path, int]]:
    """A plate and two placed copies of one sphere through cadquery's Assembly.save and its
    exportStepMeta (colours and names as cadquery writes them)."""
    import warnings

    import cadquery as cq
    from cadquery.occ_impl.exporters.assembly import exportStepMeta

    asm = cq.Assembly(name="top")
    asm.add(cq.Workplane().box(5, 5, 1), name="plate", color=cq.Color("gray"))
    ball = cq.Workplane().sphere(0.5)
    for i, x in enumerate((1.0, 3.0)):
        asm.add(ball, name=f"cap{i}", loc=cq.Location((x, 1.0, 1.0)), color=cq.Color("red"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        asm.save(str(work / "cq_assembly.step"))
    exportStepMeta(asm, str(work / "cq_stepmeta.step"))
    return [("cadquery Assembly.save", work / "cq_assembly.step", 3),
            ("cadquery exportStepMeta", work / "cq_stepmeta.step", 3)]


#: runs in freecadcmd: FreeCAD writes three STEP files itself (Import.export)
_FC_WRITER = r'''
import os
import FreeCAD, Import, Part
out = os.environ["FC_DIR"]
doc = FreeCAD.newDocument("w")
box = doc.addObject("Part::Box", "plate"); box.Length = 5; box.Width = 5; box.Height = 1
ball = doc.addObject("Part::Sphere", "cap"); ball.Radius = 0.5
part = doc.addObject("App::Part", "assembly")
part.addObject(box)
for i, x in enumerate((1, 3)):
    link = doc.addObject("App::Link", "cap%d" % i)
    link.setLink(ball)
    link.Placement.Base = FreeCAD.Vector(x, 1, 1)
    part.addObject(link)
doc.recompute()
Import.export([part], os.path.join(out, "freecad_asm.step"))
plain = doc.addObject("App::Part", "plain")
b2 = doc.addObject("Part::Box", "plate2"); b2.Length = 5; b2.Width = 5; b2.Height = 1
s2 = doc.addObject("Part::Sphere", "ball2"); s2.Radius = 0.5
s2.Placement.Base = FreeCAD.Vector(1, 1, 1)
plain.addObject(b2); plain.addObject(s2)
doc.recompute()
Import.export([plain], os.path.join(out, "freecad_part.step"))
f = doc.addObject("Part::Feature", "compound")
f.Shape = Part.makeCompound([Part.makeBox(5, 5, 1),
                             Part.makeSphere(0.5, FreeCAD.Vector(1, 1, 1)),
                             Part.makeSphere(0.5, FreeCAD.Vector(3, 1, 1))])
doc.recompute()
Import.export([f], os.path.join(out, "freecad_compound.step"))
os._exit(0)
'''


def freecad_written(work: Path) -> list[tuple[str, Path, int]]:
    """Three STEP files FreeCAD writes itself: an App::Part with a box and two links of one
    sphere, an App::Part of two plain features, one feature holding a compound."""
    script = work / "fc_writer.py"
    script.write_text(_FC_WRITER)
    home = Path(tempfile.mkdtemp(prefix="fchome-", dir=work))
    try:
        subprocess.run(["freecadcmd", str(script)], capture_output=True, timeout=300,
                       env={**os.environ, "FREECAD_USER_HOME": str(home), "FC_DIR": str(work)})
    finally:
        shutil.rmtree(home, ignore_errors=True)
    out = [("FreeCAD-written assembly", work / "freecad_asm.step", 3),
           ("FreeCAD-written App::Part", work / "freecad_part.step", 2),
           ("FreeCAD-written compound", work / "freecad_compound.step", 3)]
    return [o for o in out if o[1].exists()]


def reference_files(work: Path) -> list[tuple[str, Path, int]]:
    """(label, path, solids expected) of the files no code of ours wrote."""
    return [("OCC's own 3-part assembly", occ_reference_assembly(work / "occ_asm.step"), 3),
            ("the same as one occurrence", occ_reference_assembly(work / "occ_wrap.step",
                                                                  "plain"), 3),
            ("the same, occurrence coloured", occ_reference_assembly(
                work / "occ_wrap_col.step", "coloured"), 3),
            ("OCC assembly, no colour/name", occ_plain_assembly(work / "occ_plain.step"), 2),
            ("two roots, no assembly", two_roots(work / "two_roots.step"), 2),
            *freecad_written(work), *cadquery_assemblies(work)]


def _designs(names: list[str]):
    from substrate import preset

    table = {
        "default": lambda: preset("1.0mm"),
        "coupon-2.3mm-15": lambda: preset("2.3mm").replace(size_mm=(15.0, 15.0),
                                                           name="coupon-2.3mm-15"),
        "A4": lambda: preset("1.0mm").replace(size_mm=(210.0, 297.0), name="a4"),
        # not in the default set: many row lengths (80) on a round plate
        "wafer-150": lambda: preset("1.0mm").replace(
            name="wafer-150", outline={"shape": "wafer", "diameter_mm": 150}, margin_mm=3.0),
    }
    return [(n, table[n]()) for n in names]


_HEAD = (f"  {'file':<30} {'MB':>6}  {'importer path':<32} {'exit':>5} {'crash':<5} "
         f"{'wall s':>7} {'import s':>8} {'objects':>7} {'solids':>7}  result")


def _row(label: str, size: float, how: str, r: dict, want: int) -> str:
    """One line of the table: file, importer path, exit code (the signal as -N), crash,
    wall seconds of the process, seconds inside the import call, objects, solids."""
    if r.get("timed_out"):
        got = "timed out"
    elif r.get("crash"):
        got = "CRASH (SIGSEGV)"
    elif not r.get("ok"):
        got = f"failed: {r.get('error', '?')[:50]}"
    else:
        got = "ok" if r.get("solids") == want else f"expected {want} solids"
    rc = r.get("returncode", "-")
    sec = f"{r['seconds']:8.2f}" if "seconds" in r else f"{'-':>8}"
    return (f"  {label:<30} {size:6.2f}  {how:<32} {rc!s:>5} "
            f"{'yes' if r.get('crash') else 'no':<5} {r.get('wall_s', float('nan')):7.1f} "
            f"{sec} {r.get('objects', '-')!s:>7} {r.get('solids', '-')!s:>7}  {got}")


def _occ_row(label: str, size: float, occ: dict) -> str:
    sec = occ.get("seconds", float("nan"))
    return (f"  {label:<30} {size:6.2f}  {'OCC STEPCAFControl_Reader':<32} {'0':>5} "
            f"{'no':<5} {'-':>7} {sec:8.2f} {occ.get('free', '-')!s:>7} "
            f"{occ.get('solids', '-')!s:>7}  leaf shapes (baseline)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="default,coupon-2.3mm-15,A4")
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--skip-single", action="store_true",
                    help="skip the baseline of FreeCAD on the default's single solid (~40 s)")
    ap.add_argument("--skip-gui", action="store_true", help="skip ImportGui under xvfb-run")
    ap.add_argument("--skip-reference", action="store_true",
                    help="skip the files no code of ours wrote (OCC, FreeCAD, cadquery)")
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args(argv)
    if not shutil.which("freecadcmd"):
        print("freecadcmd not found: apt-get install -y freecad", file=sys.stderr)
        return 2
    gui = not a.skip_gui and shutil.which("xvfb-run") and shutil.which("freecad")
    from substrate.export.step import write_step
    from substrate.export.step_cell import write_instanced_step

    work = Path(a.workdir or tempfile.mkdtemp(prefix="bench-freecad-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"FreeCAD import of the instanced master, python {sys.version.split()[0]}, "
          f"{os.cpu_count()} cpus, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    hows = [("Import.insert (defaults)", "app", None),
            ("Import.insert merge=False", "app", {"merge": False})]
    if gui:
        hows.append(("ImportGui.insert (File>Import)", "gui", None))
    results, version = [], "?"
    files = []
    for name, d in _designs([c for c in a.cases.split(",") if c]):
        p, meta = write_instanced_step(d, work / f"{d.name}_master_instanced.step")
        files.append((f"{name} instanced", p, meta["instances"] + 1, meta))
    if not a.skip_reference:
        files += [(label, p, want, {}) for label, p, want in reference_files(work)]
    if not a.skip_single:
        d = _designs(["default"])[0][1]
        p, _ = write_step(d, work / f"{d.name}_master.step", polarity="master")
        files.append(("default single solid", p, 1, {}))
    lines = []
    print(_HEAD, flush=True)
    for label, p, want, meta in files:
        size = p.stat().st_size / 1e6
        occ = occ_open(p, a.timeout)
        rec = {"file": label, "path": str(p), "mb": size, "solids_expected": want,
               "occ_xde": occ, **{k: v for k, v in meta.items() if k != "frame"}}
        lines.append(_occ_row(label, size, occ))
        print(lines[-1], flush=True)
        for how_label, how, kw in hows:
            if label.endswith("single solid") and kw:
                continue  # a single solid is not an assembly: merge does not apply
            r = freecad_import(p, how, work, a.timeout, kw)
            version = r.get("version", version)
            rec[how_label] = r
            lines.append(_row(label, size, how_label, r, want))
            print(lines[-1], flush=True)
        results.append(rec)
    print(f"\nFreeCAD {version}; exit: the process's exit code (-11: killed by SIGSEGV; "
          "FreeCAD's own handler may exit 1 or 139 after printing it); objects: FreeCAD "
          "document objects (OCC: free shapes)")
    print(_HEAD)
    print("\n".join(lines))
    print(f"  load average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"files in {work}")
    if a.json:
        a.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--occ-worker":
        _occ_worker(sys.argv[2])
        sys.exit(0)
    sys.exit(main())
