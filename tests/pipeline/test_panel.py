"""A 2 x 3 panel built through the stages: the STEP reloaded by OCC (one valid closed solid,
volume = sheet x thickness + N caps + every mark, from the formulas), the STL watertight,
the fiducials (unique, each part's inside its part, a chiral set of panel marks), the
serials, the manifest's ``parts`` and ``panel``, the mask artworks (rendered), and
``substrate check --part K`` on a profile generated here from the cap geometry.

The part: 32 x 32 mm of the 2.3 mm preset, margin 5 mm (see tests/model/test_panel.py)."""

import itertools
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from cap_oracle import cap

from registration.fiducials import VERNIER_BAR_MM, VERNIER_INDEX_MM, VERNIER_LENGTH_MM
from substrate import preset
from substrate.cli import main
from substrate.pipeline import BuildContext, BuildOptions, write_manifest
from substrate.pipeline.stages import stage_cad, stage_centers, stage_mask

#: every test here builds or reloads a panel (a 2 x 3 STEP takes OCC 20 s to read)
pytestmark = pytest.mark.slow

PART = dict(name="cp", size_mm=(32.0, 32.0), margin_mm=5.0)
PANEL = {"rows": 2, "columns": 3, "street_mm": 1.0, "border_mm": 6.0}


def part_alone():
    return preset("2.3mm").replace(**PART)


@pytest.fixture(scope="module")
def built(made_once):
    """The panel's centres, CAD and mask, made once a run; ``(design, run, manifest)`` with
    ``run`` the build's folder, artifacts and options as the tests read them."""
    d = part_alone().replace(panel=PANEL)
    options = BuildOptions(polarities=("master",))

    def make(out):
        ctx = BuildContext(design=d, out_dir=out, options=options)
        ctx.options.check(d)
        for fn in (stage_centers, stage_cad, stage_mask):
            fn(ctx)
        write_manifest(ctx)

    out = made_once("panel-2x3", make)
    man = json.loads((out / "manifest.json").read_text())
    return d, SimpleNamespace(out_dir=out, artifacts=man["artifacts"], options=options), man


def test_step_of_a_2x3_panel_reloads_as_one_solid(tmp_path, analytic_cap, read_step):
    """A 2 x 3 panel of a 12 x 10 mm part of the 1.0 mm preset without marks (OCC reads a
    face with the ~1,500 mark and vernier-bar holes of the marked panel in about a minute:
    that one is bench/bench_panel.py): volume = sheet x thickness + N caps."""
    from substrate.export.step import write_step

    part = preset("1.0mm").replace(name="sm", size_mm=(12.0, 10.0), margin_mm=1.0,
                                   fiducial_kind="none")
    d = part.replace(panel={"rows": 2, "columns": 3, "street_mm": 1.0, "border_mm": 3.0})
    info = read_step(write_step(d, tmp_path / "p.step", polarity="master")[0])
    R, h, vcap = analytic_cap(1.0)
    n = 6 * part.dimple_count
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == n
    np.testing.assert_allclose(info["spheres"], R, rtol=1e-9)
    p = 1.05  # x step: 13 pitches (13.65 >= 13); y step: 7 x sqrt(3) pitches (12.73 >= 11)
    w, hh = 2 * 13 * p + 12.0 + 6.0, 7 * math.sqrt(3) * p + 10.0 + 6.0
    assert d.size_mm == pytest.approx((w, hh))
    assert info["volume"] == pytest.approx(w * hh * d.base_thickness_mm + n * vcap, rel=1e-9)


def marks_volume(d):
    """Marks standing on the master: crosses (two arms s x s/5: 0.36 s^2) and vernier combs
    (41 bars, the index bar longer), ``fiducial_height_mm`` high: each part's 4 marks and
    6 combs, and the panel's 4 marks."""
    s, hm = d.fiducial_size_mm, d.fiducial_height_mm
    crosses = len(d.panel) * 4 + 4
    combs = len(d.panel) * 6
    comb_area = 41 * VERNIER_BAR_MM * VERNIER_LENGTH_MM + VERNIER_BAR_MM * VERNIER_INDEX_MM
    return hm * (crosses * 0.36 * s * s + combs * comb_area)


