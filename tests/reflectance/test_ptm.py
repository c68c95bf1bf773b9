"""PTM 1.2: a hand-made file whose values are computed here by hand, files written by the
test's own byte-level writer, the package's writer read back for each format, synthetic
reflectance (Lambertian and Phong reliefs, a textured sphere) through real files, and broken
files refused with one line."""

import numpy as np
import pytest

from substrate import preset
from substrate.errors import ReflectanceCorrupt
from substrate.reflectance import read_ptm, read_reflectance, write_ptm

Y = (0.2126, 0.7152, 0.0722)  # Rec. 709 luma


def test_hand_made_lum_file_decodes_to_the_values_computed_by_hand(tmp_path):
    scale = (2.0, 0.5, 1.0, 0.25, 4.0, 1.0)
    bias = (128, 0, 10, 100, 64, 0)
    # file order: bottom row first, left to right
    pixels = [[130, 4, 12, 104, 66, 200],   # bottom-left
              [128, 0, 10, 100, 64, 51],    # bottom-right
              [120, 20, 0, 0, 60, 255],     # top-left
              [128, 0, 10, 100, 64, 0]]     # top-right
    raw = (b"PTM_1.2\nPTM_FORMAT_LUM\n2\n2\n2.0 0.5 1.0 0.25 4.0 1.0\n128 0 10 100 64 0\n"
           + bytes(sum(pixels, [])))
    path = tmp_path / "hand.ptm"
    path.write_bytes(raw)
    p = read_ptm(path)
    assert (p.format, p.width, p.height, p.scale, p.bias) == ("PTM_FORMAT_LUM", 2, 2, scale, bias)
    c = p.coefficients[:, :, 0, :]
    # (byte - bias) * scale, worked out by hand; row 0 is the top of the image
    assert c[1, 0].tolist() == [4.0, 2.0, 2.0, 1.0, 8.0, 200.0]
    assert c[0, 0].tolist() == [-16.0, 10.0, -10.0, -25.0, -16.0, 255.0]
    assert c[1, 1].tolist() == [0, 0, 0, 0, 0, 51.0]
    assert c[0, 1].tolist() == [0, 0, 0, 0, 0, 0.0]
    # L(0.5, -0.25) = a0/4 + a1/16 - a2/8 + a3/2 - a4/4 + a5, by hand:
    # bottom-left 1 + 0.125 - 0.25 + 0.5 - 2 + 200; top-left -4 + 0.625 + 1.25 - 12.5 + 4 + 255
    r = p.reflectance().evaluate(0.5, -0.25)
    assert r == pytest.approx(np.array([[244.375, 0.0], [199.375, 51.0]]) / 255, abs=1e-12)


def test_hand_made_lrgb_and_rgb_files(tmp_path):
    # LRGB, 1 x 2: all coefficient bytes first (bottom pixel first), then R, G, B per pixel
    raw = (b"PTM_1.2\nPTM_FORMAT_LRGB\n1 2\n1 1 1 1 1 1\n0 0 0 0 0 0\n"
           + bytes([0, 0, 0, 0, 0, 255]) + bytes([0, 0, 0, 0, 0, 102])
           + bytes([255, 0, 0]) + bytes([0, 255, 255]))
    (tmp_path / "l.ptm").write_bytes(raw)
    p = read_ptm(tmp_path / "l.ptm")
    assert p.rgb[1, 0].tolist() == [255, 0, 0] and p.rgb[0, 0].tolist() == [0, 255, 255]
    # bottom: L = 255 and pure red -> 0.2126; top: L = 102 (0.4) and cyan -> 0.4 * (G + B)
    g = p.reflectance().evaluate(0.3, 0.2)
    assert g[1, 0] == pytest.approx(Y[0], abs=1e-12)
    assert g[0, 0] == pytest.approx(0.4 * (Y[1] + Y[2]), abs=1e-12)
    # RGB, 1 x 1: one coefficient block per channel, red first
    raw = (b"PTM_1.2\nPTM_FORMAT_RGB\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n"
           + bytes([0, 0, 0, 0, 0, 255]) + bytes([0, 0, 0, 0, 0, 0]) + bytes([0, 0, 0, 0, 50, 255]))
    (tmp_path / "r.ptm").write_bytes(raw)
    p = read_ptm(tmp_path / "r.ptm")
    assert p.coefficients.shape == (1, 1, 3, 6)
    assert p.coefficients[0, 0, 2, 4] == 50.0
    # grey = (0.2126 * 255 + 0.0722 * (50 v + 255)) / 255 at v = -0.5
    assert p.reflectance().evaluate(0.0, -0.5)[0, 0] == pytest.approx(
        Y[0] + Y[2] * (255 - 25) / 255, abs=1e-12)


