"""The film: its PDF rasterised by PDFium puts every mark's window where fiducials_csv says,
its TIFF holds, pixel for pixel across the sheet, the sample the part position under it
needs (no drift), both at the device resolution; the manifest says how it was made; the
same input gives the same bytes; the build stage and the command line write it."""

import csv
import io
import json
import math

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree

from registration.mask import MaskOptions
from substrate import preset
from substrate.cli import main
from substrate.errors import ReflectanceError
from substrate.pipeline import STAGES, BuildContext, BuildOptions
from substrate.pipeline.stages import stage_reflectance
from substrate.reflectance import ReflectanceOptions, prepare

CENTROID_TOL_MM = 10e-3


def _expected_mask_xy(x, y, W, H, mirror, sx, sy):
    """Part -> mask frame, derived here: mirror about x = W/2, then 1/F about the centre."""
    if mirror:
        x = W - x
    return W / 2 + (x - W / 2) / sx, H / 2 + (y - H / 2) / sy


def _part_xy(u, v, W, H, mirror, sx, sy):
    """Mask (page) -> part: the inverse of the above."""
    x, y = W / 2 + (u - W / 2) * sx, H / 2 + (v - H / 2) * sy
    return (W - x if mirror else x), y


@pytest.fixture(scope="module")
def film_run(tmp_path_factory, phong_ptm):
    """``substrate mask --reflectance`` on the 2.3 mm preset, toner side down, printer factors
    1.003 x 0.997: the output folder, its manifest and the fiducial rows."""
    tmp = tmp_path_factory.mktemp("film")
    design = tmp / "d.json"
    preset("2.3mm").save(design)
    out = tmp / "out"
    assert main(["mask", "--design", str(design), "--reflectance", str(phong_ptm[0]),
                 "--scale-x", "1.003", "--scale-y", "0.997", "--dpi", "1200",
                 "--out", str(out)]) == 0
    man = json.loads((out / "manifest.json").read_text())
    rows = list(csv.DictReader(io.StringIO(
        (out / man["artifacts"]["fiducials_csv"]["path"]).read_text())))
    return out, man, rows


def test_manifest_entry_says_dpi_samples_and_halftone(film_run):
    out, man, _ = film_run
    for role in ("reflectance_film_pdf", "reflectance_film_tiff"):
        a = man["artifacts"][role]
        assert (a["dpi"], a["samples_per_dimple"], a["halftone"]) == (1200, 32, "hex27")
        assert a["echo_reduction"]["iterations"] == 4 and a["mirrored"] is True
        e = a["echo_reduction"]
        assert e["raster_rms_after"] < e["raster_rms_before"] and e["raster_dimples"] > 50
        assert (out / a["path"]).stat().st_size == a["bytes"]
    assert man["reflectance"]["film"]["printer_scale"] == {"x": 1.003, "y": 0.997}


def _rip(pdf, dpi):
    """The PDF rasterised by PDFium at ``dpi`` as a RIP does: scale dpi / 72, no rescaling
    to the bitmap's own size, no anti-aliasing; (clear (rows, cols) bool, page box in pt)."""
    pdfium = pytest.importorskip("pypdfium2")
    doc = pdfium.PdfDocument(str(pdf))
    try:
        page = doc[0]
        box = page.get_mediabox()
        bm = page.render(scale=dpi / 72, grayscale=True, no_smoothpath=True,
                         no_smoothimage=True, no_smoothtext=True)
        a = bm.to_numpy()
        page.close()
    finally:
        doc.close()
    a = a[..., 0] if a.ndim == 3 else a
    return a >= 128, box


