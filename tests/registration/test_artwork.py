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


def _shoelace(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


def test_gds_in_micrometres_with_its_layer_map(tmp_path, build):
    gdstk = pytest.importorskip("gdstk")
    d = preset("2.3mm")
    ctx, man, rows = build(tmp_path, d, toner_side="down", gds=True)
    path = tmp_path / man["artifacts"]["mask_gds"]["path"]
    lib = gdstk.read_gds(path)
    assert lib.unit == pytest.approx(1e-6) and lib.precision == pytest.approx(1e-9)
    (top,) = lib.top_level()
    pts = np.concatenate([p.points for p in top.polygons if p.layer == 2]) / 1000.0  # um -> mm
    for r in rows:
        if r["kind"] in MARKS:
            m = np.array([float(r["mask_x_mm"]), float(r["mask_y_mm"])])
            near = pts[np.hypot(*(pts - m).T) < 2.0]
            assert (near.min(axis=0) + near.max(axis=0)) / 2 == pytest.approx(m, abs=1e-5)
    lm = (tmp_path / man["artifacts"]["mask_gds_layers"]["path"]).read_text().splitlines()
    assert "2/0 : marks" in lm and "1/0 : outline" in lm and any("tone" in x for x in lm)
    assert man["artifacts"]["mask_gds"]["user_unit_um"] == 1.0


def test_gds_read_by_klayout_has_the_artwork_area(tmp_path, build):
    db = pytest.importorskip("klayout.db")
    from registration.mask import MaskOptions, mask_artwork

    d = preset("1.0mm")
    _, man, _ = build(tmp_path, d, toner_side="down", gds=True)
    ly = db.Layout()
    ly.read(str(tmp_path / man["artifacts"]["mask_gds"]["path"]))
    assert ly.dbu == pytest.approx(0.001)  # 1 nm in um: the user unit is 1 um
    art, _, _ = mask_artwork(d, opts=MaskOptions(toner_side="down"))
    for lay in art.layers:
        want = sum(_shoelace(p.outer) - sum(_shoelace(h) for h in p.holes) for p in lay.pieces)
        if not want:
            continue
        num = {"outline": 1, "marks": 2, "verniers": 3, "pins": 4, "scale": 5, "text": 6}[lay.name]
        region = db.Region(ly.top_cell().begin_shapes_rec(ly.layer(num, 0)))
        region.merged_semantics = False  # pieces may overlap (nonzero fill): sum them
        assert region.area() * 1e-12 == pytest.approx(want, rel=1e-6, abs=1e-6), lay.name


def test_dxf_extents_set_and_every_region_drawn_once(tmp_path, build):
    ezdxf = pytest.importorskip("ezdxf")
    from registration.mask import MaskOptions, mask_artwork

    d = preset("1.0mm")
    _, man, _ = build(tmp_path, d, toner_side="down")
    doc = ezdxf.readfile(tmp_path / man["artifacts"]["mask_dxf"]["path"])
    msp = doc.modelspace()
    # no closed polylines: a converter that fills them would fill the holes of the rings too
    assert len(msp.query("LWPOLYLINE POLYLINE")) == 0
    art, _, _ = mask_artwork(d, opts=MaskOptions(toner_side="down"))
    hatches = list(msp.query("HATCH"))
    assert len(hatches) == sum(len(lay.pieces) for lay in art.layers)
    verts = np.concatenate([np.array([v[:2] for v in p.vertices]) for h in hatches
                            for p in h.paths])
    lo, hi = np.array(doc.header["$EXTMIN"][:2]), np.array(doc.header["$EXTMAX"][:2])
    assert lo == pytest.approx(verts.min(axis=0), abs=1e-9)
    assert hi == pytest.approx(verts.max(axis=0), abs=1e-9)
    assert np.all(lo >= 0) and np.all(hi <= np.array(d.size_mm))
    for lay in art.layers:
        want = sum(_shoelace(p.outer) - sum(_shoelace(h) for h in p.holes) for p in lay.pieces)
        got = 0.0
        for h in msp.query(f'HATCH[layer=="{lay.name}"]'):
            outer, *holes = [np.array([v[:2] for v in p.vertices]) for p in h.paths]
            assert h.paths[0].path_type_flags & 1  # external boundary first
            got += _shoelace(outer) - sum(_shoelace(x) for x in holes)
        assert got == pytest.approx(want, rel=1e-9), lay.name


@pytest.mark.slow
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
