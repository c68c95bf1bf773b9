"""JPEG-compressed PTMs and HSH RTI files, written here byte by byte from the formats'
descriptions (RTIViewer's and Relight's readers), and hostile inputs (issue 19): each is one
line and exit 2, nothing written, the memory a capture needs estimated before it is read."""

import io
import math
import os
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from substrate.cli import main
from substrate.errors import ReflectanceCorrupt, ReflectanceError
from substrate.reflectance import read_ptm, read_reflectance
from substrate.reflectance.rti import read_rti


def _jpeg(plane):
    buf = io.BytesIO()
    Image.fromarray(np.asarray(plane, np.uint8)).save(buf, format="JPEG", quality=100,
                                                      subsampling=0)
    return buf.getvalue()


def _jpeg_ptm(gen, fmt, planes, scale, bias, reference, transform, fixes):
    return gen.compressed_ptm(fmt, planes, scale, bias, reference, transform, fixes, _jpeg)


def test_jpeg_lrgb_with_prediction_inversion_and_side_information(tmp_path, gen):
    h, w = 24, 40
    planes = gen.smooth_planes(9, h, w, 1)
    # plane 2 predicted from 8, plane 4 from the inverted 7, plane 1 from 2 (a chain)
    reference = [-1, 2, 8, -1, 7, -1, -1, -1, -1]
    transform = [0, 0, 0, 0, 1, 0, 0, 0, 0]
    fixes = {3: [(0, 7), (w * h - 1, 250)]}  # file order: first = bottom-left
    scale = (0.5, 0.4, 0.3, 0.9, 0.8, 1.2)
    bias = (128, 120, 130, 100, 110, 0)
    path = tmp_path / "j.ptm"
    path.write_bytes(_jpeg_ptm(gen, "PTM_FORMAT_JPEG_LRGB", planes, scale, bias, reference,
                               transform, fixes))
    ptm = read_ptm(path)
    assert ptm.format == "PTM_FORMAT_JPEG_LRGB" and (ptm.height, ptm.width) == (h, w)
    want = planes.astype(float)
    want[3, -1, 0], want[3, 0, -1] = 7, 250  # file index 0 = bottom-left, last = top-right
    got_bytes = ptm.coefficients[:, :, 0, :] / np.asarray(scale) + np.asarray(bias)
    err = np.abs(got_bytes - np.moveaxis(want[:6], 0, -1))
    assert err.max() <= 3 and err.mean() < 0.8  # JPEG at quality 100: a few levels
    assert got_bytes[-1, 0, 3] == pytest.approx(7) and got_bytes[0, -1, 3] == pytest.approx(250)
    assert np.abs(ptm.rgb.astype(int) - np.moveaxis(planes[6:], 0, -1)).max() <= 3
    # the reflectance: a5 at the zenith times the luma of the colour
    rm = read_reflectance(path)
    y = (np.moveaxis(planes[6:], 0, -1) / 255.0) @ np.array([0.2126, 0.7152, 0.0722])
    assert rm.evaluate(0, 0) == pytest.approx(np.clip((want[5] - 0) * 1.2 / 255 * y, 0, 1),
                                              abs=0.03)


def test_jpeg_rgb_planes_are_coefficient_major(tmp_path, gen):
    h, w = 16, 20
    planes = gen.smooth_planes(18, h, w, 2)
    path = tmp_path / "r.ptm"
    path.write_bytes(_jpeg_ptm(gen, "PTM_FORMAT_JPEG_RGB", planes, (1.0,) * 6, (0,) * 6,
                               [-1] * 18, [0] * 18, {}))
    ptm = read_ptm(path)
    # coefficient k of channel c is plane 3 k + c
    for k in range(6):
        for c in range(3):
            assert np.abs(ptm.coefficients[:, :, c, k] - planes[3 * k + c]).max() <= 3