def test_pdf_at_the_film_dpi_is_the_tiff_and_marks_land_where_fiducials_csv_says(film_run):
    """The page is on the device grid: ripped at 1200 dpi it has the TIFF's size and >= 99 %
    of its pixels; every mark's window lies where ``fiducials_csv`` says, with the pixel
    centres taken at their device positions (no scaling to the bitmap)."""
    out, man, rows = film_run
    d = preset("2.3mm")
    W, H = d.size_mm
    clear, box = _rip(out / man["artifacts"]["reflectance_film_pdf"]["path"], 1200)
    with Image.open(out / man["artifacts"]["reflectance_film_tiff"]["path"]) as im:
        tif = np.asarray(im, dtype=bool)
    p = 25.4 / 1200
    assert clear.shape == tif.shape == (math.ceil(H / p), math.ceil(W / p))
    assert box[0] == 0 and box[3] == pytest.approx(H * 72 / 25.4, abs=1e-5)  # top-left anchored
    assert (box[2] - box[0]) * 1200 / 72 == pytest.approx(tif.shape[1], abs=1e-4)
    # the image is the TIFF's raster, artwork included, one sample per device pixel
    assert np.mean(clear == tif) >= 0.9999
    dark = ~clear
    yy, xx = np.indices(dark.shape)
    cx, cy = (xx + 0.5) * p, H - (yy + 0.5) * p
    marks = [r for r in rows if r["kind"] in ("cross", "dot")]
    assert len(marks) >= 3
    for r in marks:
        ex, ey = _expected_mask_xy(float(r["part_x_mm"]), float(r["part_y_mm"]), W, H, True,
                                   1.003, 0.997)
        assert (float(r["mask_x_mm"]), float(r["mask_y_mm"])) == pytest.approx((ex, ey),
                                                                                 abs=1e-6)
        s = float(r["size_mm"])
        # the window's dark frame (1 s .. 1.5 s) and pointers, alone within 1.5 s + 40 um
        win = np.hypot(cx - ex, cy - ey) <= 1.5 * s / min(1.003, 0.997) + 0.04
        w = dark * win
        assert w.sum() * p * p > 0.8 * math.pi * ((1.5 * s) ** 2 - s ** 2)
        inner = np.hypot(cx - ex, cy - ey) < 0.55 * s
        assert dark[inner].mean() < 0.2  # the window is clear over the mark
        gx, gy = (w * cx).sum() / w.sum(), (w * cy).sum() / w.sum()
        assert math.hypot(gx - ex, gy - ey) <= CENTROID_TOL_MM, (r["id"], gx - ex, gy - ey)


@pytest.mark.parametrize("dpi", [1200])
def test_pdf_ripped_by_poppler_is_the_tiff(film_run, tmp_path, dpi):
    """pdftoppm (poppler's Splash, no anti-aliasing) at the film's dpi gives the TIFF: it
    resamples a 1-bit grey image at 1:1 (1.5 % grey pixels) and paints every pixel a vector
    path touches, so the film is one image mask with the artwork in it. Skipped without
    pdftoppm (poppler-utils)."""
    import shutil
    import subprocess

    exe = shutil.which("pdftoppm")
    if exe is None:
        pytest.skip("pdftoppm (poppler-utils) is not installed")
    out, man, _ = film_run
    stem = tmp_path / "rip"
    subprocess.run([exe, "-r", str(dpi), "-gray", "-aa", "no", "-aaVector", "no", "-png",
                    "-singlefile", str(out / man["artifacts"]["reflectance_film_pdf"]["path"]),
                    str(stem)], check=True, capture_output=True, timeout=120)
    with Image.open(f"{stem}.png") as im:
        grey = np.asarray(im.convert("L"))
    with Image.open(out / man["artifacts"]["reflectance_film_tiff"]["path"]) as im:
        tif = np.asarray(im, dtype=bool)
    assert grey.shape == tif.shape
    assert np.mean((grey > 0) & (grey < 255)) < 1e-4  # no resampling
    assert np.mean((grey >= 128) == tif) >= 0.999


