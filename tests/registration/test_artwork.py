"""The artwork writers: SVG, DXF and GDSII of the mask read back (page and units in mm, marks
where the fiducial CSV puts them), and the same bytes whatever Python's hash seed."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from substrate import preset

MARKS = ("cross", "dot")


def test_svg_page_in_millimetres_and_marks_in_place(tmp_path, build):
    d = preset("1.0mm")
    W, H = d.size_mm
    _, man, rows = build(tmp_path, d, toner_side="down", scale_x=1.003, scale_y=0.997)
    root = ET.parse(tmp_path / man["artifacts"]["mask_svg"]["path"]).getroot()
    assert root.get("width") == f"{W:g}mm" and root.get("height") == f"{H:g}mm"
    assert [float(v) for v in root.get("viewBox").split()] == [0.0, 0.0, W, H]
    ns = {"s": "http://www.w3.org/2000/svg"}
    (marks,) = [g for g in root.findall("s:g", ns) if g.get("id") == "marks"]
    dpath = marks.find("s:path", ns).get("d")
    loops = [np.array(lp.replace("L", " ").split(), float).reshape(-1, 2)
             for lp in dpath.replace("Z", "").split("M")[1:]]
    pts = np.concatenate(loops)
    for r in rows:
        if r["kind"] not in MARKS:
            continue
        mx, my = float(r["mask_x_mm"]), H - float(r["mask_y_mm"])  # SVG y runs down
        near = pts[np.hypot(pts[:, 0] - mx, pts[:, 1] - my) < 2.0]
        box_centre = (near.min(axis=0) + near.max(axis=0)) / 2
        assert box_centre == pytest.approx([mx, my], abs=1e-4)


def test_dxf_units_and_marks(tmp_path, build):
    ezdxf = pytest.importorskip("ezdxf")
    d = preset("2.3mm")
    _, man, rows = build(tmp_path, d, toner_side="up")
    doc = ezdxf.readfile(tmp_path / man["artifacts"]["mask_dxf"]["path"])
    assert doc.header["$INSUNITS"] == 4  # millimetres
    hatches = doc.modelspace().query('HATCH[layer=="marks"]')
    assert len(hatches) >= 3
    outer = [np.array([v[:2] for v in h.paths[0].vertices]) for h in hatches if len(h.paths) == 2]
    centres = np.array([(p.min(axis=0) + p.max(axis=0)) / 2 for p in outer])
    for r in rows:
        if r["kind"] in MARKS:
            m = np.array([float(r["mask_x_mm"]), float(r["mask_y_mm"])])
            assert np.hypot(*(centres - m).T).min() < 1e-4


def test_gds_optional_in_mm(tmp_path, build):
    gdstk = pytest.importorskip("gdstk")
    d = preset("2.3mm")
    _, man, rows = build(tmp_path, d, toner_side="down", gds=True)
    lib = gdstk.read_gds(tmp_path / man["artifacts"]["mask_gds"]["path"])
    assert lib.unit == pytest.approx(1e-3) and lib.precision == pytest.approx(1e-9)
    (top,) = lib.top_level()
    pts = np.concatenate([p.points for p in top.polygons if p.layer == 2])
    for r in rows:
        if r["kind"] in MARKS:
            m = np.array([float(r["mask_x_mm"]), float(r["mask_y_mm"])])
            near = pts[np.hypot(*(pts - m).T) < 2.0]
            assert (near.min(axis=0) + near.max(axis=0)) / 2 == pytest.approx(m, abs=1e-5)


def test_mask_files_repeat_across_hash_seeds(tmp_path):
    """Python randomises string hashing per process, and with it the order of sets; the
    artwork (ezdxf's CLASS section iterates one) must not depend on it."""
    import hashlib
    import os
    import subprocess
    import sys

    code = ("import sys; from pathlib import Path; from substrate import preset; "
            "import substrate.pipeline.builder as b; "
            "from substrate.pipeline.stages import stage_mask; "
            "b.STAGES = (('mask', stage_mask),); "
            "b.build(preset('1.0mm').replace(size_mm=(14.0, 14.0), margin_mm=3.0, "
            "fiducial_kind='none'), Path(sys.argv[1]))")
    digests = []
    for seed in ("1", "2", "3", "4"):
        out = tmp_path / seed
        env = {**os.environ, "PYTHONHASHSEED": seed}
        subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env)
        digests.append({p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                        for p in sorted(out.iterdir())})
    assert all(d == digests[0] for d in digests[1:])
