"""The order package's own stages, run on a BuildContext in tmp_path: height maps, previews,
spec sheet. Expected values come from the cap formulas written out here (d = 2 R sin(t/2),
h = R (1 - cos(t/2))), an independent PNG decoder (Pillow), a real PDF reader (pypdf) and a
real PDF renderer (pypdfium2)."""

from __future__ import annotations

import hashlib
import json
import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from substrate import Design, DesignError, OptionError
from substrate.pipeline import STAGES, BuildContext, BuildOptions
from substrate.pipeline.stages import stage_centers, stage_heightmaps, stage_spec_sheet

D_MM, THETA_DEG, PITCH_MM = 1.0, 70.0, 1.05
R_MM = D_MM / 2 / math.sin(math.radians(THETA_DEG) / 2)  # radius of curvature
H_MM = R_MM * (1 - math.cos(math.radians(THETA_DEG) / 2))  # sag


def small(**kw) -> Design:
    fields = dict(name="pkg", dimple_diameter_mm=D_MM, subtended_angle_deg=THETA_DEG,
                  pitch_mm=PITCH_MM, size_mm=(8.0, 8.4), margin_mm=1.0, base_thickness_mm=2.0,
                  fiducial_kind="none")
    fields.update(kw)
    return Design(**fields)


def hex_centres(design: Design) -> np.ndarray:
    """Independent centred hex block: rows along x, odd rows shifted by half a pitch, every
    rim inside the field (plate minus margin)."""
    w, h = design.size_mm
    m, d, p = design.margin_mm, design.dimple_diameter_mm, design.pitch_mm
    fw, fh = w - 2 * m, h - 2 * m
    dv = p * math.sqrt(3) / 2
    rows = int((fh - d) / dv + 1e-9) + 1
    n_even = int((fw - d) / p + 1e-9) + 1
    n_odd = n_even if (n_even - 1) * p + p / 2 <= fw - d + 1e-9 else n_even - 1
    width = (n_even - 1) * p + (p / 2 if n_odd == n_even and rows > 1 else 0)
    x0 = m + d / 2 + (fw - d - width) / 2
    y0 = m + d / 2 + (fh - d - (rows - 1) * dv) / 2
    pts = [(x0 + i * p + (p / 2 if j % 2 else 0), y0 + j * dv)
           for j in range(rows) for i in range(n_even if j % 2 == 0 else n_odd)]
    return np.array(pts)


def analytic_height_above_top(design: Design, x, y, *, mirrored: bool) -> np.ndarray:
    """Cap height above (or depth below) the plate top from the sphere formula; mirrored:
    in the master's file frame, x -> W - x (a cast mirrors)."""
    c = hex_centres(design)
    if mirrored:
        c = np.column_stack([design.size_mm[0] - c[:, 0], c[:, 1]])
    rho = np.full(np.broadcast(x, y).shape, np.inf)
    for cx, cy in c:
        rho = np.minimum(rho, np.hypot(x - cx, y - cy))
    inside = rho < D_MM / 2
    return np.where(inside, np.sqrt(np.maximum(R_MM**2 - rho**2, 0)) - (R_MM - H_MM), 0.0)


def png_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    out, i = [], 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i:i + 4])
        kind, body = data[i + 4:i + 8], data[i + 8:i + 8 + n]
        assert struct.unpack(">I", data[i + 8 + n:i + 12 + n])[0] == zlib.crc32(kind + body)
        out.append((kind, body))
        i += 12 + n
    return out


def as_set(pts: np.ndarray) -> set[tuple[float, float]]:
    return {(round(x, 6), round(y, 6)) for x, y in np.asarray(pts).tolist()}


def test_independent_centres_match_the_design():
    d = small()
    c = hex_centres(d)
    # the small design is not symmetric: a flipped or mirrored map would not match
    for flip in ((1, -1), (-1, 1)):
        mirrored = (c - (4.0, 4.2)) * flip + (4.0, 4.2)
        assert as_set(mirrored) != as_set(c)
    assert as_set(c) == as_set(d.lattice.centers)


