"""STEP and STL of both polarities, reloaded with OCC and trimesh and checked as geometry."""

import math
import subprocess
import sys

import numpy as np
import pytest

from substrate import preset
from substrate.export.step import write_step
from substrate.export.stl import write_stl

SMALL = dict(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none")
CASES = {
    "land": dict(),
    "touching": dict(land_mm=0.0),
    "rows_y": dict(lattice_angle_deg=90),
    "touching_rows_y": dict(land_mm=0.0, lattice_angle_deg=90),
}


def design(case, name="1.0mm"):
    return preset(name).replace(**{**SMALL, **CASES[case]})


def analytic_cap(d_mm, theta_deg=70.0):
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    h = R * (1 - math.cos(half))
    return R, h, math.pi * h * h * (3 * R - h) / 3


def read_step(path):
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


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_step_reloads_as_one_valid_closed_solid(tmp_path, case, polarity):
    d = design(case)
    p = write_step(d, tmp_path / "x.step", polarity=polarity)[0]
    info = read_step(p)
    R, h, vcap = analytic_cap(1.0)
    n = d.dimple_count
    assert n > 20
    assert info["solids"] == 1
    assert info["valid"]
    assert info["edge_face_counts"] == [2]  # closed: every edge between exactly two faces
    assert len(info["spheres"]) == n
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)
    # sphere centres: below the plate top by R - h on a master (mirrored frame), above on a substrate
    sc = np.array(info["sphere_centers"])
    want = file_centers(d, polarity)
    zc = d.base_thickness_mm + (h - R if polarity == "master" else R - h)
    key = lambda a: np.lexsort((np.round(a[:, 1], 6), np.round(a[:, 0], 6)))  # noqa: E731
    got = sc[key(sc)]
    np.testing.assert_allclose(got[:, :2], want[key(want)], atol=1e-9)
    np.testing.assert_allclose(got[:, 2], zc, atol=1e-9)
    w, hh = d.size_mm
    plate = w * hh * d.base_thickness_mm
    expected = plate + (n if polarity == "master" else -n) * vcap
    assert info["volume"] == pytest.approx(expected, rel=1e-6)


def test_step_units_and_entities_in_text(tmp_path):
    d = design("land")
    text = write_step(d, tmp_path / "x.step")[0].read_text()
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    assert text.count("SPHERICAL_SURFACE(") == d.dimple_count
    assert text.count("MANIFOLD_SOLID_BREP(") == 1
    assert "AUTOMOTIVE_DESIGN" in text


def test_step_is_byte_identical_for_the_same_design(tmp_path):
    d = design("touching")
    a = write_step(d, tmp_path / "a.step")[0].read_bytes()
    b = write_step(preset("1.0mm").replace(**{**SMALL, **CASES["touching"]}), tmp_path / "b.step")[0].read_bytes()
    assert a == b


def load_stl(path):
    import trimesh

    return trimesh.load(path, file_type="stl", process=True)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_stl_watertight_oriented_and_clean(tmp_path, case, polarity):
    d = design(case)
    tol = 1e-3
    p, info = write_stl(d, tmp_path / "x.stl", polarity=polarity, tolerance_mm=tol)
    raw = p.read_bytes()
    assert not raw[:5].lower().startswith(b"solid")  # binary, not mistaken for ASCII
    count = int(np.frombuffer(raw[80:84], "<u4")[0])
    assert len(raw) == 84 + 50 * count == 84 + 50 * info["triangles"]
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    # no degenerate or duplicate triangles (admesh / PrusaSlicer count these)
    assert (m.area_faces > 1e-12).all()
    assert len(np.unique(np.sort(m.faces, axis=1), axis=0)) == len(m.faces)
    # outward: the volume is positive and close to the analytic one
    R, h, vcap = analytic_cap(1.0)
    n = d.dimple_count
    w, hh = d.size_mm
    exact = w * hh * d.base_thickness_mm + (n if polarity == "master" else -n) * vcap
    # a mesh within tol of the surface differs in volume by at most (cap area + land) * tol
    bound = n * 2 * math.pi * R * h * tol
    assert abs(m.volume - exact) <= bound
    # inscribed caps: the master loses volume, the substrate gains
    assert (m.volume < exact) if polarity == "master" else (m.volume > exact)