@pytest.mark.parametrize("edit,needle", [
    (lambda r: b"\n".join(ln if i != 8 else b"0 0 0 0 5 0 0 0 0"
                          for i, ln in enumerate(r.split(b"\n", 14))), "motion-compensated"),
    (lambda r: r[:-10], "the planes' sizes add up"),
    (lambda r: r.replace(b"\n100\n", b"\nhigh\n"), "quality line"),
])
def test_broken_jpeg_ptms_are_refused(tmp_path, gen, edit, needle):
    planes = gen.smooth_planes(9, 8, 8, 3)
    raw = _jpeg_ptm(gen, "PTM_FORMAT_JPEG_LRGB", planes, (1.0,) * 6, (0,) * 6, [-1] * 9,
                    [0] * 9, {})
    (tmp_path / "b.ptm").write_bytes(edit(raw))
    with pytest.raises(ReflectanceCorrupt, match=needle):
        read_ptm(tmp_path / "b.ptm")


def _hsh_file(terms_rgb, scale, bias, comments=("#HSH1.2", "#a comment")):
    """An HSH .rti: ``terms_rgb`` (h, w, 3, T) uint8, row 0 at the top (stored first)."""
    h, w, bands, t = terms_rgb.shape
    head = "\n".join([*comments, "3", f"{w} {h} {bands}", f"{t} 2 1"]) + "\n"
    return (head.encode() + struct.pack(f"<{t}f", *scale) + struct.pack(f"<{t}f", *bias)
            + np.ascontiguousarray(terms_rgb, np.uint8).tobytes())


def test_hsh_rti_constant_term_orientation_and_bands(tmp_path):
    """Only the constant harmonic H0 = 1 / sqrt(2 pi): a biquadratic with a5 alone, exactly;
    the first stored row is the top; grey is the Rec. 709 mix of the bands."""
    h, w, t = 6, 5, 9
    terms = np.zeros((h, w, 3, t), np.uint8)
    terms[0, :, :, 0] = (200, 100, 50)  # top row: R, G, B
    terms[1:, :, :, 0] = 90
    scale, bias = [2.0] + [1.0] * (t - 1), [0.0] * t
    path = tmp_path / "c.rti"
    path.write_bytes(_hsh_file(terms, scale, bias))
    rm = read_rti(path)
    h0 = 1 / math.sqrt(2 * math.pi)
    top = (200 * 0.2126 + 100 * 0.7152 + 50 * 0.0722) / 255 * 2.0 * h0
    assert rm.coefficients[0, 0] == pytest.approx([0, 0, 0, 0, 0, top], abs=1e-9)
    assert rm.coefficients[-1, -1, 5] == pytest.approx(90 / 255 * 2.0 * h0, abs=1e-9)
    assert rm.source["hsh_projection_rms"] < 1e-9


def test_hsh_rti_tilted_term_projects_with_its_residual(tmp_path):
    """H3 = sqrt(6/pi) sqrt(cos t - cos^2 t) sin(phi) is odd in y: its projection has a4 > 0,
    no even terms, and a residual the source reports."""
    terms = np.zeros((2, 2, 3, 4), np.uint8)
    terms[..., 3] = 255
    rm = read_rti(_write(tmp_path / "t.rti", _hsh_file(terms, [1.0] * 4, [0.0] * 4)))
    c = rm.coefficients[0, 0]
    assert c[4] > 0.3 and abs(c[3]) < 1e-6 and abs(c[0]) + abs(c[1]) + abs(c[5]) < 1e-6
    assert 0 < rm.source["hsh_projection_rms"] < 0.2


def _write(path, raw):
    path.write_bytes(raw)
    return path


@pytest.mark.parametrize("edit,needle", [
    (lambda r: r.replace(b"\n3\n", b"\n2\n", 1), "RTI type 2 is not read"),
    (lambda r: r[:-1], "bytes, an HSH"),
    (lambda r: r.replace(b"4 2 1", b"5 2 1"), "one-byte terms"),
])
def test_broken_hsh_files_are_refused(tmp_path, edit, needle):
    raw = _hsh_file(np.zeros((2, 2, 3, 4), np.uint8), [1.0] * 4, [0.0] * 4)
    with pytest.raises(ReflectanceCorrupt, match=needle):
        read_rti(_write(tmp_path / "b.rti", edit(raw)))


# -- hostile inputs (issue 19): the command line, one line, exit 2, nothing written ----------
def _png_1bit(path, w, h):
    """A w x h 1-bit PNG of zeros, written here row by row (no image in memory)."""
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    z = zlib.compressobj(9)
    row = bytes(1 + (w + 7) // 8)
    idat = b"".join(z.compress(row) for _ in range(h)) + z.flush()
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 1, 0,
                                                                       0, 0, 0))
                     + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


