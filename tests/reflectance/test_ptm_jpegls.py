"""JPEG-LS PTMs (``PTM_FORMAT_JPEGLS_LRGB``, ``_RGB``). No such file is public, so each is
written here: known coefficient bytes, coded plane by plane with CharLS (imagecodecs), in the
layout of the JPEG PTMs (the seven header lines, prediction between planes, side
information; gen.compressed_ptm). The reader must give back those bytes (exactly when
lossless, within NEAR when near-lossless), the rendering must be the PTM polynomial
evaluated here, and a broken file or a missing decoder is one line, exit 2."""

import io
import sys

import imagecodecs
import numpy as np
import pytest
from PIL import Image

from substrate import preset
from substrate.cli import main
from substrate.errors import ReflectanceCorrupt, ReflectanceError
from substrate.reflectance import read_ptm, read_reflectance

Y = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 luma


def _lossless(plane):
    return imagecodecs.jpegls_encode(plane)


def _near(n):
    return lambda plane: imagecodecs.jpegls_encode(plane, level=n)


def _noisy_planes(gen, count, h, w, seed):
    """Smooth planes with +-6 of noise, so that JPEG-LS has something to lose."""
    noise = np.random.default_rng(seed).integers(-6, 7, size=(count, h, w))
    return np.clip(gen.smooth_planes(count, h, w, seed) + noise, 0, 255).astype(np.uint8)


def _poly(a, u, v):
    """The PTM biquadratic a0 u^2 + a1 v^2 + a2 u v + a3 u + a4 v + a5, written out."""
    return (a[..., 0] * u * u + a[..., 1] * v * v + a[..., 2] * u * v + a[..., 3] * u
            + a[..., 4] * v + a[..., 5])


LRGB_REFERENCE = [-1, 2, 8, -1, 7, -1, -1, -1, -1]  # 2 from 8, 1 from 2 (a chain), 4 from 7
LRGB_TRANSFORM = [0, 0, 0, 0, 1, 0, 0, 0, 0]         # 4 from the inverted 7
SCALE = (0.5, 0.4, 0.3, 0.9, 0.8, 1.2)
BIAS = (128, 120, 130, 100, 110, 3)


def _lrgb_file(gen, planes, encode=_lossless, fixes=None, parameter=0):
    return gen.compressed_ptm("PTM_FORMAT_JPEGLS_LRGB", planes, SCALE, BIAS, LRGB_REFERENCE,
                              LRGB_TRANSFORM, fixes or {}, encode, parameter)


def test_lossless_lrgb_gives_back_every_byte_and_the_polynomial(tmp_path, gen):
    h, w = 24, 40
    planes = _noisy_planes(gen, 9, h, w, 1)
    fixes = {3: [(0, 7), (w * h - 1, 250)], 4: [(w + 2, 0)]}  # file order: 0 = bottom-left
    path = tmp_path / "ls.ptm"
    path.write_bytes(_lrgb_file(gen, planes, fixes=fixes))
    ptm = read_ptm(path)
    assert ptm.format == "PTM_FORMAT_JPEGLS_LRGB" and (ptm.height, ptm.width) == (h, w)
    assert (ptm.scale, ptm.bias) == (SCALE, BIAS)
    want = planes.astype(float)
    want[3, -1, 0], want[3, 0, -1], want[4, -2, 2] = 7, 250, 0  # the side information
    coef = (np.moveaxis(want[:6], 0, -1) - np.asarray(BIAS)) * np.asarray(SCALE)
    assert np.array_equal(ptm.coefficients[:, :, 0, :], coef)
    assert np.array_equal(ptm.rgb, np.moveaxis(planes[6:], 0, -1))
    y = (np.moveaxis(planes[6:], 0, -1) / 255.0) @ Y
    rm = read_reflectance(path)
    for u, v in [(0.0, 0.0), (0.5, 0.3), (-0.6, -0.2), (0.1, -0.7)]:
        want_grey = np.clip(_poly(coef, u, v) / 255 * y, 0, 1)
        assert np.abs(rm.evaluate(u, v) - want_grey).max() <= 1e-12


