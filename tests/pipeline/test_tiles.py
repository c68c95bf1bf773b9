"""Tiles of a sheet: the tiles' dimple centres, moved back by their offsets, are the untiled
design's (and an independent hex block's); the tile outlines tile the sheet; every tile's
STEP reloads in OCC as one valid solid and the volumes add up to the untiled STEP's; STL
watertight; the jobs in jobs.txt run as they are; the command line's refusals."""

import csv
import json
import math
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import substrate
from substrate import preset
from substrate.cli.main import main
from substrate.errors import DesignError
from substrate.export.step import write_step
from substrate.pipeline.tile_jobs import CSV_COLUMNS, TileJob, made_at, run_tiles
from substrate.pipeline.tiles import plan_tiles, tile_design

D_MM, PITCH_MM, MARGIN_MM = 1.0, 1.05, 4.0
SHEET_MM = (40.0, 30.0)
TILE_MM = (21.0, 16.0)  # 2 columns; the left edge's key mark keeps the middle free: 3 rows


def _hex_block(w, h, m, d=D_MM, p=PITCH_MM):
    """Independent centred hex block: rows along x, odd rows half a pitch on, every rim in
    the plate less its margin."""
    s = p * math.sqrt(3) / 2
    fw, fh = w - 2 * m, h - 2 * m
    rows = int(math.floor((fh - d) / s + 1e-9)) + 1
    n_even = int(math.floor((fw - d) / p + 1e-9)) + 1
    n_odd = n_even if (n_even - 1) * p + p / 2 <= fw - d + 1e-9 else n_even - 1
    width = (n_even - 1) * p + (p / 2 if n_odd == n_even else 0.0)
    x0 = m + (fw - width) / 2
    y0 = m + (fh - (rows - 1) * s) / 2
    pts = [(x0 + i * p + (p / 2 if j % 2 else 0.0), y0 + j * s)
           for j in range(rows) for i in range(n_even if j % 2 == 0 else n_odd)]
    return np.array(pts)


