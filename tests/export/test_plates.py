"""Plates that are not plain rectangles, built and read back: a 100 mm wafer with its SEMI
flat, a round insert with keep-outs (ejector pins, a gate, a label), a rounded and a
chamfered rectangle, a polygon, a round plate with a notch. STEP reloads in OCC as one valid
solid of the analytic volume, STL is watertight within its chordal bound, and the height
map, the grayscale GDS, the reference profiles, the sag-table region, the instanced master
and the spec sheet follow the outline. Every check is against formulas written here (marks:
fiducial_kind "none"; the marks on round plates belong to registration)."""

import math

import numpy as np
import pytest
from cap_oracle import cap

from substrate import preset
from substrate.export.step import write_step
from substrate.export.stl import write_stl

#: the 100 mm wafer's dimples fill a band along its flat (the flat and the arc clip it; a
#: full wafer of 1.0 mm dimples takes OCC minutes to reload, see bench/bench_plates.py)
WAFER = dict(name="wafer", outline={"shape": "wafer", "diameter_mm": 100}, margin_mm=1.0,
             field_outline={"shape": "rectangle", "origin_mm": [0, 0], "size_mm": [100, 10]})
INSERT = dict(name="insert", outline={"shape": "round", "diameter_mm": 40, "flat_mm": 10},
              margin_mm=1.0, clearance_mm=0.3, keep_outs=[
                  {"shape": "circle", "center_mm": [10, 20], "diameter_mm": 4},  # ejector pins
                  {"shape": "circle", "center_mm": [30, 20], "diameter_mm": 4},
                  {"shape": "rectangle", "origin_mm": [17, 34], "size_mm": [6, 4]},  # gate
                  {"shape": "polygon", "points_mm": [[13, 7], [27, 7], [27, 11], [13, 11]]}])
PLATES = {
    "wafer": ("1.0mm", WAFER),
    "insert": ("2.3mm", INSERT),
    "rounded": ("1.0mm", dict(outline={"shape": "rectangle", "size_mm": [16, 14],
                                       "corner_radius_mm": 4}, margin_mm=0.5)),
    "chamfered": ("1.0mm", dict(outline={"shape": "rectangle", "size_mm": [16, 14],
                                         "chamfer_mm": 4}, margin_mm=0.5)),
    "polygon": ("1.0mm", dict(outline={"shape": "polygon", "points_mm": [
        [0, 0], [18, 0], [18, 8], [9, 14], [0, 8]]}, margin_mm=0.5)),
    "notched": ("1.0mm", dict(outline={"shape": "round", "diameter_mm": 20, "notch": True},
                              margin_mm=0.5)),
}
YF_40 = 20 - math.sqrt(20**2 - 5**2)  # the insert's flat: y of the chord of 10 mm
YF_100 = 50 - math.sqrt(50**2 - 16.25**2)  # the wafer's 32.5 mm SEMI flat


def plate(name):
    base, kw = PLATES[name]
    return preset(base).replace(fiducial_kind="none", **kw)


def _area(name):
    """Plate areas from the closed forms."""
    if name in ("wafer", "insert"):
        R, L = (50.0, 32.5) if name == "wafer" else (20.0, 10.0)
        th = 2 * math.asin(L / (2 * R))
        return math.pi * R**2 - R**2 * (th - math.sin(th)) / 2
    if name == "rounded":
        return 16 * 14 - (4 - math.pi) * 16
    if name == "chamfered":
        return 16 * 14 - 2 * 16
    if name == "notched":  # the circle less the V (apex 1 mm in, 90 deg) and its segment
        R, k = 10.0, -9.0  # the apex's height above the centre
        t = (k + math.sqrt(2 * R**2 - k**2)) / 2  # where the V's sides meet the circle
        th = 2 * math.asin(t / R)
        return math.pi * R**2 - t * t - R**2 * (th - math.sin(th)) / 2
    return 18 * 8 + 18 * 6 / 2


