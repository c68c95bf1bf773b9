"""Mask artwork at exact scale: the PDF rasterized by a real renderer (PDFium), the SVG, DXF
and GDSII read back, against coordinates the test derives itself from the part positions
(mirror x -> W - x and scale 1/F about the sheet centre, written out here)."""

import csv
import io
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from registration.fiducials import VERNIER_PITCH_MM
from registration.mask import MaskOptions
from substrate import DesignError, preset
from substrate.errors import OptionError
from substrate.pipeline import BuildContext, BuildOptions, write_manifest
from substrate.pipeline.stages import stage_mask

#: render at 1270 dpi: >= 1200 dpi and exactly 50 px/mm, so a 50 mm page is 2500 px
DPI = 1270
#: the issue's bound for the centroid of each mark against its manifest coordinates (mm)
CENTROID_TOL_MM = 10e-3
MARKS = ("cross", "dot")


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


def _components(dark, page_mm):
    """Connected dark regions: darkness-weighted centroid (mm, y up) and size (mm)."""
    from scipy import ndimage

    W, H = page_mm
    px, py = W / dark.shape[1], H / dark.shape[0]  # PDFium fills the bitmap with the page
    assert px == pytest.approx(py, rel=1e-6)
    lab, n = ndimage.label(dark > 0.02)
    idx = np.arange(1, n + 1)
    rows, cols = np.indices(dark.shape)
    m = ndimage.sum(dark, lab, idx)
    cx = (ndimage.sum(dark * (cols + 0.5), lab, idx) / m) * px
    cy = H - (ndimage.sum(dark * (rows + 0.5), lab, idx) / m) * py
    sl = ndimage.find_objects(lab)
    size = np.array([((s[1].stop - s[1].start) * px, (s[0].stop - s[0].start) * py) for s in sl])
    return np.c_[cx, cy], size


def _expected_mask_xy(x, y, W, H, mirror, sx, sy):
    """The issue's mask frame, derived here: mirror about x = W/2, then 1/F about the centre."""
    if mirror:
        x = W - x
    return W / 2 + (x - W / 2) / sx, H / 2 + (y - H / 2) / sy


def _build(tmp_path, design, **mask):
    ctx = BuildContext(design=design, out_dir=tmp_path, options=BuildOptions(mask=MaskOptions(**mask)))
    stage_mask(ctx)
    write_manifest(ctx)
    man = json.loads((tmp_path / "manifest.json").read_text())
    rows = list(csv.DictReader(io.StringIO((tmp_path / man["artifacts"]["fiducials_csv"]["path"])
                                           .read_text())))
    return ctx, man, rows


@pytest.mark.parametrize("toner,sx,sy,kind", [
    ("down", 1.0, 1.0, "cross"),
    ("up", 1.0, 1.0, "dot"),
    ("down", 1.003, 0.997, "cross"),
    ("up", 0.996, 1.004, "cross"),
])
def test_pdf_marks_land_on_their_manifest_coordinates(tmp_path, toner, sx, sy, kind):
    d = preset("1.0mm").replace(fiducial_kind=kind)
    W, H = d.size_mm
    _, man, rows = _build(tmp_path, d, toner_side=toner, scale_x=sx, scale_y=sy)
    assert man["registration"]["toner_side"] == toner
    assert man["registration"]["mirrored"] is (toner == "down")
    # the CSV's mask frame is the issue's: mirror, then scale about the sheet centre
    for r in rows:
        ex, ey = _expected_mask_xy(float(r["part_x_mm"]), float(r["part_y_mm"]), W, H,
                                   toner == "down", sx, sy)
        assert float(r["mask_x_mm"]) == pytest.approx(ex, abs=1e-6)
        assert float(r["mask_y_mm"]) == pytest.approx(ey, abs=1e-6)
    # and the manifest's fiducials are the CSV's part coordinates
    assert [f["id"] for f in man["fiducials"]] == [r["id"] for r in rows]
    assert np.allclose([(f["x_mm"], f["y_mm"]) for f in man["fiducials"]],
                       [(float(r["part_x_mm"]), float(r["part_y_mm"])) for r in rows], atol=1e-6)
    dark, page = _render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    assert page == pytest.approx((W, H), abs=1e-4)  # the page is the plate, in mm
    cen, size = _components(dark, page)
    marks = [r for r in rows if r["kind"] in MARKS]
    assert len(marks) >= 3
    for r in marks:
        m = np.array([float(r["mask_x_mm"]), float(r["mask_y_mm"])])
        i = np.argmin(np.hypot(*(cen - m).T))
        s = float(r["size_mm"])
        # the window's frame: 3 s across (one connected ring with its pointers)
        assert size[i] == pytest.approx([3 * s / sx, 3 * s / sy], abs=0.05), r["id"]
        err = np.hypot(*(cen[i] - m))
        assert err <= CENTROID_TOL_MM, (r["id"], err * 1e3)