def test_tiff_holds_the_right_sample_everywhere_on_the_sheet(film_run):
    out, man, _ = film_run
    d = preset("2.3mm")
    W, H = d.size_mm
    path = out / man["artifacts"]["reflectance_film_tiff"]["path"]
    with Image.open(path) as im:
        assert im.mode == "1" and im.info["compression"] == "group4"
        assert tuple(round(v) for v in im.info["dpi"]) == (1200, 1200)
        p = 25.4 / 1200
        assert im.size == (math.ceil(W / p), math.ceil(H / p))
        clear = np.asarray(im, dtype=bool)
    # the film samples, recomputed by the package for the same options
    job = prepare(d, ReflectanceOptions(source=man["reflectance"]["film"]["source"]["file"]),
                  MaskOptions(toner_side="down", scale_x=1.003, scale_y=0.997))
    fs = job.compose()
    # every 7th pixel along a few rows and columns spanning the sheet
    rows = np.r_[np.arange(150, clear.shape[0] - 150, 97)]
    cols = np.r_[np.arange(150, clear.shape[1] - 150, 7)]
    r, c = np.meshgrid(rows, cols, indexing="ij")
    u, v = (c + 0.5) * p, H - (r + 0.5) * p
    x, y = _part_xy(u, v, W, H, True, 1.003, 0.997)
    dist, m = cKDTree(d.lattice.centers).query(np.c_[x.ravel(), y.ravel()])
    lx = x.ravel() - d.lattice.centers[m, 0]
    ly = y.ravel() - d.lattice.centers[m, 1]
    s = d.dimple_diameter_mm / 32
    col, row = np.floor((lx + d.dimple_diameter_mm / 2) / s), np.floor((d.dimple_diameter_mm / 2
                                                                         - ly) / s)
    on_cap = np.hypot(lx, ly) < d.cap.rim_radius_mm - s  # well inside a cap
    want = fs.values[m, (row * 32 + col).astype(int).clip(0, 1023)] >= 128
    got = clear[r.ravel(), c.ravel()]
    assert on_cap.sum() > 3000
    assert np.array_equal(got[on_cap], want[on_cap])
    # some of both, so the comparison means something
    assert 0.05 < want[on_cap].mean() < 0.95


def test_pdf_image_is_at_exact_size_without_interpolation(film_run):
    from pypdf import PdfReader

    out, man, _ = film_run
    reader = PdfReader(out / man["artifacts"]["reflectance_film_pdf"]["path"])
    page = reader.pages[0]
    W, H = preset("2.3mm").size_mm
    p = 25.4 / 1200
    # the page: whole device pixels (a hair under), from the plate's top-left corner
    assert float(page.mediabox.width) == pytest.approx(math.ceil(W / p) * 72 / 1200, abs=2e-6)
    assert float(page.mediabox.width) <= math.ceil(W / p) * 72 / 1200
    assert float(page.mediabox.top) == pytest.approx(H / 25.4 * 72, abs=1e-5)
    img = page["/Resources"]["/XObject"]["/Im0"].get_object()
    assert img["/BitsPerComponent"] == 1 and img["/Interpolate"].value is False
    assert img["/ImageMask"].value is True and "/ColorSpace" not in img  # a stencil
    assert "/Im0 Do" in page.get_contents().get_data().decode()
    assert " f\n" not in page.get_contents().get_data().decode()  # no vector fill over it
    cols, rows = img["/Width"], img["/Height"]
    text = page.get_contents().get_data().decode()
    a, _, _, dd, e, f = (float(t) for t in text.split("cm")[0].split()[-6:])
    assert a / 72 * 25.4 == pytest.approx(cols * 25.4 / 1200, abs=1e-6)  # one pixel per dot
    assert dd / 72 * 25.4 == pytest.approx(rows * 25.4 / 1200, abs=1e-6)
    assert e == 0 and (f + dd) / 72 * 25.4 == pytest.approx(H, abs=1e-5)  # from the top-left
    assert f == pytest.approx(float(page.mediabox.bottom), abs=1e-6)  # it fills the page
    assert "TONER SIDE DOWN" in reader.metadata.subject and "hex27" in reader.metadata.title


@pytest.mark.slow
def test_same_input_same_bytes_and_grayscale_is_8_bit(tmp_path, phong_ptm):
    d = preset("2.3mm").replace(size_mm=(24.0, 24.0))
    design = tmp_path / "d.json"
    d.save(design)
    shas = []
    for k in ("a", "b"):
        assert main(["mask", "--design", str(design), "--reflectance", str(phong_ptm[0]),
                     "--halftone", "grayscale", "--dpi", "600", "--toner-side", "up",
                     "--out", str(tmp_path / k)]) == 0
        man = json.loads((tmp_path / k / "manifest.json").read_text())
        shas.append({r: a["sha256"] for r, a in man["artifacts"].items()})
    assert shas[0] == shas[1]
    a = man["artifacts"]["reflectance_film_tiff"]
    assert a["bits_per_pixel"] == 8 and a["ink_height_um"] == 100.0 and a["mirrored"] is False
    with Image.open(tmp_path / "b" / a["path"]) as im:
        assert im.mode == "L" and len(np.unique(np.asarray(im))) > 50