def _inside(poly, xy):
    """Even-odd point in polygon, written here."""
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    px, py = xy[:, :1], xy[:, 1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        hit = ((y0 > py) != (y1 > py)) & (px < x0 + (py - y0) * (x1 - x0) / (y1 - y0))
    return hit.sum(axis=1) % 2 == 1


def _corners(outline):
    return np.array([pc.p0 for pc in outline.pieces])


def _same_points(a, b, tol=1e-6):
    """Same set of points (mm) within ``tol``, no duplicates."""
    assert len(a) == len(b)
    a = a[np.lexsort(np.round(a, 4).T[::-1])]
    b = b[np.lexsort(np.round(b, 4).T[::-1])]
    assert np.abs(a - b).max() < tol
    d = np.hypot(*np.diff(a, axis=0).T)
    assert d.min() > D_MM / 2  # sorted by x then y: no point twice


@pytest.fixture(scope="module")
def sheet():
    return preset("1.0mm").replace(size_mm=SHEET_MM, margin_mm=MARGIN_MM)


@pytest.fixture(scope="module")
def plan(sheet):
    return plan_tiles(sheet, TILE_MM)


#: the CAD tests' sheet: the same plate and caps at 2 mm pitch (208 dimples, so OCC reads
#: fast), cut into 3 x 3 tiles: a middle tile with four seams, corners where four meet
CAD_PITCH_MM = 2.0


@pytest.fixture(scope="module")
def cad_plan(sheet):
    plan = plan_tiles(sheet.replace(pitch_mm=CAD_PITCH_MM), TILE_MM)
    assert plan.shape == (3, 3)
    return plan


@pytest.fixture(scope="module")
def built(cad_plan, tmp_path_factory):
    """Every tile built by the process pool (2 workers), and the untiled STEPs."""
    out = tmp_path_factory.mktemp("tiles")
    run_tiles(cad_plan, out, TileJob(), jobs=2)
    for pol in ("master", "substrate"):
        write_step(cad_plan.sheet, out / f"sheet_{pol}.step", polarity=pol)
    return out


def test_untiled_sheet_is_the_independent_hex_block(sheet):
    _same_points(sheet.lattice.centers, _hex_block(*SHEET_MM, MARGIN_MM), tol=1e-9)


def test_tiles_reassemble_into_the_untiled_centres(plan, sheet):
    assert plan.shape == (3, 2)
    moved = []
    for t in plan.tiles:
        d = tile_design(plan, t)  # the tile's own lattice, in its own frame
        assert d.name == f"{sheet.name}-t{t.row:03d}-{t.column:03d}"
        assert d.fiducial_kind == "none" and d.margin_mm == 0
        moved.append(d.lattice.centers + np.asarray(t.offset))
    _same_points(np.concatenate(moved), _hex_block(*SHEET_MM, MARGIN_MM), tol=1e-9)


def test_tile_outlines_tile_the_sheet_and_hold_whole_dimples(plan):
    W, H = SHEET_MM
    areas = [t.outline.area for t in plan.tiles]
    assert sum(areas) == pytest.approx(W * H, rel=1e-12)
    pts = np.random.default_rng(1).uniform([0, 0], [W, H], size=(20000, 2))
    count = np.zeros(len(pts), int)
    rim = D_MM / 2
    for t in plan.tiles:
        poly = _corners(t.outline) + np.asarray(t.offset)
        count += _inside(poly, pts)
        w, h = t.size
        assert w <= TILE_MM[0] + 1e-9 and h <= TILE_MM[1] + 1e-9
        # every rim whole inside: its centre at least rim + half the land from each edge
        a, b = poly, np.roll(poly, -1, axis=0)
        c = t.centers[:, None, :]
        u = np.clip(((c - a) * (b - a)).sum(-1) / ((b - a) ** 2).sum(-1), 0, 1)
        dist = np.hypot(*(c - a - u[..., None] * (b - a)).transpose(2, 0, 1)).min(axis=1)
        assert dist.min() >= rim + (PITCH_MM - D_MM) / 2 - 1e-9
        assert _inside(poly, t.centers).all()
    assert (count == 1).all()  # no gap, no overlap


def test_seams_keep_the_lattice_and_avoid_the_marks(plan, sheet):
    o = sheet.lattice.origin
    s = PITCH_MM * math.sqrt(3) / 2
    for x in plan.seams_x:  # a quarter pitch from every site of both row parities
        assert ((x - o[0]) / PITCH_MM - 0.25) % 1 == pytest.approx(0, abs=1e-9)
    for y in plan.seams_y:  # between rows, two rows a period
        assert ((y - o[1]) / (2 * s) - 0.25) % 1 == pytest.approx(0, abs=1e-9)
    n_marks = sum(len(t.features) for t in plan.tiles)
    assert n_marks == len(substrate.export.features.features_for(sheet))


def load_step(path, check=True):
    """One STEP through OCC's reader: solids, validity, volume."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    r = STEPControl_Reader()
    assert r.ReadFile(str(path)) == IFSelect_RetDone
    r.TransferRoots()
    shape = r.OneShape()
    ex, n = TopExp_Explorer(shape, TopAbs_SOLID), 0
    while ex.More():
        n += 1
        ex.Next()
    g = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, g)
    return {"solids": n, "valid": check and BRepCheck_Analyzer(shape).IsValid(), "volume": g.Mass()}


@pytest.mark.slow
def test_tile_step_reloads_as_one_solid_and_volumes_sum(built, cad_plan, analytic_cap):
    """Substrate tiles against the untiled STEP; master tiles against it too, through
    master - substrate = 2 N cap volumes + 2 mark volumes (marks stand on the master and are
    recessed in the substrate), which spares OCC a second slow read of the whole sheet."""
    sheet = cad_plan.sheet
    totals = {}
    for pol in ("substrate", "master"):
        totals[pol] = 0.0
        for t in cad_plan.tiles:
            d = tile_design(cad_plan, t)
            r = load_step(built / t.name / f"{d.name}_{pol}.step")
            assert r["solids"] == 1 and r["valid"], (t.name, pol)
            totals[pol] += r["volume"]
    whole = load_step(built / "sheet_substrate.step", check=False)["volume"]
    assert totals["substrate"] == pytest.approx(whole, rel=1e-9)
    marks = 0.0
    for f in substrate.export.features.features_for(sheet):
        xy = f.polyline(1e-6)
        marks += 0.5 * abs(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1)
                                  - np.roll(xy[:, 0], -1) * xy[:, 1])) * f.height_mm
    n, v_cap = len(_hex_block(*SHEET_MM, MARGIN_MM, p=CAD_PITCH_MM)), analytic_cap(D_MM)[2]
    assert totals["master"] == pytest.approx(whole + 2 * n * v_cap + 2 * marks, rel=1e-7)


@pytest.mark.slow
def test_tile_stl_watertight_and_centres_csv(built, cad_plan):
    import trimesh

    moved = []
    for t in cad_plan.tiles:
        d = tile_design(cad_plan, t)
        for pol in ("substrate", "master"):
            m = trimesh.load(built / t.name / f"{d.name}_{pol}.stl", file_type="stl")
            assert m.is_watertight and m.is_winding_consistent, (t.name, pol)
        with open(built / t.name / f"{d.name}_dimple_centers.csv") as fh:
            rows = list(csv.DictReader(fh))
        xy = np.array([[float(r["x_mm"]), float(r["y_mm"])] for r in rows])
        moved.append(xy + np.asarray(t.offset))
    _same_points(np.concatenate(moved), _hex_block(*SHEET_MM, MARGIN_MM, p=CAD_PITCH_MM),
                 tol=1e-6)


@pytest.fixture
def plan_dir(tmp_path, run_cli):
    out = tmp_path / "plan"
    r = run_cli("tiles", "--preset", "1.0mm", "--size", "40x30", "--tile-size", "21x16",
                "--out", str(out), "--plan-only")
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.slow
def test_plan_only_writes_the_index_and_no_cad(plan_dir, plan):
    names = sorted(p.name for p in plan_dir.iterdir())
    assert names == ["jobs.txt", "sheet.toml", "tiles.csv", "tiles.json", "tiles_spec_sheet.pdf"]
    idx = json.loads((plan_dir / "tiles.json").read_text())
    assert len(idx["tiles"]) == 6 and idx["dimple_count"] == len(_hex_block(*SHEET_MM, 4))
    with open(plan_dir / "tiles.csv") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 7
    assert sum(int(r[10]) for r in rows[1:]) == idx["dimple_count"]
    lines = (plan_dir / "jobs.txt").read_text().splitlines()
    assert len(lines) == 6 and all(ln.endswith(f"--only {k}") for k, ln in enumerate(lines))


@pytest.mark.slow
def test_every_tile_carries_its_own_datums_and_the_set_sheet_states_the_join(plan_dir, plan,
                                                                             sheet):
    """Each tile's datum features are two dimples of its lowest row (tile 0 holds F1 but not
    F2, interior tiles no mark at all: each still has A|B|C); the seam tolerance keeps every
    rim whole (seam to rim = land/2, measured here on the tile outlines); the set's PDF names
    every tile, its datum dimples and the join, DRAFT on its title block, text >= 7 pt."""
    import pdfplumber

    idx = json.loads((plan_dir / "tiles.json").read_text())
    land = PITCH_MM - D_MM
    for t, tile in zip(idx["tiles"], plan.tiles, strict=True):
        dat = t["datums"]
        local = tile.centers - np.asarray(tile.offset)
        d1, d2 = np.array(dat["D1_mm"]), np.array(dat["D2_mm"])
        for d in (d1, d2):  # each a dimple of the tile, on its lowest row
            assert np.hypot(*(local - d).T).min() < 1e-9
            assert abs(d[1] - local[:, 1].min()) < 1e-9
        assert d2[0] - d1[0] > D_MM  # two distinct dimples: B has a direction
        corners = _corners(tile.outline)
        mids = (corners + np.roll(corners, -1, axis=0)) / 2
        inner = [m for m in mids if 1e-6 < m[0] < tile.size[0] - 1e-6
                 and 1e-6 < m[1] < tile.size[1] - 1e-6]
        if inner:  # the seam edges' middles: half the land from the nearest rim
            gap = min(np.hypot(*(local - m).T).min() for m in inner) - D_MM / 2
            assert gap == pytest.approx(land / 2, abs=1e-9)
    assert "F2" not in idx["tiles"][0]["datums"]["marks"] and "F1" in idx["tiles"][0][
        "datums"]["marks"]
    j = idx["join"]
    assert j["seam_to_rim_um"] == pytest.approx(land / 2 * 1e3)
    assert j["seam_edge_tolerance_um"] == pytest.approx(land / 4 * 1e3)
    assert j["seam_edge_tolerance_um"] < j["seam_to_rim_um"] < sheet.order.outline_tol_mm * 1e3
    with pdfplumber.open(plan_dir / "tiles_spec_sheet.pdf") as pdf:
        text = " ".join(" ".join(p.extract_text().split()) for p in pdf.pages)
        assert min(c["size"] for p in pdf.pages for c in p.chars if c["upright"]) >= 7 - 1e-6
    assert "DRAFT" in text and "butted seam to seam" in text
    from substrate.model.design import load_design

    set_design = load_design(plan_dir / "sheet.toml")
    assert f"{set_design.name}-{_geometry_digits(set_design)} rev A" in text
    for t in idx["tiles"]:
        d = t["datums"]["D1_mm"]
        assert t["name"] in text and f"D1 ({d[0]:.4f}, {d[1]:.4f})" in text


@pytest.mark.slow
def test_a_job_line_runs_as_it_is_and_rewrites_only_its_tile(plan_dir):
    line = (plan_dir / "jobs.txt").read_text().splitlines()[1]
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               PYTHONPATH=str(Path(substrate.__file__).parents[1]))
    index = {p.name: p.stat().st_mtime_ns for p in plan_dir.iterdir()}
    for _ in range(2):
        r = subprocess.run(shlex.split(line), capture_output=True, text=True, env=env,
                           cwd=plan_dir.parent)
        assert r.returncode == 0, r.stderr
        tiles = sorted(p.name for p in plan_dir.glob("tile-*"))
        assert tiles == ["tile-000-001"]
        assert {p.name: p.stat().st_mtime_ns for p in plan_dir.iterdir()
                if p.name in index} == index
    entry = json.loads((plan_dir / "tile-000-001" / "tile.json").read_text())
    assert entry["id"] == 1 and set(entry["files"]) == {
        "master_step", "master_stl", "substrate_step", "substrate_stl", "dimple_centers_csv"}
    assert not list(plan_dir.glob(".*"))  # no temporaries left


def _exit(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize("size", ["20", "0x20", "20x0", "2x20", "20x1.5", "ax3"])
def test_bad_tile_size_exits_2_with_one_line(size, tmp_path, capsys):
    code, err = _exit(["tiles", "--preset", "1.0mm", "--size", "40x30", "--tile-size", size,
                       "--out", str(tmp_path / "o"), "--plan-only"], capsys)
    assert code == 2 and len(err) == 1 and "tile-size" in err[0], err
    assert not (tmp_path / "o").exists()


def test_touching_rims_are_refused_in_one_line(tmp_path, capsys):
    code, err = _exit(["tiles", "--preset", "1.0mm", "--size", "40x30", "--pitch", "1.0",
                       "--tile-size", "21x16", "--out", str(tmp_path / "o"), "--plan-only"],
                      capsys)
    assert code == 2 and len(err) == 1 and "land_mm=0" in err[0]


@pytest.mark.slow
def test_another_plan_in_the_folder_is_refused(plan_dir, capsys):
    code, err = _exit(["tiles", "--preset", "1.0mm", "--size", "40x30", "--tile-size",
                       "30x16", "--out", str(plan_dir), "--plan-only"], capsys)
    assert code == 2 and len(err) == 1 and "another plan" in err[0]


def test_keep_out_across_a_seam_stays_one_lattice():
    sheet = preset("1.0mm").replace(size_mm=SHEET_MM, clearance_mm=0.2,
                                    keep_outs=[{"shape": "circle", "center_mm": [19.5, 15.0],
                                                "diameter_mm": 6.0}])
    plan = plan_tiles(sheet, TILE_MM)
    held = [tile_design(plan, t).lattice.centers + np.asarray(t.offset) for t in plan.tiles]
    whole = sheet.lattice.centers
    assert len(whole) < len(_hex_block(*SHEET_MM, MARGIN_MM))  # the keep-out took some
    _same_points(np.concatenate(held), whole, tol=1e-9)


def test_round_sheet_is_refused():
    sheet = preset("1.0mm").replace(outline={"shape": "round", "diameter_mm": 40})
    with pytest.raises(DesignError, match="rectangular"):
        plan_tiles(sheet, TILE_MM)


def test_master_tiles_are_drawn_at_the_shrinkage_scale(sheet):
    """With [order] shrinkage_pct, a master tile is the tile k = 1 / (1 - s) times larger
    about its frame's origin (as a whole master is), its marks too."""
    plan = plan_tiles(sheet.replace(order={"shrinkage_pct": [2.0]}), TILE_MM)
    k = 1 / (1 - 0.02)
    t = plan.tiles[0]
    d = tile_design(plan, t)
    dk, feats = made_at(d, t, k)
    _same_points(dk.lattice.centers, d.lattice.centers * k, tol=1e-9)
    assert dk.size_mm == pytest.approx(tuple(v * k for v in t.size), abs=1e-8)  # 1e-9 kept
    assert dk.cap.radius_mm == pytest.approx(d.cap.radius_mm * k, rel=1e-12)
    assert len(feats) == len(t.features) > 0
    a, b = feats[0].polyline(1e-4), t.features[0].polyline(1e-4)
    assert np.abs(a - b * k).max() < 1e-9 and feats[0].height_mm == pytest.approx(
        t.features[0].height_mm * k)


