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


@pytest.mark.parametrize("kind", ["none", "cross"])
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