def test_build_stage_writes_the_film_and_refuses_what_it_cannot_print(tmp_path, phong_ptm):
    names = [n for n, _ in STAGES]
    assert names.index("reflectance film") < names.index("spec sheet")
    d = preset("2.3mm").replace(size_mm=(40.0, 40.0))
    r = ReflectanceOptions(source=phong_ptm[0], halftone="hex3", echo_iterations=2, dpi=600)
    ctx = BuildContext(design=d, out_dir=tmp_path, options=BuildOptions(reflectance=r))
    stage_reflectance(ctx)
    assert ctx.artifacts["reflectance_film_pdf"]["halftone"] == "hex3"
    assert ctx.artifacts["reflectance_film_tiff"]["dpi"] == 600
    with pytest.raises(ReflectanceError, match="polarity='master'"):
        BuildOptions(reflectance=r, mask=type(ctx.options.mask)(polarity="master")).check(d)
    with pytest.raises(ReflectanceError, match="mask-lattice='dots'"):
        BuildOptions(reflectance=r, mask=type(ctx.options.mask)(lattice="dots")).check(d)
    for bad, needle in ((dict(halftone="fm"), "halftone='fm'"), (dict(dpi=10), "dpi=10"),
                        (dict(echo_iterations=-1), "echo-iterations=-1"),
                        (dict(fit="huge"), "image-fit='huge'"), (dict(samples=1), "samples=1")):
        with pytest.raises(ReflectanceError, match=needle):
            ReflectanceOptions(source=phong_ptm[0], **bad)


def test_build_flags_reach_the_build_options(tmp_path, phong_ptm, capsys):
    from substrate.cli.build import options_from_args
    from substrate.cli.main import make_parser

    args = make_parser().parse_args(["build", "--preset", "2.3mm", "--reflectance",
                                     str(phong_ptm[0]), "--halftone", "hex3", "--dpi", "600",
                                     "--image-fit", "0.1", "--echo-iterations", "2"])
    r = options_from_args(args).reflectance
    assert (r.halftone, r.dpi, r.fit, r.echo_iterations) == ("hex3", 600, "0.1", 2)
    assert options_from_args(make_parser().parse_args(["build"])).reflectance is None
    # a film option without a film is refused in one line
    assert main(["build", "--preset", "2.3mm", "--halftone", "hex3", "--out",
                 str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["substrate: error: --halftone is a reflectance film option: it needs "
                   "--reflectance FILE"] and not (tmp_path / "x").exists()


def test_echo_figures_through_the_printer_raster(gen, phong_ptm):
    """Scored where the light leaves and enters in the raster the printer makes, the echo
    figures depend on the dpi: at 4800 dpi they come near the sample-level model, at 600 dpi
    (a pixel larger than a sample) samples merge and the echo reduction is lost."""
    from substrate.reflectance.echo_raster import echo_through_raster

    d = gen.small()
    got = {}
    for dpi in (600, 4800):
        job = prepare(d, ReflectanceOptions(source=phong_ptm[0], dpi=dpi))
        fs = job.compose()
        got[dpi] = echo_through_raster(d, fs.grid, fs.first, fs.values, fs.coefficients,
                                       fs.coverage, True, job.transform, job.dev,
                                       job.options.ink("down"))
        got[dpi]["discrete"] = fs.stats["discrete_rms_after"]
    assert abs(got[4800]["raster_rms_after"] - got[4800]["discrete"]) < 0.005
    assert got[4800]["raster_rms_after"] < got[4800]["raster_rms_before"]
    assert got[600]["raster_rms_after"] > 5 * got[600]["discrete"]
    assert got[600]["raster_dimples"] > 100