def test_panel_sheet_is_refused():
    sheet = preset("1.0mm").replace(size_mm=SHEET_MM, panel={"columns": 2, "rows": 1})
    with pytest.raises(DesignError, match="panel"):
        plan_tiles(sheet, TILE_MM)


def _geometry_digits(design) -> str:
    """The first 6 hex digits of sha256 over the design's canonical JSON without its name and
    order (the part number's rule, written out here)."""
    import hashlib

    d = {k: v for k, v in design.to_dict().items() if k not in ("name", "order")}
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:6]


def test_the_tiles_sheet_part_number_changes_with_the_geometry(sheet):
    """Different geometry, a different part number on the set's sheet; a renamed sheet of the
    same geometry keeps the digits; a part number the user sets is used as it is."""
    from substrate.export.spec_tiles import part_number

    other = sheet.replace(size_mm=(SHEET_MM[0] + 2.0, SHEET_MM[1]))
    a, b = part_number(sheet), part_number(other)
    assert a != b
    assert a.endswith(_geometry_digits(sheet)) and b.endswith(_geometry_digits(other))
    assert part_number(sheet.replace(name="renamed")) == f"renamed-{_geometry_digits(sheet)}"
    assert part_number(sheet.replace(order={"part_number": "PN-7"})) == "PN-7"