def _lp(folder, names):
    dirs = [(math.sin(a) * math.cos(b), math.sin(a) * math.sin(b), math.cos(a))
            for a, b in [(0.3, 0), (0.3, 2), (0.3, 4), (0.8, 1), (0.8, 3), (0.8, 5), (1.1, 0.5),
                         (1.1, 2.5)]]
    lines = [f"{n} {d[0]:.6f} {d[1]:.6f} {d[2]:.6f}" for n, d in zip(names, dirs, strict=False)]
    (folder / "s.lp").write_text(f"{len(lines)}\n" + "\n".join(lines) + "\n")
    return folder / "s.lp"


@pytest.fixture
def refuse(tmp_path, capsys, gen):
    """``refuse(path, *flags)``: the one line ``substrate mask`` prints (exit 2, no output)."""
    design = tmp_path / "d.json"
    gen.small().save(design)

    def run(path, *flags):
        out = tmp_path / "out"
        capsys.readouterr()
        code = main(["mask", "--design", str(design), "--reflectance", str(path), "--out",
                     str(out), *flags])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "Traceback" not in err[0], (code, err)
        assert not out.exists()
        return err[0]
    return run


def test_ptm_scales_that_overflow_are_refused(tmp_path, refuse):
    raw = (b"PTM_1.2\nPTM_FORMAT_LUM\n2\n2\n1e308 1e308 1 1 1 1\n0 0 0 0 0 0\n"
           + bytes([255, 255, 1, 1, 1, 200]) * 4)
    assert "must be finite and within" in refuse(_write(tmp_path / "o.ptm", raw))


def test_ptm_bias_of_400_digits(tmp_path, refuse):
    raw = b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1\n" + b"7" * 400 + b" 0 0 0 0 0\n" + bytes(6)
    assert "biases" in refuse(_write(tmp_path / "b.ptm", raw))


def test_a_16384_square_lum_ptm_is_estimated_before_it_is_read(tmp_path, refuse):
    head = b"PTM_1.2\nPTM_FORMAT_LUM\n16384\n16384\n1 1 1 1 1 1\n0 0 0 0 0 0\n"
    path = tmp_path / "big.ptm"
    with open(path, "wb") as fh:  # sparse: the header, then a hole of the right size
        fh.write(head)
        fh.truncate(len(head) + 16384 * 16384 * 6)
    msg = refuse(path)
    assert "GiB of memory, above the budget" in msg and "--allow-large" in msg


def test_an_lp_count_of_5000_digits(tmp_path, refuse):
    (tmp_path / "c.lp").write_text("9" * 5000 + "\na.png 0 0 1\n")
    assert "image count" in refuse(tmp_path / "c.lp")


def test_a_20000_square_1_bit_png_in_an_lp(tmp_path, refuse, monkeypatch):
    monkeypatch.setenv("SUBSTRATE_MEMORY_BUDGET", str(16 << 30))  # any machine's default
    _png_1bit(tmp_path / "huge.png", 20000, 20000)
    lp = _lp(tmp_path, ["huge.png"] * 8)
    msg = refuse(lp)
    assert "8 images of 20000 x 20000 px" in msg and "above the budget" in msg


def test_eight_lp_images_of_10000_x_8000_over_a_stated_budget(tmp_path, refuse, monkeypatch):
    _png_1bit(tmp_path / "i.png", 10000, 8000)
    monkeypatch.setenv("SUBSTRATE_MEMORY_BUDGET", str(3 << 30))
    msg = refuse(_lp(tmp_path, ["i.png"] * 8))
    assert "needs about 6.6 GiB of memory, above the budget of 3.0 GiB (SUBSTRATE_MEMORY" in msg


def test_an_lp_image_that_is_a_fifo(tmp_path, refuse):
    os.mkfifo(tmp_path / "f.png")
    assert "is a FIFO, device or socket, not a file" in refuse(_lp(tmp_path, ["f.png"] * 8))


def test_a_folder_or_device_given_to_reflectance(tmp_path, refuse):
    assert "is a folder, not a file" in refuse(tmp_path)
    assert "is a character device, not a file" in refuse("/dev/null")
    assert "no such file" in refuse(tmp_path / "none.ptm")
    with pytest.raises(ReflectanceError, match="is a folder"):
        read_reflectance(tmp_path)