def _quantise_here(c):
    """A quantisation written here: scale = span / 255, bias = floor(-min / scale)."""
    lo, hi = c.reshape(-1, 6).min(axis=0), c.reshape(-1, 6).max(axis=0)
    scale = np.where(hi > lo, (hi - lo) / 255, 1.0)
    bias = np.floor(-lo / scale)
    q = np.clip(np.rint(c / scale + bias), 0, 255).astype(np.uint8)
    return q, scale, bias, (q - bias) * scale


@pytest.mark.parametrize("one_line", [False, True])
def test_reader_reads_the_tests_own_writer_exactly(tmp_path, gen, one_line):
    """A Phong-lit relief fitted here, three colour channels, written byte by byte here."""
    n, albedo = gen.relief(30, 40)
    dirs = gen.light_dirs()
    tint = [(1.0, 0.8, 0.6), (0.9, 1.0, 0.7), (0.6, 0.7, 1.0)]
    coef = np.stack([gen.lstsq_fit(gen.phong(n, albedo * t[0], dirs), dirs) * 255
                     for t in tint], axis=2)  # (h, w, 3, 6)
    q, scale, bias, expect = _quantise_here(coef)
    raw = gen.ptm_file("PTM_FORMAT_RGB", [q[:, :, i, :] for i in range(3)], scale, bias,
                       one_line_size=one_line)
    (tmp_path / "x.ptm").write_bytes(raw)
    p = read_ptm(tmp_path / "x.ptm")
    assert np.array_equal(p.coefficients, expect)
    assert np.abs(p.coefficients - coef).max() <= scale.max()  # and close to the fit


@pytest.mark.parametrize("fmt", ["PTM_FORMAT_LUM", "PTM_FORMAT_LRGB", "PTM_FORMAT_RGB"])
def test_round_trip_of_each_format(tmp_path, gen, fmt):
    n, albedo = gen.sphere(48, 64)
    dirs = gen.light_dirs()
    blocks = 3 if fmt == "PTM_FORMAT_RGB" else 1
    coef = np.stack([gen.lstsq_fit(gen.lambert(n, albedo * (1 - 0.2 * i), dirs), dirs) * 255
                     for i in range(blocks)], axis=2)
    rng = np.random.default_rng(7)
    rgb = rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8) if fmt.endswith("LRGB") else None
    path = write_ptm(tmp_path / "s.ptm", fmt, coef, rgb)
    p = read_ptm(path)
    assert p.format == fmt and (p.width, p.height) == (64, 48)
    assert p.coefficients.shape == (48, 64, blocks, 6)
    step = np.asarray(p.scale)
    span = coef.reshape(-1, 6).max(axis=0) - coef.reshape(-1, 6).min(axis=0)
    assert np.all(step <= span / 254 * (1 + 1e-8) + 1e-300)  # each range over 254 steps
    assert np.all(np.abs(p.coefficients - coef) <= step / 2 * (1 + 1e-9))
    if rgb is not None:
        assert np.array_equal(p.rgb, rgb)
    else:
        assert p.rgb is None
    assert path.read_bytes() == write_ptm(tmp_path / "t.ptm", fmt, coef, rgb).read_bytes()


def test_textured_sphere_through_a_real_lrgb_file(tmp_path, gen):
    """The seed's Fig. 9 sphere: luminance from the shape, colour from the texture; the grey
    read back is (L / 255) * Y(rgb) / 255 of what was written."""
    n, albedo = gen.sphere(60, 60)
    dirs = gen.light_dirs()
    lum = gen.lstsq_fit(gen.lambert(n, np.ones_like(albedo), dirs), dirs) * 255
    rgb = np.rint(np.dstack([albedo, albedo * 0.5, 1 - albedo]) * 255).astype(np.uint8)
    p = read_ptm(write_ptm(tmp_path / "sphere.ptm", "PTM_FORMAT_LRGB", lum, rgb))
    yr = (rgb / 255.0) @ np.array(Y)
    step = np.asarray(p.scale)
    for u, v in [(0.0, 0.0), (0.5, 0.3), (-0.6, -0.2)]:
        b = np.array([u * u, v * v, u * v, u, v, 1.0])
        want = np.clip(lum @ b / 255 * yr, 0, 1)
        got = p.reflectance().evaluate(u, v)
        assert np.abs(got - want).max() <= (step / 2) @ np.abs(b) / 255 + 1e-12