def file_centers(d, polarity):
    """Dimple centres in a polarity's file: part coordinates for the substrate, mirrored
    (x -> W - x) for the master, since a cast mirrors."""
    c = d.lattice.centers.copy()
    if polarity == "master":
        c[:, 0] = d.size_mm[0] - c[:, 0]
    return c


def true_surface_points(d, polarity, n_per_cap=4000, seed=0):
    """Random points on the true caps (sphere equation, written here) and on the land."""
    rng = np.random.default_rng(seed)
    R, h, _ = analytic_cap(d.dimple_diameter_mm, d.subtended_angle_deg)
    r = d.dimple_diameter_mm / 2
    t = d.base_thickness_mm
    s = 1 if polarity == "master" else -1
    pts = []
    for cx, cy in file_centers(d, polarity)[:6]:
        rho = r * np.sqrt(rng.random(n_per_cap))
        rho = np.concatenate([rho, r * (1 - rng.random(n_per_cap // 4) * 1e-3)])  # dense at the rim
        phi = rng.random(len(rho)) * 2 * np.pi
        z = t + s * (np.sqrt(R * R - rho * rho) - (R - h))
        pts.append(np.column_stack([cx + rho * np.cos(phi), cy + rho * np.sin(phi), z]))
    return np.concatenate(pts)


@pytest.mark.parametrize("tol_um", [1.0, 5.0])
@pytest.mark.parametrize("case,polarity", [("land", "master"), ("touching", "substrate")])
def test_stl_chordal_tolerance_is_a_guarantee(tmp_path, tol_um, case, polarity):
    import trimesh

    d = design(case).replace(size_mm=(11.0, 11.0))
    p, info = write_stl(d, tmp_path / "x.stl", polarity=polarity, tolerance_mm=tol_um * 1e-3)
    m = load_stl(p)
    pts = true_surface_points(d, polarity)
    _, dist, _ = trimesh.proximity.closest_point(m, pts)
    assert dist.max() <= tol_um * 1e-3
    assert info["deviation_bound_um"] <= tol_um
    # not wastefully fine either: the worst point uses a good part of the budget
    assert dist.max() >= 0.3 * tol_um * 1e-3


@pytest.mark.parametrize("case", ["land", "touching"])
def test_stl_rims_closed_on_the_plate(tmp_path, case):
    """Every cap meets the plate on its rim circle: the vertices at plate height near a cap
    lie on the circle of radius d/2, and there are as many as the rim polygon has."""
    d = design(case)
    p, info = write_stl(d, tmp_path / "x.stl")
    m = load_stl(p)
    v = m.vertices
    t = d.base_thickness_mm
    r = d.dimple_diameter_mm / 2
    for cx, cy in file_centers(d, "master")[:10]:
        rho = np.hypot(v[:, 0] - cx, v[:, 1] - cy)
        near = rho < r + 1e-3
        on_plate = near & (np.abs(v[:, 2] - t) < 1e-6)
        np.testing.assert_allclose(rho[on_plate], r, atol=2e-6)
        assert on_plate.sum() == info["rim_segments"]
        above = near & (v[:, 2] > t + 1e-6)
        assert (rho[above] < r).all()


def test_touching_rims_are_not_non_manifold(tmp_path):
    """Pitch = diameter: each tangent point is one vertex shared by two caps, and still every
    edge has exactly two faces."""
    d = design("touching")
    p, _ = write_stl(d, tmp_path / "x.stl")
    m = load_stl(p)
    import trimesh

    edges = trimesh.grouping.group_rows(m.edges_sorted, require_count=None)
    assert {len(e) for e in edges} == {2}


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "substrate", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_build_writes_manifest_roles(tmp_path):
    import hashlib
    import json

    out = tmp_path / "o"
    r = run_cli("build", "--preset", "1.0mm", "--size", "14x13", "--fiducial-kind", "none", "--out", str(out))
    assert r.returncode == 0, r.stderr
    man = json.loads((out / "manifest.json").read_text())
    for role in ("master_step", "master_stl", "substrate_step", "substrate_stl", "dimple_centers_csv"):
        a = man["artifacts"][role]
        assert hashlib.sha256((out / a["path"]).read_bytes()).hexdigest() == a["sha256"]
    assert man["derived"]["dimple_count"] > 0
    assert man["derived"]["sphere_radius_mm"] == pytest.approx(analytic_cap(1.0)[0])
    assert man["design"]["dimple_diameter_mm"] == 1.0
    csv = (out / man["artifacts"]["dimple_centers_csv"]["path"]).read_text().splitlines()
    assert csv[0] == "x_mm,y_mm" and len(csv) == 1 + man["derived"]["dimple_count"]


def test_cli_build_only_asked_formats_and_polarity(tmp_path):
    import json

    out = tmp_path / "o"
    r = run_cli("build", "--preset", "2.3mm", "--size", "20x20", "--fiducial-kind", "none", "--polarity", "substrate",
                "--formats", "step", "--out", str(out))
    assert r.returncode == 0, r.stderr
    roles = json.loads((out / "manifest.json").read_text())["artifacts"]
    assert "substrate_step" in roles and "substrate_stl" not in roles and "master_step" not in roles


@pytest.mark.parametrize("args,needle", [
    (["build", "--size=-5x10"], "size_mm width=-5.0"),
    (["build", "--size", "3x3"], "too small for one dimple"),
    (["build", "--size", "20x20"], "too small for fiducial_kind='cross'"),
    (["build", "--pitch", "0.5"], "pitch_mm=0.5 must be >= dimple_diameter_mm=1"),
    (["build", "--stl-tolerance-um", "0"], "stl-tolerance-um=0 must be > 0"),
    (["build", "--formats", "iges"], "formats=iges"),
    (["spec", "--diameter", "1.0", "--angle", "190"], "angle_deg=190"),
    (["spec", "--diameter", "1.0", "--angle", "70", "--sag", "0.05"], "do not describe one cap"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, args, needle):
    out = tmp_path / "o"
    r = run_cli(*args, *(["--out", str(out)] if args[0] == "build" else []))
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_cli_unknown_design_key_exit_2(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text('dimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\nwidth = 3\n')
    r = run_cli("build", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "unknown key 'width'" in r.stderr and "Traceback" not in r.stderr


def test_spec_json_keys():
    import json

    r = run_cli("spec", "--preset", "1.0mm", "--json")
    assert r.returncode == 0
    j = json.loads(r.stdout)
    R, h, _ = analytic_cap(1.0)
    for k in ("dimple_diameter_mm", "subtended_angle_deg", "pitch_mm", "sphere_radius_mm", "sag_mm",
              "fill_factor", "lighting_coverage_deg", "dimple_count"):
        assert k in j
    assert j["sphere_radius_mm"] == pytest.approx(R) and j["sag_mm"] == pytest.approx(h)
    assert j["lighting_coverage_deg"] == 140
    r = run_cli("spec", "--diameter", "2.3", "--angle", "70", "--json")
    j = json.loads(r.stdout)
    assert round(j["sag_mm"] * 1e3, 1) == 362.6 and "dimple_count" not in j


def test_failed_build_leaves_no_partial_file(tmp_path, monkeypatch):
    from substrate.errors import ExportError
    from substrate.pipeline import builder as build_mod

    def boom(ctx):
        raise ExportError("disk full (simulated)")

    monkeypatch.setattr(build_mod, "STAGES", (*build_mod.STAGES[:1], ("boom", boom)))
    out = tmp_path / "o"
    with pytest.raises(ExportError):
        build_mod.build(design("land"), out)
    assert not (out / "manifest.json").exists()
    assert not list(out.glob("*.part"))


def _features(d):
    """A cross and a dot (marks), a round hole and a slot (through), built by hand here."""
    from substrate.export.features import Feature, circle_loop, polygon_loop, slot_loop

    a, L = 0.2, 0.5
    cross = np.array([(a, -a), (L, -a), (L, a), (a, a), (a, L), (-a, L), (-a, a), (-L, a),
                      (-L, -a), (-a, -a), (-a, -L), (a, -L)])
    w, h = d.size_mm
    feats = [
        Feature("c1", polygon_loop(cross + [2.5, 2.5]), "mark", 0.05),
        Feature("d1", circle_loop(w - 2.5, 2.5, 0.5), "mark", 0.05),
        Feature("h1", circle_loop(2.5, h - 2.5, 1.0), "hole"),
        Feature("s1", slot_loop(w - 2.5, h - 2.5, 1.0, 2.0, 0.3), "hole"),
    ]
    shoelace = 0.5 * abs(np.sum(cross[:, 0] * np.roll(cross[:, 1], -1) - np.roll(cross[:, 0], -1) * cross[:, 1]))
    marks = 0.05 * (shoelace + math.pi * 0.5**2)
    holes = d.base_thickness_mm * (math.pi * 1.0**2 + (1.0 * 1.0 + math.pi * 0.5**2))
    return feats, marks, holes


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_features_keep_one_valid_solid_and_watertight_mesh(tmp_path, polarity):
    d = preset("1.0mm").replace(size_mm=(20.0, 20.0), margin_mm=5.0, fiducial_kind="none")
    feats, marks, holes = _features(d)
    R, h, vcap = analytic_cap(1.0)
    s = 1 if polarity == "master" else -1
    exact = 20 * 20 * d.base_thickness_mm + s * d.dimple_count * vcap + s * marks - holes
    info = read_step(write_step(d, tmp_path / "f.step", polarity=polarity, features=feats)[0])
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == d.dimple_count
    assert info["volume"] == pytest.approx(exact, rel=1e-6)
    p, _ = write_stl(d, tmp_path / "f.stl", polarity=polarity, features=feats)
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent and (m.area_faces > 1e-12).all()
    assert m.volume == pytest.approx(exact, rel=2e-4)


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_preset_step_has_fiducials_and_unchanged_dimples(tmp_path, polarity):
    """The preset's registration marks are part of the one solid: the volume grows (master)
    or shrinks (substrate) by each mark's outline area times its height, and the caps are all
    still there with the design radius."""
    from registration.fiducials import Circle, outline, place_fiducials

    d = preset("1.0mm").replace(pin_holes=True, margin_mm=6.0, size_mm=(34.0, 30.0))
    fids = place_fiducials(d)
    assert {"cross"} <= {f.kind for f in fids} and {"pin_hole", "pin_slot"} <= {f.kind for f in fids}
    area_marks = 0.0
    for f in fids:
        if f.through:
            continue
        for lp in outline(f):
            if isinstance(lp, Circle):
                area_marks += math.pi * lp.r**2
            else:
                x, y = lp[:, 0], lp[:, 1]
                area_marks += 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    hole, slot = [f for f in fids if f.kind == "pin_hole"][0], [f for f in fids if f.kind == "pin_slot"][0]
    r_h, r_s = hole.size_mm / 2, slot.size_mm / 2
    area_holes = math.pi * r_h**2 + math.pi * r_s**2 + 2 * r_s * (slot.length_mm - slot.size_mm)
    info = read_step(write_step(d, tmp_path / "p.step", polarity=polarity)[0])
    R, h, vcap = analytic_cap(1.0)
    s = 1 if polarity == "master" else -1
    w, hh = d.size_mm
    t = d.base_thickness_mm
    exact = w * hh * t + s * d.dimple_count * vcap + s * area_marks * d.fiducial_height_mm - area_holes * t
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == d.dimple_count
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)
    assert info["volume"] == pytest.approx(exact, rel=1e-7)
    p, _ = write_stl(d, tmp_path / "p.stl", polarity=polarity)
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent


def test_master_is_the_mirror_of_the_substrate(tmp_path):
    """A cast mirrors: the master's files are mirrored (x -> W - x) so that the substrate cast
    from it, turned face up, is in part coordinates. The key mark F4, which no mirror maps
    onto another mark, stands at its mirrored place on the master and is recessed at its own
    place on the substrate."""
    from registration.fiducials import place_fiducials

    d = preset("1.0mm").replace(size_mm=(34.0, 30.0))
    f4 = [f for f in place_fiducials(d) if f.id == "F4"][0]
    w, t, hf = d.size_mm[0], d.base_thickness_mm, d.fiducial_height_mm
    for pol, x_expect, z_mark in (("master", w - f4.x_mm, t + hf), ("substrate", f4.x_mm, t - hf)):
        p, _ = write_stl(d, tmp_path / f"{pol}.stl", polarity=pol)
        v = load_stl(p).vertices
        mark = v[np.abs(v[:, 2] - z_mark) < 1e-6]
        near = lambda x0: np.hypot(mark[:, 0] - x0, mark[:, 1] - f4.y_mm) < f4.size_mm  # noqa: E731
        assert near(x_expect).sum() >= 12  # the cross's outline at the mark's top (or floor)
        assert near(w - x_expect).sum() == 0  # nothing at the unmirrored place
