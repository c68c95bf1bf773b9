"""Mask artwork at exact scale: the PDF rasterized by a real renderer (PDFium) against
coordinates the test derives itself from the part positions (mirror x -> W - x and scale 1/F
about the sheet centre, written out in conftest.py); the mask stage, its options and its
command."""

import io
import json

import numpy as np
import pytest

from registration.fiducials import VERNIER_PITCH_MM, place_fiducials
from registration.mask import MaskOptions, check_printer_factors, mask_artwork
from substrate import DesignError, preset
from substrate.errors import OptionError
from substrate.pipeline import BuildContext, BuildOptions
from substrate.pipeline.stages import stage_mask

#: bound for the centroid of each mark against its manifest coordinates (mm)
CENTROID_TOL_MM = 10e-3
MARKS = ("cross", "dot")


@pytest.mark.parametrize("toner,sx,sy,kind", [
    ("down", 1.0, 1.0, "cross"),
    ("up", 1.0, 1.0, "dot"),
    ("down", 1.003, 0.997, "cross"),
    ("up", 0.996, 1.004, "cross"),
])
def test_pdf_marks_land_on_their_manifest_coordinates(tmp_path, toner, sx, sy, kind, render,
                                                      components, build, expected_mask_xy):
    d = preset("1.0mm").replace(fiducial_kind=kind)
    W, H = d.size_mm
    _, man, rows = build(tmp_path, d, toner_side=toner, scale_x=sx, scale_y=sy)
    assert man["registration"]["toner_side"] == toner
    assert man["registration"]["mirrored"] is (toner == "down")
    # the CSV's mask frame: mirror, then scale about the sheet centre
    for r in rows:
        ex, ey = expected_mask_xy(float(r["part_x_mm"]), float(r["part_y_mm"]), W, H,
                                  toner == "down", sx, sy)
        assert float(r["mask_x_mm"]) == pytest.approx(ex, abs=1e-6)
        assert float(r["mask_y_mm"]) == pytest.approx(ey, abs=1e-6)
    # and the manifest's fiducials are the CSV's part coordinates
    assert [f["id"] for f in man["fiducials"]] == [r["id"] for r in rows]
    assert np.allclose([(f["x_mm"], f["y_mm"]) for f in man["fiducials"]],
                       [(float(r["part_x_mm"]), float(r["part_y_mm"])) for r in rows], atol=1e-6)
    dark, page = render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    assert page == pytest.approx((W, H), abs=1e-4)  # the page is the plate, in mm
    cen, size = components(dark, page)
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


def test_pdf_vernier_reads_five_micrometres(tmp_path, render, components, build):
    """The printed vernier pitch differs from the part's main scale by 5 um per bar."""
    d = preset("1.0mm")
    _, man, rows = build(tmp_path, d, toner_side="up")
    dark, page = render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    cen, size = components(dark, page)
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


def test_lattice_layer_dots_on_the_dimple_centres(tmp_path, render, components, build,
                                                  expected_mask_xy):
    d = preset("2.3mm")
    W, H = d.size_mm
    _, man, rows = build(tmp_path, d, toner_side="down", scale_x=1.002, lattice="dots",
                         csv_dimples=True)
    dimples = [r for r in rows if r["kind"] == "dimple"]
    assert len(dimples) == d.dimple_count
    dark, page = render(tmp_path / man["artifacts"]["mask_pdf"]["path"])
    cen, _ = components(dark, page)
    c = d.lattice.centers
    exp = np.array(expected_mask_xy(c[:, 0], c[:, 1], W, H, True, 1.002, 1.0)).T
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(cen).query(exp)
    assert dist.max() <= CENTROID_TOL_MM


def test_stage_roles_and_manifest_notes(tmp_path, build):
    d = preset("1.0mm")
    _, man, rows = build(tmp_path / "a", d)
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


@pytest.mark.parametrize("sx,sy", [(1.0, 1.0), (0.96, 1.04), (1.003, 0.997), (1, 1),
                                   (0.95, 1.05)])
def test_printer_factors_in_range_pass(sx, sy):
    check_printer_factors(sx, sy)


@pytest.mark.parametrize("sx,sy,needle", [
    (1.2, 1.0, "scale-x=1.2 must be a measured printer factor within 0.95 .. 1.05"),
    (1.0, 1.2, "scale-y=1.2 must be a measured printer factor within 0.95 .. 1.05"),
    (float("nan"), 1.0, "scale-x=nan must be a measured printer factor within 0.95 .. 1.05"),
    (1.0, float("nan"), "scale-y=nan must be a measured printer factor within 0.95 .. 1.05"),
    (0.9499, 1.0, "scale-x=0.9499 must be a measured printer factor within 0.95 .. 1.05"),
])
def test_printer_factors_out_of_range_are_refused_naming_the_value(sx, sy, needle):
    with pytest.raises(OptionError) as ei:
        check_printer_factors(sx, sy)
    assert str(ei.value) == needle
    with pytest.raises(OptionError) as ei:  # the mask options refuse them the same way
        MaskOptions(scale_x=sx, scale_y=sy)
    assert str(ei.value) == needle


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


@pytest.mark.parametrize("name,changes", [
    ("1.0mm", {}),
    ("2.3mm", {"fiducial_kind": "dot", "fiducial_size_mm": 0.5, "margin_mm": 3.0}),
    ("1.0mm", {"pin_holes": True, "margin_mm": 6.0, "size_mm": (60.0, 45.0)}),
])
def test_artwork_never_covers_a_dimple_and_stays_on_the_page(name, changes):
    """Every dark element keeps 0.1 mm from every rim (the printed image owns the dimples)
    and lies inside the page; checked on edge samples of every drawn loop."""
    from scipy.spatial import cKDTree

    d = preset(name).replace(**changes)
    W, H = d.size_mm
    art, t, _ = mask_artwork(d, opts=MaskOptions(toner_side="up"))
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


@pytest.mark.parametrize("toner", ["up", "down"])
def test_mask_for_the_master_follows_its_mirrored_frame(toner):
    """The master's files are mirrored (x -> W - x), so a mask laid on the master puts each
    mark at the mirror of where a mask on the substrate puts it."""
    d = preset("1.0mm")
    w = d.size_mm[0]
    xy = np.array([[f.x_mm, f.y_mm] for f in place_fiducials(d)])
    _, t_sub, _ = mask_artwork(d, opts=MaskOptions(toner_side=toner, polarity="substrate"))
    _, t_mas, _ = mask_artwork(d, opts=MaskOptions(toner_side=toner, polarity="master"))
    on_sub = t_sub.points(xy)
    on_mas = t_mas.points(xy)
    np.testing.assert_allclose(on_mas[:, 0], w - on_sub[:, 0], atol=1e-9)
    np.testing.assert_allclose(on_mas[:, 1], on_sub[:, 1], atol=1e-9)