def test_stl_is_watertight_with_every_cap_and_mark(built, analytic_cap):
    import trimesh

    d, ctx, _ = built
    m = trimesh.load(ctx.out_dir / ctx.artifacts["master_stl"]["path"], file_type="stl",
                     process=True)
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    R, h, vcap = analytic_cap(2.3)
    n = d.dimple_count
    w, hh = d.size_mm
    exact = w * hh * d.base_thickness_mm + n * vcap + marks_volume(d)
    # inscribed caps lose at most their area x the chordal tolerance; the marks are polygons
    slack = n * 2 * math.pi * R * h * ctx.options.stl_tolerance_mm
    assert exact - slack <= m.volume <= exact + 1e-6
    assert marks_volume(d) > 2 * slack  # a missing mark set would show


def _chiral(pts):
    """No reflection maps the point set onto itself."""
    pts = np.asarray(pts, float)
    dist = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))

    def area(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    a0 = area(*pts[:3])
    for perm in itertools.permutations(range(len(pts))):
        q = pts[list(perm)]
        if np.allclose(dist[np.ix_(perm, perm)], dist, atol=1e-9) and \
                np.isclose(area(*q[:3]), -a0, atol=1e-9):
            return False
    return True


def test_fiducials_unique_inside_their_parts_and_panel_marks_chiral(built):
    d, _, man = built
    fids = man["fiducials"]
    ids = [f["id"] for f in fids]
    assert len(ids) == len(set(ids)) == 6 * 10 + 4
    parts = {p["id"]: p for p in man["parts"]}
    for f in fids:
        if f["id"].startswith("PF"):
            continue
        x0, y0, x1, y1 = parts[f["id"].split(".")[0]]["bbox_mm"]
        assert x0 < f["x_mm"] < x1 and y0 < f["y_mm"] < y1, f["id"]
    pf = [(f["x_mm"], f["y_mm"]) for f in fids if f["id"].startswith("PF")]
    assert [f["id"] for f in fids if f["id"].startswith("PF")] == ["PF1", "PF2", "PF3", "PF4"]
    assert _chiral(pf)
    for x, y in pf:  # in the border, on the sheet, outside every part
        assert 0 < x < d.size_mm[0] and 0 < y < d.size_mm[1]
        assert all(not (p["bbox_mm"][0] < x < p["bbox_mm"][2]
                        and p["bbox_mm"][1] < y < p["bbox_mm"][3]) for p in man["parts"])
    # each part's set is the part's own, moved by its offset
    own = {f["id"]: f for f in fids if f["id"].startswith("P04.")}
    p4 = parts["P04"]["offset_mm"]
    from registration.fiducials import place_fiducials

    for f in place_fiducials(part_alone()):
        g = own[f"P04.{f.id}"]
        assert (g["x_mm"] - p4[0], g["y_mm"] - p4[1]) == pytest.approx((f.x_mm, f.y_mm))


def test_manifest_parts_and_panel(built):
    d, ctx, man = built
    parts = man["parts"]
    assert [p["id"] for p in parts] == [f"P0{k}" for k in range(1, 7)]
    assert len({p["serial"] for p in parts}) == 6
    w, h = 32.0, 32.0
    for p in parts:
        x0, y0, x1, y1 = p["bbox_mm"]
        assert (x0, y0) == tuple(p["offset_mm"]) and (x1 - x0, y1 - y0) == pytest.approx((w, h))
        assert len(p["fiducials"]) == 10 and all(i.startswith(p["id"] + ".")
                                                 for i in p["fiducials"])
        a = man["artifacts"][p["mask_pdf_role"]]
        assert (ctx.out_dir / a["path"]).is_file() and a["serial"] == p["serial"]
        assert p["dimples"] == part_alone().dimple_count
    pan = man["panel"]
    assert (pan["rows"], pan["columns"], pan["parts"]) == (2, 3, 6)
    pitch = 2.4
    assert pan["part_step_mm"] == pytest.approx([14 * pitch, 8 * math.sqrt(3) * pitch])
    assert pan["street_mm"]["asked"] == 1.0
    assert pan["street_mm"]["built_x"] == pytest.approx(14 * pitch - w)
    assert "printed" in pan["serial_labels"]
    assert man["design"]["panel"] == PANEL and man["design"]["size_mm"] == [w, h]
    assert man["derived"]["dimple_count"] == 6 * part_alone().dimple_count
    rows = (ctx.out_dir / man["artifacts"]["fiducials_csv"]["path"]).read_text().splitlines()
    assert len(rows) == 1 + 64


def test_mask_artworks_rendered(built, render):
    import pypdfium2 as pdfium

    d, ctx, man = built
    a = man["artifacts"]
    dark, page = render(ctx.out_dir / a["mask_pdf"]["path"], dpi=254)  # 10 px/mm
    assert page == pytest.approx(d.size_mm, abs=0.01)
    csv = (ctx.out_dir / a["fiducials_csv"]["path"]).read_text().splitlines()
    s = d.fiducial_size_mm
    for row in csv[1:]:
        fid, kind, _, _, _, mx, my = row.split(",")
        if fid.startswith("PF") or fid.endswith(".F1"):
            mx, my = float(mx), float(my)

            def at(x, y):
                return dark[int(round((page[1] - y) * 10)), int(round(x * 10))]

            assert at(mx + 0.55 * s, my + 0.55 * s) < 0.5, fid  # clear window (radius s)
            ring = [at(mx + 1.25 * s * math.cos(t), my + 1.25 * s * math.sin(t))
                    for t in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
            assert min(ring) > 0.5, fid  # dark frame (s .. 1.5 s)
    p3 = next(p for p in man["parts"] if p["id"] == "P03")
    path = ctx.out_dir / a[p3["mask_pdf_role"]]["path"]
    _, part_page = render(path, dpi=127)
    assert part_page == pytest.approx((32.0, 32.0), abs=0.01)
    doc = pdfium.PdfDocument(str(path))
    try:
        subject = doc.get_metadata_dict()["Subject"]
    finally:
        doc.close()
    assert subject.startswith("cp-P03 | ")  # the first print line starts with the serial


def _row_profile(tmp_path):
    """A master line scan along five caps of one row of the part, from the cap formulas:
    z = sqrt(R^2 - rho^2) - (R - h) on each cap, 0 on the land (um), 0.5 um steps."""
    part = part_alone()
    c = part.lattice.centers
    ys = np.unique(np.round(c[:, 1], 9))
    y = ys[len(ys) // 2]
    row = np.sort(c[np.isclose(c[:, 1], y), 0])[:5]
    a = part.dimple_diameter_mm / 2
    R, sag = cap(2 * a)[2:4]  # the part's 70 deg caps
    x0, x1 = row[0] - a - 0.3, row[-1] + a + 0.3
    s = np.arange(0, x1 - x0, 0.5e-3)
    z = np.zeros(len(s))
    for cx in row:
        rho = np.abs(x0 + s - cx)
        on = rho < a
        z[on] = (np.sqrt(R * R - rho[on] ** 2) - (R - sag)) * 1e3
    z += 0.02 * np.random.default_rng(5).standard_normal(len(s))
    p = tmp_path / "row.txt"
    p.write_text("".join(f"{u:.7f}\t{v:.5f}\n" for u, v in zip(s, z, strict=True)))
    return p, (x0, y, x1, y)


def _check(capsys, *args):
    code = main(["check", *map(str, args)])
    out = capsys.readouterr()
    return code, out


def test_check_part_k(built, tmp_path, capsys):
    d, ctx, man = built
    scan, (x0, y, x1, _) = _row_profile(tmp_path)
    manifest = ctx.out_dir / "manifest.json"
    # a diced part on the stage: the line in the part's own coordinates
    code, out = _check(capsys, scan, "--design", manifest, "--part", "P03", "--json",
                       "--line", x0, y, x1, y)
    res = json.loads(out.out)
    assert code == 0, res.get("reasons")
    assert res["part"]["id"] == "P03" and res["part"]["serial"] == "cp-P03"
    assert res["design"]["name"] == "cp-P03" and len(res["dimples"]) == 5
    # the undiced panel: the same line given in panel coordinates of part 5
    ox, oy = next(p for p in man["parts"] if p["id"] == "P05")["offset_mm"]
    code, out = _check(capsys, scan, "--design", manifest, "--part", "5", "--panel-frame",
                       "--line", x0 + ox, y + oy, x1 + ox, y + oy)
    assert code == 0 and "part    P05 (serial cp-P05)" in out.out
    # ... but said to be part 2's, the line runs outside that part: refused in one line
    code, out = _check(capsys, scan, "--design", manifest, "--part", "2", "--panel-frame",
                       "--line", x0 + ox, y + oy, x1 + ox, y + oy)
    assert code == 2 and "lies outside part P02" in out.err
    # without --part a panel of six is refused, in one line, exit 2
    code, out = _check(capsys, scan, "--design", manifest)
    assert code == 2
    err = out.err.strip().splitlines()
    assert len(err) == 1 and "--part K" in err[0] and "6 parts" in err[0]


@pytest.mark.parametrize("toner, sx, sy", [("up", 1.0, 1.0), ("down", 1.004, 0.997)])
def test_panel_artwork_lattice_dots_lie_on_every_panel_dimple(toner, sx, sy):
    """Each part's artwork is moved onto the panel page: its lattice dots must land on the
    panel's dimples after the panel's own mirror (x -> W - x about the sheet centre, toner
    side down) and printer factors (drawn 1/F about the centre)."""
    from registration.mask import MaskOptions
    from registration.panel_mask import panel_mask_artwork

    d = part_alone().replace(panel=PANEL)
    art, _, _ = panel_mask_artwork(d, opts=MaskOptions(toner_side=toner, scale_x=sx,
                                                       scale_y=sy, lattice="dots"))
    dots = art.layer("lattice").dots
    W, H = d.size_mm
    c = d.lattice.centers
    x = (c[:, 0] - W / 2) * (-1 if toner == "down" else 1) / sx + W / 2
    y = (c[:, 1] - H / 2) / sy + H / 2
    np.testing.assert_allclose(by_rows(dots), by_rows(np.column_stack([x, y])), atol=1e-9)


def by_rows(c):
    return c[np.lexsort((np.round(c[:, 0], 6), np.round(c[:, 1], 6)))]


def test_panel_on_a_100_mm_wafer_reloads_and_is_watertight(tmp_path, analytic_cap, read_step):
    """Four 12 x 10 mm parts (no marks) on a 100 mm wafer with its 32.5 mm flat: volume =
    (circle less the flat's segment) x thickness + N caps."""
    import trimesh

    from substrate.export.step import write_step
    from substrate.export.stl import write_stl

    part = preset("1.0mm").replace(name="sm", size_mm=(12.0, 10.0), margin_mm=1.0,
                                   fiducial_kind="none")
    d = part.replace(panel={"rows": 2, "columns": 2, "street_mm": 1.0, "border_mm": 3.0,
                            "sheet": {"shape": "wafer", "diameter_mm": 100}})
    info = read_step(write_step(d, tmp_path / "w.step", polarity="substrate")[0])
    R, h, vcap = analytic_cap(1.0)
    n = 4 * part.dimple_count
    assert info["solids"] == 1 and info["valid"] and info["edge_face_counts"] == [2]
    assert len(info["spheres"]) == n
    half = math.asin(32.5 / 100)  # half the angle the flat's chord subtends
    area = math.pi * 50**2 - 50**2 * (2 * half - math.sin(2 * half)) / 2
    assert info["volume"] == pytest.approx(area * d.base_thickness_mm - n * vcap, rel=1e-9)
    p, _ = write_stl(d, tmp_path / "w.stl", polarity="substrate", tolerance_mm=1e-3)
    m = trimesh.load(p, file_type="stl", process=True)
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
