"""The grayscale GDSII: read back with gdstk and with KLayout's own reader; the lattice of
array references against an independent hex block, the flattened area of every level against
the sphere formula, and the level of sample points against the cap height."""

import math

import numpy as np
import pytest
from cap_oracle import cap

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


# -- the level count from the form tolerance, the record size, KLayout without a warning ----
def _analytic_span_um(d_mm, mark_mm=0.05, theta_deg=70.0):
    """Relief of a cap of rim diameter d and subtended angle theta: sag R (1 - cos theta/2),
    R = d / (2 sin theta/2); or the marks' height where larger."""
    return max(cap(d_mm, theta_deg).h_mm, mark_mm) * 1e3


@pytest.mark.parametrize("name,d_mm,levels", [("1.0mm", 1.0, 92), ("2.3mm", 2.3, 210)])
def test_levels_are_the_fewest_that_hold_form_rms_and_pv(name, d_mm, levels):
    from substrate import preset
    from substrate.export.gds_levels import levels_for

    span = _analytic_span_um(d_mm)
    rms, pv = 0.5, 2.0  # the presets' form RMS and [order] form_pv_um
    want = max(math.ceil(span / (rms * math.sqrt(12))), math.ceil(span / pv))
    assert want == levels  # 157.65 um / 1.732 um = 91.02 -> 92; 362.59 / 1.732 = 209.3 -> 210
    assert levels_for(preset(name)) == levels
    step = span / levels
    assert step / math.sqrt(12) <= rms < span / (levels - 1) / math.sqrt(12)


def _quantised_rms_um(d_mm, levels, theta_deg=70.0):
    """Area-weighted RMS over the cap of (nearest level - sphere height), by quadrature in r
    (levels rounded here from the sphere, not from the writer's contour radii)."""
    _, _, R, h, a, _ = cap(d_mm, theta_deg)
    r = (np.arange(400_000) + 0.5) * a / 400_000
    z = np.sqrt(R * R - r * r) - (R - h)
    step = h / levels
    e = np.round(z / step) * step - z
    return math.sqrt(np.sum(e * e * r) / np.sum(r)) * 1e3, step * 1e3


def test_the_quantised_cap_holds_the_form_rms_and_64_levels_did_not():
    rms, step = _quantised_rms_um(1.0, 92)
    assert rms <= 0.5 and rms == pytest.approx(step / math.sqrt(12), rel=0.03)
    old, old_step = _quantised_rms_um(1.0, 64)  # the old default: RMS 0.71 um, PV 2.46 um
    assert old > 0.5 and old_step == pytest.approx(2.4633, abs=1e-3)
    assert old == pytest.approx(0.711, abs=0.02)


def test_too_few_levels_and_beyond_the_writer_are_refused(small_design):
    from substrate import OptionError, preset
    from substrate.export.gds_levels import check_levels_tolerance

    d = preset("1.0mm")
    with pytest.raises(OptionError, match=r"gds-levels=64 gives steps of 2\.463 um: "
                       r"quantisation RMS 0\.711 um, PV 2\.46 um.*at least 92 levels"):
        check_levels_tolerance(d, 64)
    assert check_levels_tolerance(d, 120) == 120 and check_levels_tolerance(d, None) == 92
    fine = d.replace(tolerances={**d.to_dict()["tolerances"], "form_rms_um": 0.15})
    with pytest.raises(OptionError, match=r"needs 304 levels .* writer maximum is 255"):
        check_levels_tolerance(fine, None)


def _records(path):
    """(record type, length) of every GDSII record, parsed here from the bytes."""
    data = path.read_bytes()
    i, out = 0, []
    while i < len(data):
        n = int.from_bytes(data[i:i + 2], "big")
        out.append((data[i + 2], n))
        if data[i + 2] == 0x04:
            break
        i += n
    return out


_KLAYOUT_READ = """
import sys
import klayout.db as db
for p in sys.argv[1:]:
    ly = db.Layout()
    ly.read(p)
    print("READ", ly.top_cell().name, flush=True)
"""


def _klayout_warnings(paths):
    """KLayout's reader on each file in a fresh process (its warnings go to the process's
    own streams, past pytest's capture): the top cells read and the warning lines."""
    import subprocess
    import sys

    pytest.importorskip("klayout.db")
    r = subprocess.run([sys.executable, "-c", _KLAYOUT_READ, *map(str, paths)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = (r.stdout + "\n" + r.stderr).splitlines()
    tops = [ln.split()[1] for ln in lines if ln.startswith("READ ")]
    return tops, [ln for ln in lines if "arning" in ln]


def test_the_klayout_check_sees_the_warning_of_a_long_record(tmp_path):
    """The check below can fail: a boundary of 6,286 points (one 50 kB record) is warned."""
    lib = gdstk.Library(unit=1e-6, precision=1e-9)
    cell = lib.new_cell("TOP")
    cell.add(gdstk.ellipse((0, 0), 50_000.0, tolerance=0.005))
    p = tmp_path / "long.gds"
    lib.write_gds(str(p), max_points=8190)
    tops, warnings = _klayout_warnings([p])
    assert tops == ["TOP"] and any("larger than 0x8000" in w for w in warnings)


def test_wafer_outline_is_split_under_32k_records_and_klayout_reads_it_quietly(tmp_path):
    from substrate import preset

    d = preset("2.3mm").replace(outline={"shape": "wafer", "diameter_mm": 100.0})
    p, meta = write_grayscale_gds(d, tmp_path / "w.gds", levels=4, features=[])
    recs = _records(p)
    assert max(n for _, n in recs) <= 32764 and meta["max_record_bytes"] == max(
        n for _, n in recs)
    xy = [n for t, n in recs if t == 0x10]
    assert max(xy) > 20_000  # the outline's pieces are long, and still under 32 kB
    lib = gdstk.read_gds(str(p))
    marks = next(c for c in lib.cells if c.name == "MARKS")
    pieces = [q for q in marks.polygons if q.layer == 1]
    assert len(pieces) >= 2 and all(len(q.points) <= 4095 for q in pieces)
    area = sum(q.area() for q in pieces) * 1e-6  # um^2 -> mm^2: the wafer less its flat
    assert area == pytest.approx(d.plate_outline.area, rel=1e-6)
    assert area < math.pi * 50.0**2
    tops, warnings = _klayout_warnings([p])
    assert warnings == [] and tops == ["TOP"]


@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_klayout_reads_the_builds_gds_files_with_no_warning(tmp_path, name):
    from registration.artwork import write_gds
    from registration.fiducials import place_fiducials
    from registration.panel_mask import artwork_for
    from substrate import preset

    d = preset(name)
    files = [write_grayscale_gds(d, tmp_path / f"{pol}.gds", polarity=pol)[0]
             for pol in ("master", "substrate")]
    art, _, _ = artwork_for(d, place_fiducials(d))
    files.append(write_gds(art, tmp_path / "mask.gds", cell_name="MASK"))
    tops, warnings = _klayout_warnings(files)
    assert warnings == [] and tops == ["TOP", "TOP", "MASK"]
    for f in files:
        assert max(n for _, n in _records(f)) < 32768, f.name