# -- height map -----------------------------------------------------------------------------
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_heightmap_round_trips_within_one_grey_level(tmp_path, polarity):
    from PIL import Image

    from substrate.export.heightmap import write_heightmap_png

    d = small()
    pixel_um = 20.0
    path, meta = write_heightmap_png(d, tmp_path / "h.png", pixel_um=pixel_um, polarity=polarity)
    raw = path.read_bytes()
    ihdr = dict(png_chunks(raw))[b"IHDR"]
    w_px, h_px, depth, colour = struct.unpack(">IIBB", ihdr[:10])
    assert (depth, colour) == (16, 0)  # 16-bit greyscale
    assert (w_px, h_px) == (400, 420)  # 8 x 8.4 mm at 20 um
    ppm = struct.unpack(">IIB", dict(png_chunks(raw))[b"pHYs"])
    assert ppm == (50_000, 50_000, 1)  # 20 um pixels, unit metre
    with Image.open(path) as im:
        lev = np.asarray(im).astype(np.float64)
        text = dict(im.text)
    z0 = float(text["substrate:height_at_level_0_mm"])
    step_mm = float(text["substrate:height_um_per_level"]) * 1e-3
    assert step_mm == pytest.approx(H_MM / 65535, rel=1e-12)
    assert float(text["substrate:pixel_um"]) == pixel_um == meta["pixel_um"]
    # pixel (i, j) centred at ((j + 1/2) p, H - (i + 1/2) p)
    p = pixel_um * 1e-3
    x = (np.arange(w_px) + 0.5) * p
    y = 8.4 - (np.arange(h_px) + 0.5) * p
    up = analytic_height_above_top(d, x[None, :], y[:, None], mirrored=polarity == "master")
    top = 2.0
    expect = top + up if polarity == "master" else top - up
    got = z0 + lev * step_mm
    assert np.abs(got - expect).max() <= step_mm  # one grey level
    assert got.min() >= (top if polarity == "master" else top - H_MM) - 1e-12
    # the plate top is exactly an end of the scale; the cap's extreme nearly the other
    flat, extreme = (0, 65535) if polarity == "master" else (65535, 0)
    assert (lev == flat).mean() > 0.2 and np.abs(lev - extreme).min() < 500


def test_heightmap_bytes_are_deterministic(tmp_path):
    from substrate.export.heightmap import write_heightmap_png

    a, _ = write_heightmap_png(small(), tmp_path / "a.png", pixel_um=25)
    b, _ = write_heightmap_png(small(), tmp_path / "b.png", pixel_um=25)
    assert a.read_bytes() == b.read_bytes()