def test_pdf_vernier_reads_five_micrometres(tmp_path):
    """The printed vernier pitch differs from the part's main scale by 5 um per bar."""
    d = preset("1.0mm")
    _, man, rows = _build(tmp_path, d, toner_side="up")
    dark, page = _render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    cen, size = _components(dark, page)
    v = {r["id"]: r for r in rows}["V1x"]
    x0, y0 = float(v["mask_x_mm"]), float(v["mask_y_mm"])
    # the mask's bars: thin, tall components just above the interface line, near V1x
    sel = ((np.abs(cen[:, 0] - x0) < 4.2) & (cen[:, 1] > y0) & (cen[:, 1] < y0 + 1.0)
           & (size[:, 0] < 0.15) & (size[:, 1] > 0.5))
    xs = np.sort(cen[sel, 0])
    assert len(xs) == 41
    pitch = np.polyfit(np.arange(41), xs, 1)[0]
    assert (VERNIER_PITCH_MM - pitch) * 1e3 == pytest.approx(5.0, abs=0.05)
    assert xs[20] == pytest.approx(x0, abs=2e-3)  # the zero bar on the index


def test_lattice_layer_dots_on_the_dimple_centres(tmp_path):
    d = preset("2.3mm")
    W, H = d.size_mm
    _, man, rows = _build(tmp_path, d, toner_side="down", scale_x=1.002, lattice="dots",
                          csv_dimples=True)
    dimples = [r for r in rows if r["kind"] == "dimple"]
    assert len(dimples) == d.dimple_count
    dark, page = _render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    cen, size = _components(dark, page)
    c = d.lattice.centers
    exp = np.array(_expected_mask_xy(c[:, 0], c[:, 1], W, H, True, 1.002, 1.0)).T
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(cen).query(exp)
    assert dist.max() <= CENTROID_TOL_MM


def test_svg_page_in_millimetres_and_marks_in_place(tmp_path):
    d = preset("1.0mm")
    W, H = d.size_mm
    _, man, rows = _build(tmp_path, d, toner_side="down", scale_x=1.003, scale_y=0.997)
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


def test_dxf_units_and_marks(tmp_path):
    ezdxf = pytest.importorskip("ezdxf")
    d = preset("2.3mm")
    _, man, rows = _build(tmp_path, d, toner_side="up")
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


def test_gds_optional_in_mm(tmp_path):
    gdstk = pytest.importorskip("gdstk")
    d = preset("2.3mm")
    _, man, rows = _build(tmp_path, d, toner_side="down", gds=True)
    lib = gdstk.read_gds(tmp_path / man["artifacts"]["mask_gds"]["path"])
    assert lib.unit == pytest.approx(1e-3) and lib.precision == pytest.approx(1e-9)
    (top,) = lib.top_level()
    pts = np.concatenate([p.points for p in top.polygons if p.layer == 2])
    for r in rows:
        if r["kind"] in MARKS:
            m = np.array([float(r["mask_x_mm"]), float(r["mask_y_mm"])])
            near = pts[np.hypot(*(pts - m).T) < 2.0]
            assert (near.min(axis=0) + near.max(axis=0)) / 2 == pytest.approx(m, abs=1e-5)


