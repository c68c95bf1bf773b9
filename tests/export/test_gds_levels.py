"""The grayscale GDSII: read back with gdstk and with KLayout's own reader; the lattice of
array references against an independent hex block, the flattened area of every level against
the sphere formula, and the level of sample points against the cap height."""

import math

import numpy as np
import pytest

from substrate.export.gds_levels import lattice_arrays, layer_map_text, write_grayscale_gds

gdstk = pytest.importorskip("gdstk")
N = 16


def ring_radii(R, h, levels):
    """rho_k = sqrt(R^2 - (R - h + (k - 1/2) h / N)^2), k = 1..N: level k from there in."""
    return [math.sqrt(R * R - (R - h + (k - 0.5) * h / levels) ** 2) for k in range(1, levels + 1)]


@pytest.fixture(scope="module")
def written(tmp_path_factory, small_design):
    d = small_design()
    p, meta = write_grayscale_gds(d, tmp_path_factory.mktemp("g") / "m.gds", polarity="master",
                                  levels=N)
    return d, p, meta


def _cap_positions(lib) -> np.ndarray:
    (top,) = lib.top_level()
    pts = []
    for r in top.references:
        if r.cell.name == "CAP":
            assert r.repetition.size > 1  # an array reference, not one SREF per dimple
            pts.append(np.array(r.origin) + np.array(r.repetition.get_offsets()))
    return np.concatenate(pts) * 1e-3  # um -> mm


def test_lattice_is_array_references_of_one_cap_cell(written, hex_centres):
    d, p, meta = written
    lib = gdstk.read_gds(str(p))
    assert lib.unit == pytest.approx(1e-6) and lib.precision == pytest.approx(1e-9)
    assert sorted(c.name for c in lib.cells) == ["CAP", "MARKS", "TOP"]
    got = _cap_positions(lib)
    c = hex_centres(d)
    want = np.column_stack([d.size_mm[0] - c[:, 0], c[:, 1]])  # the master is mirrored
    assert len(got) == len(want) == meta["dimples"]
    dist = np.hypot(*(got[:, None, :] - want[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert dist.max() < 2.5e-6  # 2.5 nm: AREF step vectors and origins on the 1 nm grid


def test_flattened_area_of_every_level_against_the_sphere(written, cap):
    d, p, meta = written
    lib = gdstk.read_gds(str(p))
    (top,) = lib.top_level()
    area = {}
    for poly in top.get_polygons(depth=None):
        if poly.layer == 100:
            area[poly.datatype] = area.get(poly.datatype, 0.0) + poly.area() * 1e-6  # mm2
    rho = ring_radii(cap.r_mm, cap.h_mm, N) + [0.0]
    n = meta["dimples"]
    for k in range(1, N + 1):
        want = n * math.pi * (rho[k - 1] ** 2 - rho[k] ** 2)
        slack = n * 2 * math.pi * (rho[k - 1] + rho[k]) * 5e-6  # inscribed within 5 nm
        assert area.get(k, 0.0) == pytest.approx(want, abs=slack), k
    assert meta["level_step_um"] == pytest.approx(cap.h_mm * 1e3 / N)


def test_each_point_of_a_cap_lies_on_its_nearest_level(written, cap):
    d, p, meta = written
    lib = gdstk.read_gds(str(p))
    cell = next(c for c in lib.cells if c.name == "CAP")
    rng = np.random.default_rng(7)
    r = cap.d_mm / 2 * np.sqrt(rng.random(4000)) * 0.999
    t = rng.random(4000) * 2 * math.pi
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)]) * 1e3
    level = np.zeros(len(pts), int)
    for poly in cell.polygons:
        level[np.array(gdstk.inside(pts, [poly]))] = poly.datatype
    z = np.sqrt(cap.r_mm**2 - r**2) - (cap.r_mm - cap.h_mm)  # height above the land
    step = cap.h_mm / N
    # half a level, plus the slope (at most tan 35 deg) times the 5 nm of the inscribed polygons
    assert np.abs(level * step - z).max() <= step / 2 + math.tan(math.radians(35)) * 5e-6
    assert (level[z > step] > 0).all() and (level[z < step / 2 - 1e-5] == 0).all()


