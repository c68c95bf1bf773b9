"""Shared by the export tests: the small plates they build, the cap formulas written out
here (d = 2 R sin(t/2), h = R (1 - cos(t/2)), cap volume pi h^2 (3R - h) / 3), an
independent hex block and sphere heights, and readers that reload STEP (OCC) and STL
(trimesh)."""

import math
from typing import NamedTuple

import numpy as np
import pytest

from substrate import Design, preset

#: the small plate of the CAD tests, and the layouts they run on
SMALL = dict(size_mm=(16.0, 14.0), margin_mm=4.0, fiducial_kind="none")
CASES = {
    "land": dict(),
    "touching": dict(land_mm=0.0),
    "rows_y": dict(lattice_angle_deg=90),
    "touching_rows_y": dict(land_mm=0.0, lattice_angle_deg=90),
}


class SmallCap(NamedTuple):
    """The cap of :func:`small_design`, from the formulas (mm, deg)."""

    d_mm: float
    theta_deg: float
    pitch_mm: float
    r_mm: float  # radius of curvature
    h_mm: float  # sag


D_MM, THETA_DEG, PITCH_MM = 1.0, 70.0, 1.05
R_MM = D_MM / 2 / math.sin(math.radians(THETA_DEG) / 2)
H_MM = R_MM * (1 - math.cos(math.radians(THETA_DEG) / 2))


def _cad_design(case, name="1.0mm"):
    return preset(name).replace(**{**SMALL, **CASES[case]})


def _file_centers(d, polarity):
    """Dimple centres in a polarity's file: part coordinates for the substrate, mirrored
    (x -> W - x) for the master, since a cast mirrors."""
    c = d.lattice.centers.copy()
    if polarity == "master":
        c[:, 0] = d.size_mm[0] - c[:, 0]
    return c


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


def _load_stl(path):
    import trimesh

    return trimesh.load(path, file_type="stl", process=True)


def _small_design(**kw) -> Design:
    fields = dict(name="pkg", dimple_diameter_mm=D_MM, subtended_angle_deg=THETA_DEG,
                  pitch_mm=PITCH_MM, size_mm=(8.0, 8.4), margin_mm=1.0, base_thickness_mm=2.0,
                  fiducial_kind="none")
    fields.update(kw)
    return Design(**fields)


def _hex_centres(design: Design) -> np.ndarray:
    """Independent centred hex block: rows along x, odd rows shifted by half a pitch, every
    rim inside the field (plate minus margin)."""
    w, h = design.size_mm
    m, d, p = design.margin_mm, design.dimple_diameter_mm, design.pitch_mm
    fw, fh = w - 2 * m, h - 2 * m
    dv = p * math.sqrt(3) / 2
    rows = int((fh - d) / dv + 1e-9) + 1
    n_even = int((fw - d) / p + 1e-9) + 1
    n_odd = n_even if (n_even - 1) * p + p / 2 <= fw - d + 1e-9 else n_even - 1
    width = (n_even - 1) * p + (p / 2 if n_odd == n_even and rows > 1 else 0)
    x0 = m + d / 2 + (fw - d - width) / 2
    y0 = m + d / 2 + (fh - d - (rows - 1) * dv) / 2
    pts = [(x0 + i * p + (p / 2 if j % 2 else 0), y0 + j * dv)
           for j in range(rows) for i in range(n_even if j % 2 == 0 else n_odd)]
    return np.array(pts)


def _analytic_height_above_top(design: Design, x, y, *, mirrored: bool) -> np.ndarray:
    """Cap height above (or depth below) the plate top from the sphere formula; mirrored:
    in the master's file frame, x -> W - x (a cast mirrors)."""
    c = _hex_centres(design)
    if mirrored:
        c = np.column_stack([design.size_mm[0] - c[:, 0], c[:, 1]])
    rho = np.full(np.broadcast(x, y).shape, np.inf)
    for cx, cy in c:
        rho = np.minimum(rho, np.hypot(x - cx, y - cy))
    inside = rho < D_MM / 2
    return np.where(inside, np.sqrt(np.maximum(R_MM**2 - rho**2, 0)) - (R_MM - H_MM), 0.0)


@pytest.fixture(params=sorted(CASES))
def case(request):
    """Each layout of :data:`CASES` in turn (a test's own parametrize of ``case`` wins)."""
    return request.param


@pytest.fixture(scope="session")
def cad_design():
    """``cad_design(case, name="1.0mm")``: the small CAD plate in one of the CASES layouts."""
    return _cad_design


@pytest.fixture(scope="session")
def file_centers():
    """``file_centers(design, polarity)``: dimple centres in that polarity's file frame."""
    return _file_centers


@pytest.fixture(scope="session")
def read_step():
    """``read_step(path)``: solids, validity, volume, spheres and edge-face counts (OCC)."""
    return _read_step


@pytest.fixture(scope="session")
def load_stl():
    """``load_stl(path)``: the STL as a processed trimesh."""
    return _load_stl


@pytest.fixture(scope="session")
def small_design():
    """``small_design(**changes)``: an 8 x 8.4 mm plate of 1 mm, 70 deg caps at 1.05 mm."""
    return _small_design


@pytest.fixture(scope="session")
def cap():
    """The cap of ``small_design()`` from the formulas: a :class:`SmallCap`."""
    return SmallCap(D_MM, THETA_DEG, PITCH_MM, R_MM, H_MM)


@pytest.fixture(scope="session")
def hex_centres():
    """``hex_centres(design)``: an independent centred hex block."""
    return _hex_centres


@pytest.fixture(scope="session")
def analytic_height_above_top():
    """``analytic_height_above_top(design, x, y, *, mirrored)``: sphere heights (mm)."""
    return _analytic_height_above_top