def test_stage_roles_and_manifest_notes(tmp_path):
    d = preset("1.0mm")
    ctx, man, rows = _build(tmp_path / "a", d)
    roles = set(man["artifacts"])
    assert {"mask_pdf", "mask_svg", "mask_dxf", "fiducials_csv"} <= roles
    assert "mask_gds" not in roles  # only when asked
    assert list(rows[0]) == ["id", "kind", "size_mm", "part_x_mm", "part_y_mm", "mask_x_mm",
                             "mask_y_mm"]
    reg = man["registration"]
    assert "standing" in reg["fiducial_relief"]["master"]
    assert "recessed" in reg["fiducial_relief"]["substrate"]
    assert reg["toner_side"] == "down" and reg["mirrored"] is True
    assert set(reg["scale_bars_mm"]) == {"x", "y"}
    assert "rotation_mrad_ccw" in reg["readouts"]
    ids = {f["id"] for f in man["fiducials"]}
    assert {r["id"] for r in rows} == ids
    # the print line says how to print and which way up
    pdf = (tmp_path / "a" / man["artifacts"]["mask_pdf"]["path"]).read_bytes()
    from pypdf import PdfReader

    meta = PdfReader(io.BytesIO(pdf)).metadata
    assert "PRINT AT 100 % / ACTUAL SIZE" in meta.subject and "TONER SIDE DOWN" in meta.subject


def test_stage_refuses_a_margin_too_small(tmp_path):
    d = preset("1.0mm").replace(margin_mm=1.5)
    with pytest.raises(DesignError, match=r"margin_mm=1.5 is too small .*fiducial_size_mm=1"):
        stage_mask(BuildContext(design=d, out_dir=tmp_path))
    assert not any(tmp_path.iterdir())  # nothing written


def test_bad_options_are_refused(tmp_path):
    d = preset("2.3mm")
    for opts, needle in (({"toner_side": "sideways"}, "toner-side='sideways'"),
                         ({"scale_x": 1.2}, "scale-x=1.2"),
                         ({"lattice": "hexes"}, "mask-lattice='hexes'")):
        with pytest.raises(OptionError, match=needle):
            stage_mask(BuildContext(design=d, out_dir=tmp_path,
                                    options=BuildOptions(mask=MaskOptions(**opts))))


