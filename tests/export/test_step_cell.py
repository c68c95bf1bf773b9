"""The fast-opening CAD forms of the master, read back with OCC: the unit cell is one valid
solid of the cap volume (formula), the instanced master holds the plate and one cap per
lattice site (independent hex block) and the volume of plate, caps and marks (formulas);
the lattice table lists the same sites."""

import math

import numpy as np
import pytest

from substrate import preset
from substrate.export.step_cell import write_cell_step, write_instanced_step, write_lattice_table


def test_unit_cell_is_one_cap(tmp_path, read_step, cap):
    d = preset("1.0mm")
    p, meta = write_cell_step(d, tmp_path / "cell.step")
    r = read_step(p)
    assert r["solids"] == 1 and r["valid"] and r["edge_face_counts"] == [2]
    assert r["spheres"] == [pytest.approx(cap.r_mm, abs=1e-10)]  # 10 decimals in the file
    v = math.pi * cap.h_mm**2 * (3 * cap.r_mm - cap.h_mm) / 3
    assert r["volume"] == pytest.approx(v, rel=1e-4)
    assert r["sphere_centers"][0] == pytest.approx((0.0, 0.0, cap.h_mm - cap.r_mm), abs=1e-10)


def _instance_origins(path):
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    r = STEPControl_Reader()
    assert r.ReadFile(str(path)) == IFSelect_RetDone
    r.TransferRoots()
    ex = TopExp_Explorer(r.OneShape(), TopAbs_SOLID)
    out = []
    while ex.More():
        t = ex.Current().Location().Transformation().TranslationPart()
        out.append((t.X(), t.Y(), t.Z()))
        ex.Next()
    return np.array(out)


@pytest.mark.parametrize("kind", ["none", pytest.param("cross", marks=pytest.mark.slow)])
def test_instanced_master_is_the_plate_and_one_cap_per_site(tmp_path, read_step, hex_centres,
                                                     small_design, kind, cap):
    d = small_design(fiducial_kind=kind, **({} if kind == "none" else
                                            {"size_mm": (34.0, 32.0), "margin_mm": 12.0}))
    asm, meta = write_instanced_step(d, tmp_path / "a.step")
    ra = read_step(asm)
    n = len(hex_centres(d))
    assert meta["instances"] == n and ra["solids"] == n + 1 and ra["valid"]
    assert len(ra["spheres"]) == n
    w, h = d.size_mm
    cap_v = math.pi * cap.h_mm**2 * (3 * cap.r_mm - cap.h_mm) / 3
    # four crosses (two s x 0.2 s bars) and six combs of 41 bars 0.1 x 0.6 mm, one 0.3 longer
    s = d.fiducial_size_mm
    marks = 0.0 if kind == "none" else 4 * (0.4 * s * s - 0.04 * s * s) + 6 * (41 * 0.06 + 0.03)
    want = w * h * 2.0 + n * cap_v + marks * d.fiducial_height_mm
    assert ra["volume"] == pytest.approx(want, rel=1e-6)
    c = hex_centres(d)
    want = np.column_stack([d.size_mm[0] - c[:, 0], c[:, 1], np.full(n, 2.0)])
    got = _instance_origins(asm)
    got = got[np.abs(got).sum(axis=1) > 0]  # the plate sits at the origin
    assert len(got) == n
    assert np.abs(np.sort(got, axis=0) - np.sort(want, axis=0)).max() < 1e-9


def test_lattice_table_lists_the_sites(tmp_path, small_design, hex_centres):
    d = small_design()
    p = write_lattice_table(d, tmp_path / "l.csv", "cell.step")
    lines = [ln for ln in p.read_text().splitlines() if not ln.startswith("#")]
    assert lines[0] == "index,x_mm,y_mm,z_mm"
    xy = np.array([[float(v) for v in ln.split(",")[1:3]] for ln in lines[1:]])
    c = hex_centres(d)
    want = np.column_stack([d.size_mm[0] - c[:, 0], c[:, 1]])
    assert {tuple(np.round(q, 6)) for q in xy} == {tuple(np.round(q, 6)) for q in want}


