"""The part as a CadQuery solid and a trimesh mesh (substrate.to_cadquery, to_trimesh): the
solid is valid and has the analytic volume (plate plus or minus the caps, cap volume
pi h^2 (3R - h) / 3 from the conftest formulas), the mesh is the STL writer's, bit for bit,
watertight and within its chordal bound of that volume; the docs example runs."""

import inspect
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import substrate
from substrate.export.stl import RECORD, write_stl

ROOT = Path(__file__).resolve().parents[2]
#: a 10 x 10 mm coupon, 30 caps of 1 mm, no marks: the volume is plate +- caps exactly
COUPON = dict(size_mm=(10.0, 10.0), margin_mm=2.0, fiducial_kind="none", name="coupon")


@pytest.fixture(scope="module")
def coupon():
    return substrate.preset("1.0mm").replace(**COUPON)


def _exact_volume(design, polarity, analytic_cap):
    _, _, vcap = analytic_cap(design.dimple_diameter_mm, design.subtended_angle_deg)
    w, h = design.size_mm
    n = design.dimple_count
    return w * h * design.base_thickness_mm + (n if polarity == "master" else -n) * vcap


def _occ_facts(shape):
    """Validity (BRepCheck), volume, sphere faces and faces per edge, from OCC directly."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GeomAbs import GeomAbs_Sphere
    from OCP.GProp import GProp_GProps
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp, TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.TopTools import TopTools_IndexedDataMapOfShapeListOfShape

    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g)
    faces = spheres = 0
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        faces += 1
        spheres += BRepAdaptor_Surface(TopoDS.Face_s(ex.Current())).GetType() == GeomAbs_Sphere
        ex.Next()
    m = TopTools_IndexedDataMapOfShapeListOfShape()
    TopExp.MapShapesAndAncestors_s(shape, TopAbs_EDGE, TopAbs_FACE, m)
    per_edge = sorted({m.FindFromIndex(i).Size() for i in range(1, m.Extent() + 1)})
    return dict(valid=BRepCheck_Analyzer(shape).IsValid(), volume=g.Mass(), faces=faces,
                spheres=spheres, per_edge=per_edge)


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_cadquery_solid_is_valid_with_the_analytic_volume(coupon, polarity, analytic_cap,
                                                          read_step, tmp_path):
    import cadquery as cq

    wp = substrate.to_cadquery(coupon, polarity=polarity)
    assert isinstance(wp, cq.Workplane) and len(wp.vals()) == 1
    solid = wp.val()
    assert isinstance(solid, cq.Solid)
    got = _occ_facts(solid.wrapped)
    assert got["valid"] and got["per_edge"] == [2]  # closed: two faces on every edge
    assert got["spheres"] == coupon.dimple_count == 30
    assert got["volume"] == pytest.approx(_exact_volume(coupon, polarity, analytic_cap),
                                          rel=1e-9)
    # the frame: caps stand h above the top on a master, are sunk into it on a substrate
    _, h, _ = analytic_cap(1.0)
    t = coupon.base_thickness_mm
    box = solid.BoundingBox()
    assert box.zmin == pytest.approx(0, abs=1e-6)
    assert box.zmax == pytest.approx(t + h if polarity == "master" else t, abs=1e-6)
    # the same B-rep as the STEP writer's file, read back from disk
    on_disk = read_step(substrate.write_step(coupon, tmp_path / "c.step", polarity=polarity)[0])
    assert (on_disk["faces"], len(on_disk["spheres"])) == (got["faces"], got["spheres"])
    assert on_disk["volume"] == pytest.approx(got["volume"], rel=1e-12)


def _stl_records(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    n = int(np.frombuffer(raw[80:84], "<u4")[0])
    assert len(raw) == 84 + n * RECORD.itemsize
    return np.frombuffer(raw[84:], RECORD)


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_trimesh_is_the_stl_writers_mesh_and_watertight(coupon, polarity, analytic_cap,
                                                        load_stl, tmp_path):
    mesh = substrate.to_trimesh(coupon, polarity=polarity)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.euler_number == 2  # one closed surface without handles (no through holes)
    # the writer's file: the same triangles in the same order, the same float32 bits
    path, info = write_stl(coupon, tmp_path / "c.stl", polarity=polarity)
    rec = _stl_records(path)
    ours = mesh.vertices[mesh.faces].astype(np.float32)
    assert ours.shape == rec["v"].shape and ours.tobytes() == rec["v"].tobytes()
    assert len(load_stl(path).vertices) == len(mesh.vertices)
    # exported by trimesh: the file's size and vertex bytes; normals recomputed by trimesh
    # from the float32 vertices, so equal to the writer's to float32 rounding only
    exported = mesh.export(file_type="stl")
    assert len(exported) == path.stat().st_size
    back = np.frombuffer(exported[84:], RECORD)
    assert back["v"].tobytes() == rec["v"].tobytes()
    np.testing.assert_allclose(back["n"], rec["n"], atol=1e-5)
    assert mesh.metadata["deviation_bound_mm"] * 1e3 == pytest.approx(info["deviation_bound_um"])
    # the volume: inscribed vertices put the mesh inside each sphere, so below the bumps of
    # a master and above the dimples of a substrate, by at most bound x cap area per cap
    R, h, _ = analytic_cap(1.0)
    exact = _exact_volume(coupon, polarity, analytic_cap)
    slack = coupon.dimple_count * 2 * math.pi * R * h * mesh.metadata["deviation_bound_mm"]
    err = mesh.volume - exact
    assert 0 < (-err if polarity == "master" else err) <= slack


def test_trimesh_tolerance_is_passed_to_the_mesher(coupon):
    coarse = substrate.to_trimesh(coupon, polarity="substrate", tolerance_mm=0.01)
    fine = substrate.to_trimesh(coupon, polarity="substrate")
    assert coarse.is_watertight
    bound = coarse.metadata["deviation_bound_mm"]
    assert fine.metadata["deviation_bound_mm"] <= 1e-3 < bound <= 0.01
    assert len(coarse.faces) < len(fine.faces)
    # the default is the STL writer's (one number in two signatures until issue 20 item 3)
    default = {f: inspect.signature(f).parameters["tolerance_mm"].default
               for f in (substrate.to_trimesh, write_stl)}
    assert len(set(default.values())) == 1, default


def test_bad_polarity_is_a_design_error(coupon):
    with pytest.raises(substrate.DesignError, match="polarity='mould' must be one of"):
        substrate.to_trimesh(coupon, polarity="mould")


def test_the_object_api_is_lazy():
    """Reaching the names loads neither CadQuery, OCP nor trimesh; calling does."""
    code = ("import sys, substrate; substrate.to_cadquery, substrate.to_trimesh; "
            "print(sorted(m for m in ('OCP', 'cadquery', 'trimesh') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
    for name in ("to_cadquery", "to_trimesh"):
        assert name in substrate.__all__ and name in dir(substrate)
        assert getattr(substrate, name).__module__ == "substrate.export.objects"


# -- the docs example runs ------------------------------------------------------------------
def _docs_blocks() -> list[str]:
    text = (ROOT / "docs" / "cadquery.md").read_text()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


@pytest.mark.slow
def test_docs_example_adds_mounting_holes_and_exports_step(tmp_path, monkeypatch, read_step,
                                                           analytic_cap):
    blocks = _docs_blocks()
    assert len(blocks) == 2
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(blocks[0], "docs/cadquery.md", "exec"), ns)
    design = ns["design"]
    # what the page says it makes: four 2.2 mm holes through the substrate, caps untouched
    info = read_step(tmp_path / "coupon_with_holes.step")
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    R, _, _ = analytic_cap(1.0)
    assert len(info["spheres"]) == design.dimple_count
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)  # still exact spheres
    holes = 4 * math.pi * 1.1**2 * design.base_thickness_mm  # 30.4 mm^3; one hole 7.6
    want = _exact_volume(design, "substrate", analytic_cap) - holes
    # OCC's boolean rebuilds the caps' trimming curves (in the sphere's parameters): its
    # volume integral then reads 2.2e-4 mm^3 off the exact one (5e-7 of it; 1e-10 before)
    assert info["volume"] == pytest.approx(want, abs=1e-3)


def test_docs_trimesh_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(_docs_blocks()[1], "docs/cadquery.md", "exec"), {})
    import trimesh

    back = trimesh.load(tmp_path / "coupon.ply")
    assert back.is_watertight