def _arc_length(name):
    """Length of the curved part of the outline (where a polyline leaves the exact edge)."""
    return {"wafer": 100 * (math.pi - math.asin(32.5 / 100)),
            "insert": 40 * (math.pi - math.asin(10 / 40)),
            "rounded": 2 * math.pi * 4, "notched": 2 * math.pi * 10}.get(name, 0.0)


def _cap(d_mm):
    c = cap(d_mm)
    return c.R_mm, c.h_mm, c.volume_mm3


def test_the_plates_hold_dimples_and_the_analytic_areas():
    for name in PLATES:
        d = plate(name)
        assert d.dimple_count > 40, name
        assert d.plate_outline.area == pytest.approx(_area(name), rel=1e-12)


# the insert (arcs and a flat) as a master in the fast subset; the other outlines and the
# substrates (the same faces, the caps cut in) in the full run only (2 to 5 s each)
@pytest.mark.parametrize("polarity", ["master", pytest.param("substrate", marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", [n if n == "insert" else pytest.param(n, marks=pytest.mark.slow)
                                  for n in sorted(PLATES)])
def test_step_of_each_outline_is_one_valid_solid_of_the_analytic_volume(tmp_path, name, polarity,
                                                                        read_step):
    d = plate(name)
    info = read_step(write_step(d, tmp_path / "p.step", polarity=polarity)[0])
    assert info["solids"] == 1 and info["valid"]
    assert info["edge_face_counts"] == [2]
    n = d.dimple_count
    assert len(info["spheres"]) == n
    _, _, vcap = _cap(d.dimple_diameter_mm)
    want = _area(name) * d.base_thickness_mm + (n if polarity == "master" else -n) * vcap
    assert info["volume"] == pytest.approx(want, rel=1e-7)


@pytest.mark.parametrize("polarity", ["master", "substrate"])
@pytest.mark.parametrize("name", sorted(PLATES))
def test_stl_of_each_outline_is_watertight_within_its_chordal_bound(tmp_path, name, polarity,
                                                                    load_stl):
    d = plate(name)
    tol = 0.01
    p, info = write_stl(d, tmp_path / "p.stl", polarity=polarity, tolerance_mm=tol)
    m = load_stl(p)
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    assert (m.area_faces > 1e-12).all()
    R, h, vcap = _cap(d.dimple_diameter_mm)
    n = d.dimple_count
    exact = _area(name) * d.base_thickness_mm + (n if polarity == "master" else -n) * vcap
    # caps within tol (cap area + land) and the outline's arcs within tol over the thickness
    bound = n * 2 * math.pi * R * h * tol + _arc_length(name) * d.base_thickness_mm * tol
    assert abs(m.volume - exact) <= bound


def _inside_insert(x, y):
    """On the insert's plate: in the circle and above the flat (the outline is symmetric
    about x = 20, so the master's mirrored frame is the same)."""
    return (np.hypot(x - 20, y - 20) < 20) & (y > YF_40)


def _edge_distance_insert(x, y):
    return np.minimum(np.abs(np.hypot(x - 20, y - 20) - 20), np.abs(y - YF_40))


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_heightmap_pixels_off_the_plate_are_not_plate_and_keep_outs_are_land(tmp_path, polarity):
    from scipy.spatial import cKDTree

    from substrate.export.heightmap import read_heightmap_png, write_heightmap_png

    d = plate("insert")
    p, meta = write_heightmap_png(d, tmp_path / "h.png", pixel_um=50, polarity=polarity)
    z, text = read_heightmap_png(p)
    ny, nx = z.shape
    px = 0.05
    x = (np.arange(nx) + 0.5) * px
    y = d.size_mm[1] - (np.arange(ny) + 0.5) * px
    X, Y = np.meshgrid(x, y)
    on = _inside_insert(X, Y)
    sure = _edge_distance_insert(X, Y) > 1e-3
    z0 = float(text["height_at_level_0_mm"])
    dz = float(text["height_um_per_level"]) * 1e-3
    assert (np.abs(z[~on & sure] - z0) < 1e-12).all()  # level 0 off the plate
    assert meta["outside_pixels"] > 0.05 * nx * ny
    assert abs(meta["plate_pixels"] - int(on.sum())) <= int((~sure).sum())
    # on the plate: the sphere formula about the nearest dimple, land elsewhere
    R, h, _ = _cap(2.3)
    c = d.lattice.centers.copy()
    if polarity == "master":
        c[:, 0] = d.size_mm[0] - c[:, 0]
    rho, _ = cKDTree(c).query(np.column_stack([X[on], Y[on]]))
    dep = np.where(rho < 1.15, np.sqrt(np.maximum(R**2 - rho**2, 0)) - (R - h), 0.0)
    t = d.base_thickness_mm
    want = t + dep if polarity == "master" else t - dep
    assert np.abs(z[on] - want).max() <= dz / 2 + 1e-9
    # the plate mask beside it: 255 on the plate, 0 off it, pixel for pixel
    from PIL import Image

    from substrate.export.heightmap import write_plate_mask_png

    mp, mmeta = write_plate_mask_png(d, tmp_path / "m.png", pixel_um=50, polarity=polarity)
    with Image.open(mp) as im:
        mask = np.asarray(im)
    assert mask.shape == z.shape and set(np.unique(mask)) == {0, 255}
    assert ((mask == 255) == on)[sure].all()
    assert mmeta["plate_pixels"] == meta["plate_pixels"] == int((mask == 255).sum())
    # the keep-outs are land: the pin holes' pixels sit at the plate top
    for cx in (10.0, 30.0):
        cx = d.size_mm[0] - cx if polarity == "master" else cx
        ko = np.hypot(X - cx, Y - 20) < 2.0
        assert (np.abs(z[ko] - t) <= dz / 2).all()


def _gds_sites(path):
    import gdstk

    lib = gdstk.read_gds(str(path))
    top = next(c for c in lib.cells if c.name == "TOP")
    out = []
    for r in top.references:
        if r.cell_name != "CAP":
            continue
        offs = [(0.0, 0.0)] if r.repetition.size == 0 else r.repetition.get_offsets()
        out += [(r.origin[0] + a, r.origin[1] + b) for a, b in offs]
    marks = next(c for c in lib.cells if c.name == "MARKS")
    return np.array(out) / 1e3, [q for q in marks.polygons if q.layer == 1]


@pytest.mark.parametrize("polarity", ["master", "substrate"])
@pytest.mark.parametrize("name", ["insert", "wafer", "polygon", "notched"])
def test_grayscale_gds_places_one_cap_on_each_real_site_and_draws_the_outline(
        tmp_path, name, polarity):
    from substrate.export.gds_levels import layer_map_text, write_grayscale_gds

    d = plate(name)
    p, meta = write_grayscale_gds(d, tmp_path / "g.gds", polarity=polarity, levels=8)
    sites, outline = _gds_sites(p)
    assert len(sites) == d.dimple_count == meta["dimples"]
    want = d.lattice.centers.copy()
    if polarity == "master":
        want[:, 0] = d.size_mm[0] - want[:, 0]
    key = lambda a: a[np.lexsort((np.round(a[:, 0], 4), np.round(a[:, 1], 4)))]  # noqa: E731
    assert np.abs(key(sites) - key(want)).max() < 3e-6  # the 2 nm drift bound, and rounding
    # one polygon, or pieces of at most 4,095 points (a wafer's 6,286-point outline is split
    # so that no GDSII record reaches 32 kB) that tile the outline
    assert len(outline) == 1 or all(len(q.points) <= 4095 for q in outline)
    assert sum(q.area() for q in outline) / 1e6 == pytest.approx(_area(name), rel=1e-5)
    assert "1/0 : outline" in layer_map_text(d, 8, "datatype", polarity, p.name)


@pytest.mark.parametrize("name", ["insert", "wafer"])
@pytest.mark.parametrize("line", ["row_x", "row_60"])
def test_profile_lines_run_along_the_fullest_row_and_end_at_the_outline(name, line):
    from substrate.export.profiles import lattice_line, reference_profile

    d = plate(name)
    ln = lattice_line(d, line)
    prof = reference_profile(d, ln, polarity="substrate", step_mm=0.005)
    ang = math.radians(60.0 if line == "row_60" else 0.0)
    u = np.array([math.cos(ang), math.sin(ang)])
    nrm = np.array([-u[1], u[0]])
    c = d.lattice.centers
    lines = np.round((c @ nrm) / (d.pitch_mm * math.sqrt(3) / 2))
    _, counts = np.unique(lines, return_counts=True)
    assert len(prof.crossings) == counts.max()
    assert max(e for _, e in prof.crossings) < 1e-9  # through the centres
    R = 50.0 if name == "wafer" else 20.0
    yf = YF_100 if name == "wafer" else YF_40
    for end in (ln.start_mm, ln.end_mm):
        on_arc = abs(math.hypot(end[0] - R, end[1] - R) - R) < 2e-3
        on_flat = abs(end[1] - yf) < 1e-9
        assert on_arc or on_flat


def test_a_profile_between_points_must_start_and_end_on_the_round_plate():
    from substrate.errors import OptionError
    from substrate.export.profiles import point_line

    d = plate("insert")
    point_line(d, (2.0, 20.0), (38.0, 20.0))  # on the plate
    with pytest.raises(OptionError, match="round plate"):
        point_line(d, (1.0, 1.0), (20.0, 20.0))  # a corner of the box, off the circle
    with pytest.raises(OptionError, match="round plate"):
        point_line(d, (20.0, 20.0), (20.0, 0.3))  # below the flat


@pytest.mark.parametrize("name", ["insert", "wafer"])
def test_sag_table_region_sits_on_a_dimple_with_six_neighbours(tmp_path, name):
    from substrate.export.gridsag import write_sag_xyz

    d = plate(name)
    _, meta = write_sag_xyz(d, tmp_path / "s.txt", pixel_um=20, polarity="substrate")
    cx, cy = meta["region_centre_mm"]
    c = d.lattice.centers
    dist = np.hypot(c[:, 0] - cx, c[:, 1] - cy)
    assert dist.min() < 1e-9
    assert int(np.sum(np.abs(dist - d.pitch_mm) < 1e-6)) == 6


def test_instanced_master_of_the_insert(tmp_path, read_step):
    from substrate.export.step_cell import write_instanced_step, write_lattice_table

    d = plate("insert")
    p, meta = write_instanced_step(d, tmp_path / "i.step")
    info = read_step(p)
    n = d.dimple_count
    assert meta["instances"] == n and info["solids"] == n + 1 and info["valid"]
    _, _, vcap = _cap(2.3)
    # separate solids: OCC integrates each cap on its own (test_step_cell.py allows 1e-6)
    assert info["volume"] == pytest.approx(_area("insert") * d.base_thickness_mm + n * vcap,
                                           rel=1e-6)
    rows = (tmp_path / "t.csv")
    write_lattice_table(d, rows, "cap.step")
    body = [ln for ln in rows.read_text().splitlines() if ln and ln[0].isdigit()]
    assert len(body) == n


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wafer_full", "insert"])
def test_spec_sheet_of_a_wafer_and_a_round_insert_keeps_its_layout(tmp_path, name, pdf_layout):
    from substrate.export.spec_sheet import spec_data, write_spec_pdf

    d = (preset("2.3mm").replace(name="wafer", outline={"shape": "wafer", "diameter_mm": 100},
                                 margin_mm=3.0, fiducial_kind="none")
         if name == "wafer_full" else plate("insert"))
    data = spec_data(d, {}, fiducials=[])
    sub = data["substrate"]
    assert sub["outline"]["shape"] == ("wafer" if name == "wafer_full" else "round")
    assert sub["plate_area_mm2"] == pytest.approx(_area("wafer" if name == "wafer_full"
                                                        else "insert"), rel=1e-12)
    assert sub["clearance_mm"] == d.clearance_mm
    assert len(sub["keep_outs"]) == len(d.keep_outs)
    assert "field_outline" in sub
    assert "SEMI M1" in sub["outline"]["description"] if name == "wafer_full" else \
        "flat 10 mm" in sub["outline"]["description"]
    path = write_spec_pdf(d, data, tmp_path / "s.pdf")
    if name == "insert":
        import pdfplumber

        with pdfplumber.open(path) as pdf:  # parsed once: the layout and the text read from it
            assert pdf_layout.faults(path, pdf=pdf) == []
            text = "\n".join(pg.extract_text() for pg in pdf.pages)
    else:  # the layout of wafer sheets: test_spec_layout.py (100 mm and 150 mm, with marks)
        import pypdfium2 as pdfium

        doc = pdfium.PdfDocument(str(path))
        try:
            text = "\n".join(doc[i].get_textpage().get_text_range() for i in range(len(doc)))
        finally:
            doc.close()
    assert "Plate outline" in text and "Orientation" in text
    assert ("\u00d8 100 mm" if name == "wafer_full" else "\u00d8 40 mm") in text
    if name == "insert":
        assert "K1" in text and "K4" in text


@pytest.mark.parametrize("name", ["notched", "square"])
def test_the_preview_follows_the_outline(tmp_path, name):
    """Seen from above, the corners of a round plate's box are background and its centre is
    plate; a square plate of the same box (the control) is plate at its corners too."""
    from substrate.export.preview import BACKGROUND_RGB, _camera, render_view

    d = plate("notched") if name == "notched" else preset("1.0mm").replace(
        size_mm=(20.0, 20.0), margin_mm=0.5, fiducial_kind="none")
    t = d.base_thickness_mm
    inset = 1.0  # 1 mm in from each corner of the box: 3.1 mm off the circle
    pts = np.array([[inset, inset, t], [20 - inset, inset, t], [inset, 20 - inset, t],
                    [20 - inset, 20 - inset, t], [10, 10, t], [10, 0.3, t]])
    cam = _camera((10, 10, t / 2), 20, 89.0, 0.0, 1.55)  # nearly straight down
    img, _, uv, _ = render_view(d, (0.0, 20.0, 0.0, 20.0), 200, "substrate", 0.0, cam,
                                tmp_path / "v.png", extra_points=pts)
    bg = np.array(BACKGROUND_RGB) * 255

    def is_bg(u, v):
        px = img[int(round(v)), int(round(u)), :3].astype(float)
        return bool(np.abs(px - bg).max() < 3)

    corners = [is_bg(u, v) for u, v in uv[:4]]
    assert not is_bg(*uv[4])  # the centre is plate
    if name == "notched":
        assert all(corners)
        assert is_bg(*uv[5])  # inside the notch (0.3 mm above the circle's bottom, 1 mm V)
    else:
        assert not any(corners)


def test_mask_template_holds_only_real_dimples_of_the_insert():
    from substrate.export.mask_template import mask_template

    d = plate("insert")
    c = mask_template(d, samples=8)["centers_mm"]
    assert len(c) == d.dimple_count
    rim = 1.15 + 0.3  # rim radius and clearance
    assert (np.hypot(c[:, 0] - 20, c[:, 1] - 20) <= 20 - 1.15 - 1.0 + 1e-9).all()
    assert (c[:, 1] - YF_40 >= 1.15 + 1.0 - 1e-9).all()  # clear of the flat by the margin
    for cx in (10.0, 30.0):  # the pins: 2 mm radius
        assert (np.hypot(c[:, 0] - cx, c[:, 1] - 20) >= 2.0 + rim - 1e-9).all()