# -- the instanced master as an assembly, read by OCC's XDE reader (FreeCAD's) ---------------
def _xcaf_tree(path):
    """Read ``path`` with STEPCAFControl_Reader into an XCAF document: the free shapes' names
    and, for each leaf occurrence under the one free assembly, (part name, part label tag,
    composed translation), plus each assembly's (components, leaves) by name and the part
    shapes."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    r = STEPCAFControl_Reader()
    r.SetNameMode(True)
    assert r.ReadFile(str(path)) == IFSelect_RetDone
    assert r.Transfer(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())

    def name(label):
        a = TDataStd_Name()
        return a.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), a) else ""

    free = TDF_LabelSequence()
    tool.GetFreeShapes(free)
    out = {"free": [name(free.Value(i)) for i in range(1, free.Length() + 1)], "leaves": [],
           "assemblies": {}, "shapes": {}}

    def walk(label, loc):
        """Record the leaves under ``label``; returns how many there are."""
        comps, n = TDF_LabelSequence(), 0
        XCAFDoc_ShapeTool.GetComponents_s(label, comps, False)
        for i in range(1, comps.Length() + 1):
            c, ref = comps.Value(i), TDF_Label()
            assert XCAFDoc_ShapeTool.GetReferredShape_s(c, ref)
            at = loc.Multiplied(XCAFDoc_ShapeTool.GetLocation_s(c))
            if XCAFDoc_ShapeTool.IsAssembly_s(ref):
                n += walk(ref, at)
                continue
            n += 1
            t = at.Transformation().TranslationPart()
            out["leaves"].append((name(ref), ref.Tag(), (t.X(), t.Y(), t.Z())))
            out["shapes"][name(ref)] = XCAFDoc_ShapeTool.GetShape_s(ref)
        out["assemblies"][name(label)] = (comps.Length(), n)  # direct components, leaves
        return n

    top = free.Value(1)
    out["top_is_assembly"] = XCAFDoc_ShapeTool.IsAssembly_s(top)
    walk(top, TopLoc_Location())
    # surface colours (linear RGB, as OCC holds them) of the top, of each of its direct
    # components (occurrences) and of the shapes they refer to
    from OCP.Quantity import Quantity_Color
    from OCP.XCAFDoc import XCAFDoc_ColorSurf, XCAFDoc_ColorTool

    def colour(label):
        c = Quantity_Color()
        ok = XCAFDoc_ColorTool.GetColor_s(label, XCAFDoc_ColorSurf, c)
        return (c.Red(), c.Green(), c.Blue()) if ok else None

    comps = TDF_LabelSequence()
    XCAFDoc_ShapeTool.GetComponents_s(top, comps, False)
    refs = [TDF_Label() for _ in range(comps.Length())]
    for i, ref in enumerate(refs):
        XCAFDoc_ShapeTool.GetReferredShape_s(comps.Value(i + 1), ref)
    out["colours"] = {"top": colour(top),
                      "occurrences": [colour(comps.Value(i + 1)) for i in range(len(refs))],
                      "referred": [colour(ref) for ref in refs]}
    return out


def _shape_facts(shape):
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GeomAbs import GeomAbs_Sphere
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_FACE, TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    solids, spheres = 0, []
    ex = TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        solids += 1
        ex.Next()
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        a = BRepAdaptor_Surface(TopoDS.Face_s(ex.Current()))
        if a.GetType() == GeomAbs_Sphere:
            spheres.append(a.Sphere().Radius())
        ex.Next()
    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g)
    return {"solids": solids, "spheres": spheres, "volume": g.Mass(),
            "valid": BRepCheck_Analyzer(shape).IsValid()}


@pytest.mark.parametrize(("angle", "runs"), [(0, False), (90, False), (0, True)])
def test_instanced_master_is_an_assembly_of_one_cap_part_on_the_lattice(
        tmp_path, small_design, hex_centres, cap, angle, runs, monkeypatch):
    """What an XDE importer (FreeCAD's, OCC's) builds: one free assembly holding the plate
    once and a row sub-assembly per lattice row, every leaf a placement of the same cap part,
    at the lattice sites in the master frame (x = W - x), on the plate top."""
    from substrate.export import step_cell

    if runs:  # rows built from runs of 2**k caps, as for plates with many row lengths
        monkeypatch.setattr(step_cell, "DIRECT_OCCURRENCES", 0)
    d = small_design(lattice_angle_deg=angle)
    p, meta = write_instanced_step(d, tmp_path / "a.step")
    tree = _xcaf_tree(p)
    c = hex_centres(d) if angle == 0 else d.lattice.centers
    n = len(c)
    assert tree["free"] == [f"{d.name}_master_instanced"] and tree["top_is_assembly"]
    names = [leaf[0] for leaf in tree["leaves"]]
    assert names.count("plate") == 1 and names.count("cap") == n and len(names) == n + 1
    assert len({leaf[1] for leaf in tree["leaves"] if leaf[0] == "cap"}) == 1  # one cap part
    # rows: one sub-assembly occurrence per lattice row (rows along x at 0 deg, along y at 90)
    across = 1 if angle == 0 else 0
    n_rows = len(np.unique(np.round(c[:, across], 6)))
    asm = tree["assemblies"]
    assert asm[f"{d.name}_master_instanced"] == (1, n + 1)  # the master, once
    assert asm[f"{d.name}_master"] == (n_rows + 1, n + 1)  # the rows and the plate
    rows = {k: v for k, v in asm.items() if k.startswith("row of")}
    _, per_row = np.unique(np.round(c[:, across], 6), return_counts=True)
    assert {f"row of {m} caps" for m in per_row} == set(rows)
    # a row of m caps holds them, or a run of 2**k caps per binary digit of m, each run two
    # of the one below
    assert all(leaves == int(k.split()[2]) and comps == (bin(leaves).count("1") if runs
                                                         else leaves)
               for k, (comps, leaves) in rows.items())
    run_asm = {k: v for k, v in asm.items() if k.startswith("run of")}
    assert bool(run_asm) == runs and all(v == (2, int(k.split()[2])) for k, v in run_asm.items())
    got = np.array([leaf[2] for leaf in tree["leaves"] if leaf[0] == "cap"])
    want = np.column_stack([d.size_mm[0] - c[:, 0], c[:, 1], np.full(n, d.base_thickness_mm)])
    key = lambda a: a[np.lexsort((np.round(a[:, 1], 6), np.round(a[:, 0], 6)))]  # noqa: E731
    assert np.abs(key(got) - key(want)).max() < 1e-9
    plate_at = [leaf[2] for leaf in tree["leaves"] if leaf[0] == "plate"][0]
    assert plate_at == (0.0, 0.0, 0.0)
    capf, platef = _shape_facts(tree["shapes"]["cap"]), _shape_facts(tree["shapes"]["plate"])
    assert capf["valid"] and capf["solids"] == 1
    assert capf["spheres"] == [pytest.approx(cap.r_mm, abs=1e-10)]
    # OCC integrates the lone two-face cap to about 1e-5 (as for the unit cell above)
    assert capf["volume"] == pytest.approx(math.pi * cap.h_mm**2 * (3 * cap.r_mm - cap.h_mm) / 3,
                                           rel=1e-4)
    w, h = d.size_mm
    assert platef["valid"] and platef["solids"] == 1 and platef["spheres"] == []
    assert platef["volume"] == pytest.approx(w * h * d.base_thickness_mm, rel=1e-9)


@pytest.mark.parametrize("runs", [False, True])
def test_instanced_master_text_is_a_product_structure_and_says_mirrored(tmp_path, small_design,
                                                                       hex_centres, runs,
                                                                       monkeypatch):
    """Entity counts from an independent hex block; the header and top product say the
    frame; the same design gives the same bytes."""
    from substrate.export import step_cell

    if runs:
        monkeypatch.setattr(step_cell, "DIRECT_OCCURRENCES", 0)
    d = small_design()
    p, meta = write_instanced_step(d, tmp_path / "a.step")
    text = p.read_text()
    c = hex_centres(d)
    _, per_row = np.unique(np.round(c[:, 1], 6), return_counts=True)
    assert meta["rows"] == len(per_row) and meta["instances"] == len(c)
    assert "MAPPED_ITEM" not in text and "REPRESENTATION_MAP" not in text
    # occurrences: each row in the top and the plate; the caps of each row product (one per
    # row length), or with runs: two in each run of 2**k caps (k >= 1, up to the longest
    # row) and one run per binary digit of each row length
    lengths = set(per_row.tolist())
    if runs:
        occ = 2 * int(np.log2(per_row.max())) + sum(bin(m).count("1") for m in lengths)
    else:
        occ = sum(lengths)
    occ += len(per_row) + 1 + 1  # the rows and the plate in the master, the master in the top
    assert meta["occurrences"] == occ
    assert text.count("NEXT_ASSEMBLY_USAGE_OCCURRENCE(") == occ
    assert text.count("CONTEXT_DEPENDENT_SHAPE_REPRESENTATION(") == occ
    assert text.count("ITEM_DEFINED_TRANSFORMATION(") == occ
    assert text.count("SPHERICAL_SURFACE(") == 1 and text.count("MANIFOLD_SOLID_BREP(") == 2
    head = text[: text.index("DATA;")]
    assert "MIRRORED, x = 8 - x_part" in head
    top = [ln for ln in text.splitlines() if f"PRODUCT('{d.name}_master_instanced'" in ln]
    assert len(top) == 1 and "MIRRORED, x = 8 - x_part" in top[0]
    again = write_instanced_step(small_design(), tmp_path / "b.step")[0]
    assert again.read_bytes().replace(b"b.step", b"a.step") == p.read_bytes()


def test_instanced_master_is_one_coloured_occurrence_of_the_master(tmp_path, small_design):
    """The form FreeCAD 0.20's ``Import.insert`` takes with its default preferences (measured
    in bench/bench_freecad.py): it folds an import whose root object is not a Part::Feature
    into one and crashes on the objects it removed; an assembly whose only occurrence has a
    colour of its own (the referred shape and the top none) comes in as a Part::Compound2 (a
    Part::Feature), so nothing is folded. What XDE reads from the file is checked here."""
    from OCP.Quantity import Quantity_Color, Quantity_TOC_sRGB

    from substrate.export.step_cell import MASTER_COLOUR

    d = small_design()
    tree = _xcaf_tree(write_instanced_step(d, tmp_path / "a.step")[0])
    assert tree["free"] == [f"{d.name}_master_instanced"] and tree["top_is_assembly"]
    col = tree["colours"]
    assert col["top"] is None and col["referred"] == [None] and len(col["occurrences"]) == 1
    want = Quantity_Color(*MASTER_COLOUR, Quantity_TOC_sRGB)  # the file's COLOUR_RGB is sRGB
    assert col["occurrences"][0] == pytest.approx((want.Red(), want.Green(), want.Blue()),
                                                  abs=1e-6)
    # and it differs from FreeCAD's default face colour (0xCCCCCC), or it would not count
    assert abs(want.Red() - 0.8) > 0.05


def test_cell_and_lattice_table_say_their_frames(tmp_path, small_design):
    d = small_design()
    cell = write_cell_step(d, tmp_path / "cell.step")[0].read_text()
    assert "cell frame: rim centre at the origin" in cell[: cell.index("DATA;")]
    table = write_lattice_table(d, tmp_path / "l.csv", "cell.step").read_text()
    comments = [ln for ln in table.splitlines() if ln.startswith("#")]
    assert any("MIRRORED" in ln and "x = 8 - x_part" in ln for ln in comments)