def test_klayout_reads_the_hierarchy_and_the_levels(written, cap):
    db = pytest.importorskip("klayout.db")
    d, p, meta = written
    ly = db.Layout()
    ly.read(str(p))  # KLayout splits (and warns about) AREFs whose steps are off the grid
    assert ly.dbu == pytest.approx(0.001)
    top = ly.top_cell()
    assert top.name == "TOP"
    arrays = [i for i in top.each_inst() if i.is_regular_array()]
    assert len(arrays) == meta["arrays"] >= 2
    assert sum(i.na * i.nb for i in arrays) == meta["dimples"]
    rho = ring_radii(cap.r_mm, cap.h_mm, N) + [0.0]
    for k in (1, N // 2, N):
        region = db.Region(top.begin_shapes_rec(ly.layer(100, k)))
        want = meta["dimples"] * math.pi * (rho[k - 1] ** 2 - rho[k] ** 2)
        assert region.area() * 1e-12 == pytest.approx(want, rel=2e-4), k


def test_marks_on_the_level_of_their_height(tmp_path, small_design, cap):
    d = small_design(fiducial_kind="cross", size_mm=(34.0, 32.0), margin_mm=12.0)
    p, meta = write_grayscale_gds(d, tmp_path / "m.gds", polarity="substrate", levels=N)
    lib = gdstk.read_gds(str(p))
    marks = next(c for c in lib.cells if c.name == "MARKS")
    k = round(d.fiducial_height_mm / (cap.h_mm / N))
    assert meta["mark_level"] == k
    area = sum(q.area() for q in marks.polygons if (q.layer, q.datatype) == (100, k)) * 1e-6
    s = d.fiducial_size_mm
    crosses = 4 * (2 * s * 0.2 * s - (0.2 * s) ** 2)
    verniers = 6 * (41 * 0.1 * 0.6 + 0.1 * 0.3)
    assert area == pytest.approx(crosses + verniers, rel=1e-9)
    outline = [q for q in marks.polygons if q.layer == 1]
    assert len(outline) == 1 and outline[0].area() * 1e-6 == pytest.approx(34.0 * 32.0)


def test_layer_per_level_and_the_layer_map(tmp_path, small_design):
    d = small_design()
    p, meta = write_grayscale_gds(d, tmp_path / "m.gds", levels=4, level_map="layer")
    lib = gdstk.read_gds(str(p))
    cap_cell = next(c for c in lib.cells if c.name == "CAP")
    assert sorted({(q.layer, q.datatype) for q in cap_cell.polygons}) == [
        (101, 0), (102, 0), (103, 0), (104, 0)]
    text = layer_map_text(d, 4, "layer", "master", p.name)
    assert "103/0 : level 3" in text and "user unit 1 um" in text and "above the land" in text
    again, _ = write_grayscale_gds(d, tmp_path / "n.gds", levels=4, level_map="layer")
    assert again.read_bytes() == p.read_bytes()


def test_lattice_arrays_cover_rows_along_y_too(small_design, hex_centres):
    d = small_design(lattice_angle_deg=90)
    c = d.lattice.centers
    arrays = lattice_arrays(c, d.pitch_mm, 90.0)
    pts = np.concatenate([np.array(o) + np.stack(np.meshgrid(np.arange(nc) * sx, np.arange(nr)
                                                             * sy), -1).reshape(-1, 2)
                          for o, nc, nr, (sx, sy) in arrays])
    assert len(pts) == len(c)
    assert {tuple(np.round(q, 6)) for q in pts} == {tuple(np.round(q, 6)) for q in c}