def test_zemax_grid_sag_header_order_and_slopes(tmp_path):
    from substrate.export.heightmap import write_zemax_grid_sag

    d = small()
    path, meta = write_zemax_grid_sag(d, tmp_path / "z.dat", pixel_um=10)
    lines = path.read_text().splitlines()
    head = lines[0].split()
    nx, ny, dx, dy, unit, xdec, ydec = int(head[0]), int(head[1]), *map(float, head[2:])
    assert (nx, ny) == (211, 211) and nx % 2 == 1 and nx >= 5  # 2 pitches at 10 um, odd
    assert (dx, dy, unit, xdec, ydec) == (0.01, 0.01, 0, 0, 0)
    data = np.array([ln.split() for ln in lines[1:]], float)
    assert data.shape == (nx * ny, 5) and (data[:, 4] == 0).all()
    z, dzdx, dzdy = (data[:, k].reshape(ny, nx) for k in range(3))
    # the middle point is on a dimple axis: the apex
    assert z[ny // 2, nx // 2] == pytest.approx(H_MM, abs=1e-7)
    # first point (-x, +y), rows along +x, then towards -y: check against the sphere
    cx, cy = meta["region_centre_mm"]
    u = (np.arange(nx) - nx // 2) * 0.01  # x offset of each column
    v = (ny // 2 - np.arange(ny)) * 0.01  # y offset of each row (row 0 is +y)
    uu, vv = np.meshgrid(u, v)
    np.testing.assert_allclose(z, analytic_height_above_top(d, cx + uu, cy + vv, mirrored=True),
                               atol=2e-7)
    assert "mirrored" in meta["frame"]
    r2 = uu**2 + vv**2
    inner = r2 < (0.4 * D_MM) ** 2  # well inside the central cap
    root = np.sqrt(R_MM**2 - r2[inner])
    np.testing.assert_allclose(dzdx[inner], -uu[inner] / root, atol=1e-5)
    np.testing.assert_allclose(dzdy[inner], -vv[inner] / root, atol=1e-5)
    assert dzdx[ny // 2, nx // 2 - 10] > 0 and dzdy[ny // 2 - 10, nx // 2] < 0


def test_sag_xyz_table_in_micrometres(tmp_path):
    from substrate.export.heightmap import write_sag_xyz

    d = small()
    path, meta = write_sag_xyz(d, tmp_path / "s.txt", pixel_um=20)
    text = path.read_text()
    assert text.startswith("#") and "micrometres" in text.splitlines()[0]
    xyz = np.loadtxt(path, comments="#")
    n = meta["points_x"] * meta["points_y"]
    assert xyz.shape == (n, 3)
    cx, cy = meta["region_centre_mm"]
    want = analytic_height_above_top(d, cx + xyz[:, 0] * 1e-3, cy + xyz[:, 1] * 1e-3,
                                     mirrored=True) * 1e3
    np.testing.assert_allclose(xyz[:, 2], want, atol=1e-4)  # um, to the written digits
    assert xyz[:, 2].max() == pytest.approx(H_MM * 1e3, abs=1e-4)
    assert xyz[0, 1] < xyz[-1, 1]  # rows from -y to +y


@pytest.mark.parametrize("bad", [0, -5, float("nan"), "ten"])
def test_bad_pixel_pitch_is_refused_with_the_value(bad):
    from substrate.export.heightmap import check_pixel_um

    with pytest.raises(OptionError, match="heightmap-pixel-um"):
        check_pixel_um(small(), bad)


def test_too_fine_a_pixel_pitch_is_refused_before_writing():
    from substrate.export.heightmap import check_pixel_um

    big = small(size_mm=(210.0, 297.0))
    with pytest.raises(OptionError, match=r"heightmap-pixel-um=1 .*use >= "):
        check_pixel_um(big, 1)


def test_default_pitch_is_coarsened_for_a_large_plate():
    from substrate.export.heightmap import MAX_HEIGHTMAP_PIXELS, plate_pixel_um

    um, note = plate_pixel_um(small(size_mm=(210.0, 297.0)), None)
    assert um > 10 and note and "coarsened" in note
    assert math.ceil(210 / (um * 1e-3)) * math.ceil(297 / (um * 1e-3)) <= MAX_HEIGHTMAP_PIXELS
    assert plate_pixel_um(small(), None) == (10.0, None)


# -- previews -----------------------------------------------------------------------------
def test_previews_render_off_screen_and_repeat_exactly(tmp_path):
    from PIL import Image

    from substrate.export.preview import WINDOW_PX, render_closeup, render_sheet

    d = small()
    a = render_sheet(d, tmp_path / "a.png")
    b = render_sheet(d, tmp_path / "b.png")
    c = render_closeup(d, tmp_path / "c.png", polarity="substrate")
    assert a.read_bytes() == b.read_bytes()
    for p in (a, c):
        with Image.open(p) as im:
            assert im.size == WINDOW_PX
            px = np.asarray(im.convert("L"), float)
        assert px.std() > 10  # a picture, not a blank window
        assert (px < 250).mean() > 0.2  # the part fills a good share of the frame


# -- spec sheet ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def package(tmp_path_factory):
    """Centres, height maps and the spec sheet of the small design, as the build runs them."""
    out = tmp_path_factory.mktemp("pkg")
    ctx = BuildContext(design=small(), out_dir=out, options=BuildOptions(heightmap_pixel_um=20.0))
    ctx.extra["fiducials"] = [
        {"id": "F1", "kind": "cross", "x_mm": 0.5, "y_mm": 0.5, "size_mm": 0.4},
        {"id": "F2", "kind": "cross", "x_mm": 7.5, "y_mm": 0.5, "size_mm": 0.4},
    ]
    for fn in (stage_centers, stage_heightmaps, stage_spec_sheet):
        fn(ctx)
    return ctx


def expected_numbers() -> dict[str, str]:
    d = small()
    fill = math.pi * D_MM**2 / (2 * math.sqrt(3) * PITCH_MM**2)
    return {
        "fill factor": f"{fill:.4f}",
        "dimple count": str(len(hex_centres(d))),
        "radius of curvature": f"{R_MM:.4f} mm",
        "sag": f"{H_MM * 1e3:.2f} um",
        "pitch": f"{PITCH_MM:g} mm",
        "lens diameter": f"{D_MM:g} mm",
        "land": f"{(PITCH_MM - D_MM) * 1e3:.4g} um",
        "lighting coverage": f"{2 * THETA_DEG:g} deg",
        "subtended angle": f"{THETA_DEG:g} deg",
    }


def pdf_text(path: Path) -> str:
    from pypdf import PdfReader

    return "\n".join(page.extract_text() for page in PdfReader(path).pages)


def test_spec_sheet_pdf_has_the_derived_numbers(package):
    pdf = package.out_dir / package.artifacts["spec_sheet_pdf"]["path"]
    text = pdf_text(pdf)
    for what, value in expected_numbers().items():
        assert value in text, f"{what} {value!r} not in the PDF text"
    for word in ("Tolerances", "Polarity and replication", "first replica", "second replica",
                 "Datum", "Fill factor", "Dimple count", "F1", "F2"):
        assert word in text
    t = small().tolerances
    for v in (f"+/- {t.sag_um:g} um", f"+/- {t.pitch_um:g} um", f"<= {t.form_rms_um:g} um",
              f"+/- {t.radius_pct:g} %"):
        assert v in text


def test_spec_sheet_lists_every_earlier_file_with_its_sha256(package):
    text = pdf_text(package.out_dir / package.artifacts["spec_sheet_pdf"]["path"])
    js = json.loads((package.out_dir / package.artifacts["spec_sheet_json"]["path"]).read_text())
    listed = {f["path"]: f["sha256"] for f in js["files"]}
    others = {r: a for r, a in package.artifacts.items() if not r.startswith("spec_sheet")}
    assert set(listed) == {a["path"] for a in others.values()}
    for a in others.values():
        digest = hashlib.sha256((package.out_dir / a["path"]).read_bytes()).hexdigest()
        assert listed[a["path"]] == digest
        assert digest in text.replace("\n", "")


def test_spec_sheet_json_carries_the_same_numbers(package):
    js = json.loads((package.out_dir / package.artifacts["spec_sheet_json"]["path"]).read_text())
    la = js["lens_array"]
    assert la["radius_of_curvature_mm"] == pytest.approx(R_MM, rel=1e-12)
    assert la["sag_um"] == pytest.approx(H_MM * 1e3, rel=1e-12)
    assert la["fill_factor"] == pytest.approx(math.pi / (2 * math.sqrt(3) * PITCH_MM**2), rel=1e-12)
    assert la["dimple_count"] == len(hex_centres(small()))
    assert js["lighting"]["lighting_coverage_deg"] == pytest.approx(2 * THETA_DEG)
    assert js["tolerances"]["sag_um"] == small().tolerances.sag_um
    gens = [r["generation"] for r in js["replication"]]
    assert gens == ["master", "first replica", "second replica"]
    assert js["height_maps"]["heightmap_png"]["pixel_um"] == 20.0
    assert [f["id"] for f in js["fiducials"]] == ["F1", "F2"]


def test_spec_sheet_pdf_renders_and_repeats_exactly(package, tmp_path):
    import pypdfium2 as pdfium

    from substrate.export.spec_sheet import spec_data, write_spec_pdf

    pdf = package.out_dir / package.artifacts["spec_sheet_pdf"]["path"]
    doc = pdfium.PdfDocument(str(pdf))
    assert len(doc) == 2
    w, h = doc[0].get_size()
    assert (round(w), round(h)) == (595, 842)  # A4 in points
    img = np.asarray(doc[0].render(scale=0.5).to_pil().convert("L"), float)
    assert (img < 128).mean() > 0.01  # there is a drawing on the page
    doc.close()
    data = spec_data(package.design, {r: a for r, a in package.artifacts.items()
                                      if not r.startswith("spec_sheet")},
                     fiducials=package.extra["fiducials"], polarities=package.polarities)
    again = write_spec_pdf(package.design, data, tmp_path / "again.pdf")
    assert again.read_bytes() == pdf.read_bytes()


def test_manifest_meta_records_pixel_size_and_height_scale(package):
    a = package.artifacts
    assert a["heightmap_png"]["pixel_um"] == 20.0
    assert a["heightmap_png"]["height_um_per_level"] == pytest.approx(H_MM * 1e3 / 65535)
    assert a["zemax_grid_sag"]["units"] == "mm" and "region" in a["zemax_grid_sag"]
    assert a["sag_xyz"]["units"] == "um" and a["sag_xyz"]["pixel_um"] == 20.0


def test_order_package_stages_are_registered_and_the_spec_sheet_is_last():
    names = [n for n, _ in STAGES]
    assert {"height maps", "previews", "spec sheet"} <= set(names)
    assert names[-1] == "spec sheet"