@pytest.mark.parametrize("raw,needle", [
    (b"not a ptm\n", "not a PTM file: the first line must be PTM_1.2"),
    (b"PTM_1.1\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + bytes(6),
     "PTM version 'PTM_1.1' is not supported"),
    (b"PTM_1.2\nPTM_FORMAT_JPEGLS_LRGB\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n",
     "PTM_FORMAT_JPEGLS_LRGB header: the quality line must be a whole number"),
    (b"PTM_1.2\nPTM_FORMAT_PTM_LUT\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n",
     "PTM_FORMAT_PTM_LUT is not read (look-up-table PTMs: no description of their layout"),
    (b"PTM_1.2\nPTM_FORMAT_PTM_C_LUT\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + bytes(40),
     "PTM_FORMAT_PTM_C_LUT is not read"),
    (b"PTM_1.2\nPTM_FORMAT_JPEG_LRGB\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n",
     "the quality line must be a whole number"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1e308 1 1 1 1 1\n0 0 0 0 0 0\n\xff\x00\x00\x00\x00\x00",
     "must be finite and within"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1\n" + b"9" * 400 + b" 0 0 0 0 0\n" + bytes(6),
     "must be six whole numbers within"),
    (b"PTM_1.2\nPTM_FORMAT_HSH\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n", "format 'PTM_FORMAT_HSH'"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n4\n4\n1 1 1\n", "truncated header: 5 of the 14 numbers"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n0\n5\n1 1 1 1 1 1\n0 0 0 0 0 0\n", "size 0 x 5"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 x 1 1 1 1\n0 0 0 0 0 0\n" + bytes(6), "scales"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1\n0 0 0.5 0 0 0\n" + bytes(6), "biases"),
    (b"PTM_1.2\nPTM_FORMAT_LRGB\n4\n4\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + bytes(10),
     "truncated: 10 bytes of pixel data, PTM_FORMAT_LRGB of 4 x 4 needs 144"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1\n0 0 0 0 0 0\n" + bytes(9),
     "3 bytes after the pixel data"),
    (b"PTM_1.2\nPTM_FORMAT_LUM\n1\n1\n1 1 1 1 1 1 7\n0 0 0 0 0 0\n", "header has 15 numbers"),
    (b"PTM_1.2\n\xff\xfe\n", "not ASCII"),
])
def test_broken_files_are_refused_naming_the_rule(tmp_path, raw, needle):
    path = tmp_path / "bad.ptm"
    path.write_bytes(raw)
    with pytest.raises(ReflectanceCorrupt) as ei:
        read_ptm(path)
    msg = str(ei.value)
    assert needle in msg and str(path) in msg and "\n" not in msg
    with pytest.raises(ReflectanceCorrupt):
        read_reflectance(path)


def test_every_truncation_of_a_real_file_is_refused(tmp_path, relief_ptm):
    raw = relief_ptm[0].read_bytes()
    for cut in (1, 10, 30, 60, 100, len(raw) // 2, len(raw) - 1):
        (tmp_path / "cut.ptm").write_bytes(raw[:cut])
        with pytest.raises(ReflectanceCorrupt):
            read_ptm(tmp_path / "cut.ptm")


def test_cli_refuses_a_truncated_ptm_in_one_line_and_writes_nothing(tmp_path, capsys,
                                                                    relief_ptm):
    from substrate.cli import main

    bad = tmp_path / "trunc.ptm"
    bad.write_bytes(relief_ptm[0].read_bytes()[:-100])
    design = tmp_path / "d.json"
    preset("2.3mm").save(design)
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["mask", "--design", str(design), "--reflectance", str(bad), "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truncated" in err[0] and "Traceback" not in err[0]
    assert not out.exists()
    assert main(["build", "--preset", "2.3mm", "--reflectance", str(tmp_path / "none.ptm"),
                 "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err and not out.exists()