def test_cli_mask_writes_its_own_manifest(tmp_path, capsys):
    from substrate.cli import main

    design = tmp_path / "d.json"
    preset("2.3mm").save(design)
    out = tmp_path / "m"
    assert main(["mask", "--design", str(design), "--toner-side", "up", "--scale-x", "1.002",
                 "--gds", "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    roles = {"mask_pdf", "mask_svg", "mask_dxf", "mask_gds", "fiducials_csv"}
    assert roles <= set(man["artifacts"])
    assert man["design"]["name"] == "reflectance-2.3mm" and "derived" in man
    assert man["registration"]["printer_scale"]["x"] == 1.002
    for a in man["artifacts"].values():
        assert (out / a["path"]).stat().st_size == a["bytes"]
    # a margin too small: one line, exit 2
    bad = tmp_path / "bad.json"
    preset("2.3mm").replace(margin_mm=1.5).save(bad)
    capsys.readouterr()
    assert main(["mask", "--design", str(bad), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "margin_mm=1.5 is too small" in err[0]


def test_calibration_sheet_bars_at_scale(tmp_path):
    """Bars of at least 100 mm on A4, drawn 1/F: the printed end-to-end tick distance times F
    is the nominal length (ticks measured in the PDFium raster)."""
    from registration.artwork import write_pdf
    from registration.calibration import calibration_artwork

    f = 1.004
    art, info = calibration_artwork((210.0, 297.0), scale_x=f)
    assert min(info["bars_mm"].values()) >= 100
    p = write_pdf(art, tmp_path / "cal.pdf")
    dark, page = _render(p, dpi=254)  # 10 px/mm is enough for tick centroids on A4
    assert page == pytest.approx((210.0, 297.0), abs=1e-4)  # MediaBox: 4 decimals of a pt
    cen, size = _components(dark, page)
    lx = info["bars_mm"]["x"]
    ox, oy = info["bar_x_start_mm"]
    # the x bar with its ticks is one component; find its first and last major tick instead
    # through the column profile of the tick band (just above the baseline)
    px, py = page[0] / dark.shape[1], page[1] / dark.shape[0]
    y_band = oy + 2.2  # between the 5 mm (1.8) and 10 mm (2.6) tick tips: only 10 mm ticks
    row = int(round((page[1] - y_band) / py))
    prof = dark[row - 1:row + 2].mean(axis=0)
    from scipy import ndimage

    lab, n = ndimage.label(prof > 0.05)
    xs = np.array(ndimage.center_of_mass(prof, lab, np.arange(1, n + 1)))[:, 0]
    xs = (xs + 0.5) * px
    ticks = xs[(xs > 10) & (xs < 200)]
    assert len(ticks) == lx // 10 + 1
    measured = ticks[-1] - ticks[0]
    assert measured * f == pytest.approx(lx, abs=0.02)
    assert measured == pytest.approx(lx / f, abs=0.02)
    assert not math.isclose(measured, lx, abs_tol=0.2)  # the compensation is really there


@pytest.mark.parametrize("name,changes", [
    ("1.0mm", {}),
    ("2.3mm", {"fiducial_kind": "dot", "fiducial_size_mm": 0.5, "margin_mm": 3.0}),
    ("1.0mm", {"pin_holes": True, "margin_mm": 6.0, "size_mm": (60.0, 45.0)}),
])
def test_artwork_never_covers_a_dimple_and_stays_on_the_page(name, changes):
    """Every dark element keeps 0.1 mm from every rim (the printed image owns the dimples)
    and lies inside the page; checked on edge samples of every drawn loop."""
    from scipy.spatial import cKDTree

    from registration.mask import mask_artwork

    d = preset(name).replace(**changes)
    W, H = d.size_mm
    art, t, _ = mask_artwork(d, toner_side="up")
    tree = cKDTree(d.lattice.centers)
    for lay in art.layers:
        for p in lay.pieces:
            for lp in p.loops():
                a, b = lp, np.roll(lp, -1, axis=0)
                pts = np.concatenate([a + f * (b - a) for f in np.linspace(0, 1, 6)])
                assert pts.min() >= -1e-9 and (pts <= [W + 1e-9, H + 1e-9]).all(), lay.name
                if lay.name == "outline":
                    continue
                dist, _ = tree.query(pts)
                assert dist.min() - d.dimple_diameter_mm / 2 >= 0.1 - 1e-9, lay.name


def test_mask_files_repeat_across_hash_seeds(tmp_path):
    """Python randomises string hashing per process, and with it the order of sets; the
    artwork (ezdxf's CLASS section iterates one) must not depend on it."""
    import hashlib
    import os
    import subprocess
    import sys

    code = ("import sys; from pathlib import Path; from substrate import preset; "
            "import substrate.pipeline.builder as b; from substrate.pipeline.stages import stage_mask; "
            "b.STAGES = (('mask', stage_mask),); "
            "b.build(preset('1.0mm').replace(size_mm=(14.0, 14.0), margin_mm=3.0, fiducial_kind='none'), "
            "Path(sys.argv[1]))")
    digests = []
    for seed in ("1", "2", "3", "4"):
        out = tmp_path / seed
        env = {**os.environ, "PYTHONHASHSEED": seed}
        subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env)
        digests.append({p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.iterdir())})
    assert all(d == digests[0] for d in digests[1:])


@pytest.mark.parametrize("toner", ["up", "down"])
def test_mask_for_the_master_follows_its_mirrored_frame(toner):
    """The master's files are mirrored (x -> W - x), so a mask laid on the master puts each
    mark at the mirror of where a mask on the substrate puts it."""
    from registration.fiducials import place_fiducials
    from registration.mask import mask_artwork
    from substrate import preset

    d = preset("1.0mm")
    w = d.size_mm[0]
    xy = np.array([[f.x_mm, f.y_mm] for f in place_fiducials(d)])
    _, t_sub, _ = mask_artwork(d, toner_side=toner, polarity="substrate")
    _, t_mas, _ = mask_artwork(d, toner_side=toner, polarity="master")
    on_sub = t_sub.points(xy)
    on_mas = t_mas.points(xy)
    np.testing.assert_allclose(on_mas[:, 0], w - on_sub[:, 0], atol=1e-9)
    np.testing.assert_allclose(on_mas[:, 1], on_sub[:, 1], atol=1e-9)