def test_near_lossless_rgb_is_within_near_and_coefficient_major(tmp_path, gen):
    h, w, near = 16, 20, 2
    planes = _noisy_planes(gen, 18, h, w, 2)
    scale = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
    bias = (100, 110, 120, 130, 140, 0)
    path = tmp_path / "rgb.ptm"
    path.write_bytes(gen.compressed_ptm("PTM_FORMAT_JPEGLS_RGB", planes, scale, bias,
                                        [-1] * 18, [0] * 18, {}, _near(near), near))
    ptm = read_ptm(path)
    assert ptm.coefficients.shape == (h, w, 3, 6) and ptm.rgb is None
    got = ptm.coefficients / np.asarray(scale) + np.asarray(bias)  # back to bytes
    assert np.allclose(got, np.rint(got), atol=1e-9)
    err = [np.abs(got[:, :, c, k] - planes[3 * k + c]) for k in range(6) for c in range(3)]
    assert max(e.max() for e in err) <= near  # coefficient k of channel c is plane 3 k + c
    assert sum(e.max() for e in err) > 0      # and the coding did lose something
    exact = (np.moveaxis(planes.reshape(6, 3, h, w), (0, 1), (-1, -2)) - np.asarray(bias)
             ) * np.asarray(scale)           # (h, w, c, k) as written
    for u, v in [(0.0, 0.0), (0.4, -0.5)]:
        want = np.clip(_poly(exact, u, v) / 255 @ Y, 0, 1)
        bound = near * np.abs(np.asarray(scale) * [u * u, v * v, u * v, u, v, 1]).sum() / 255
        assert np.abs(ptm.reflectance().evaluate(u, v) - want).max() <= bound + 1e-12


def _jpeg(plane):
    buf = io.BytesIO()
    Image.fromarray(plane).save(buf, format="JPEG", quality=100)
    return buf.getvalue()


def _truncated_stream(plane):
    return imagecodecs.jpegls_encode(plane)[:-40]


def _garbled_scan(plane):
    """The stream's headers, then 0xFF bytes for the coded scan, then the end marker."""
    s = imagecodecs.jpegls_encode(plane)
    sos = s.index(b"\xff\xda")
    data = sos + 2 + int.from_bytes(s[sos + 2:sos + 4], "big")
    return s[:data] + b"\xff" * (len(s) - data - 2) + b"\xff\xd9"


@pytest.mark.parametrize("build,needle", [
    (lambda g, p: _lrgb_file(g, p)[:-10], "the planes' sizes add up"),
    (lambda g, p: _lrgb_file(g, p, encode=_truncated_stream),
     "plane 8: its JPEG-LS stream does not end with the end-of-image marker (FF D9)"),
    (lambda g, p: _lrgb_file(g, p, encode=_garbled_scan),
     "plane 8: not a readable JPEG-LS stream (JpeglsError)"),
    (lambda g, p: _lrgb_file(g, p, encode=_jpeg), "plane 8 is no JPEG-LS frame header"),
    (lambda g, p: _lrgb_file(g, p, encode=lambda a: imagecodecs.jpegls_encode(a[:, :-1])),
     "plane 8 is a 7 x 6 px JPEG-LS of 1 component(s), 8 bits, must be an 8-bit grey "
     "JPEG-LS of 8 x 6"),
    (lambda g, p: _lrgb_file(g, p, encode=lambda a: imagecodecs.jpegls_encode(
        np.dstack([a, a, a]))), "JPEG-LS of 3 component(s)"),
    (lambda g, p: _lrgb_file(g, p).replace(b"\n0\n", b"\nnear\n", 1), "quality line"),
])
def test_broken_jpegls_ptms_are_one_line_and_exit_2(tmp_path, gen, capsys, build, needle):
    raw = build(gen, _noisy_planes(gen, 9, 6, 8, 3))
    bad = tmp_path / "bad.ptm"
    bad.write_bytes(raw)
    with pytest.raises(ReflectanceCorrupt) as ei:
        read_ptm(bad)
    assert needle in str(ei.value) and "\n" not in str(ei.value)
    design, out = tmp_path / "d.json", tmp_path / "out"
    preset("2.3mm").save(design)
    capsys.readouterr()
    assert main(["mask", "--design", str(design), "--reflectance", str(bad), "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and not out.exists()


def test_without_imagecodecs_a_jpegls_ptm_is_refused_naming_the_package(tmp_path, gen,
                                                                         monkeypatch, capsys):
    path = tmp_path / "ls.ptm"
    path.write_bytes(_lrgb_file(gen, _noisy_planes(gen, 9, 6, 8, 4)))
    monkeypatch.setitem(sys.modules, "imagecodecs", None)  # import imagecodecs fails
    with pytest.raises(ReflectanceError, match="needs the imagecodecs package") as ei:
        read_ptm(path)
    assert not isinstance(ei.value, ReflectanceCorrupt) and "\n" not in str(ei.value)
    design = tmp_path / "d.json"
    preset("2.3mm").save(design)
    capsys.readouterr()
    assert main(["mask", "--design", str(design), "--reflectance", str(path), "--out",
                 str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "imagecodecs" in err[0]
