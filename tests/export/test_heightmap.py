"""The plate height map (16-bit PNG) and its pixel pitch rules. Expected heights come from
the sphere formula over an independent hex block (conftest), read back with an independent
PNG decoder (Pillow)."""

import math
import struct
import zlib

import numpy as np
import pytest

from registration.fiducials import place_fiducials
from substrate import OptionError
from substrate.export.heightmap import (
    MAX_HEIGHTMAP_PIXELS,
    check_pixel_um,
    plate_pixel_um,
    write_heightmap_png,
)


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


def test_independent_centres_match_the_design(small_design, hex_centres):
    d = small_design()
    c = hex_centres(d)
    # the small design is not symmetric: a flipped or mirrored map would not match
    for flip in ((1, -1), (-1, 1)):
        mirrored = (c - (4.0, 4.2)) * flip + (4.0, 4.2)
        assert as_set(mirrored) != as_set(c)
    assert as_set(c) == as_set(d.lattice.centers)


@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_heightmap_round_trips_within_one_grey_level(tmp_path, polarity, small_design, cap,
                                                     analytic_height_above_top):
    from PIL import Image

    d = small_design()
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
    assert step_mm == pytest.approx(cap.h_mm / 65535, rel=1e-12)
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
    assert got.min() >= (top if polarity == "master" else top - cap.h_mm) - 1e-12
    # the plate top is exactly an end of the scale; the cap's extreme nearly the other
    flat, extreme = (0, 65535) if polarity == "master" else (65535, 0)
    assert (lev == flat).mean() > 0.2 and np.abs(lev - extreme).min() < 500


def test_heightmap_bytes_are_deterministic(tmp_path, small_design):
    a, _ = write_heightmap_png(small_design(), tmp_path / "a.png", pixel_um=25)
    b, _ = write_heightmap_png(small_design(), tmp_path / "b.png", pixel_um=25)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("bad", [0, -5, float("nan"), "ten"])
def test_bad_pixel_pitch_is_refused_with_the_value(bad, small_design):
    with pytest.raises(OptionError, match="heightmap-pixel-um"):
        check_pixel_um(small_design(), bad)


def test_too_fine_a_pixel_pitch_is_refused_before_writing(small_design):
    big = small_design(size_mm=(210.0, 297.0))
    with pytest.raises(OptionError, match=r"heightmap-pixel-um=1 .*use >= "):
        check_pixel_um(big, 1)


def test_default_pitch_is_coarsened_for_a_large_plate(small_design):
    um, note = plate_pixel_um(small_design(size_mm=(210.0, 297.0)), None)
    assert um > 10 and note and "coarsened" in note
    assert math.ceil(210 / (um * 1e-3)) * math.ceil(297 / (um * 1e-3)) <= MAX_HEIGHTMAP_PIXELS
    assert plate_pixel_um(small_design(), None) == (10.0, None)


def _independent_marks(fids, x, y, w_mm, mirrored, eps=0.0):
    """Pixels inside the crosses and vernier bars, from the fiducial table alone: a cross is
    two bars (s by 0.2 s), a vernier 41 bars 0.1 mm wide at 0.2 mm, 0.6 mm long from the
    interface line away from the mask side (the index bar 0.3 mm longer)."""
    X, Y = np.meshgrid(x, y)
    if mirrored:
        X = w_mm - X
    inside = np.zeros(X.shape, bool)
    lt = (lambda a, b: a < b - 1e-9) if eps == 0 else (lambda a, b: a < b + eps)  # noqa: E731
    for f in fids:
        dx, dy = X - f["x_mm"], Y - f["y_mm"]
        if f["kind"] == "cross":
            h, t = f["size_mm"] / 2, 0.1 * f["size_mm"]
            inside |= (lt(abs(dx), h) & lt(abs(dy), t)) | (lt(abs(dx), t) & lt(abs(dy), h))
        elif f["kind"].startswith("vernier"):
            a = math.radians(f["axis_deg"])
            v = (round(math.cos(a)), round(math.sin(a)))  # towards the mask
            along = dx if v[0] == 0 else dy
            across = dx * v[0] + dy * v[1]
            for k in range(-20, 21):
                depth = 0.6 + (0.3 if k == 0 else 0.0)
                inside |= lt(abs(along - 0.2 * k), 0.05) & lt(abs(across + depth / 2), depth / 2)
    return inside


@pytest.mark.slow
@pytest.mark.parametrize("polarity", ["master", "substrate"])
def test_heightmap_carries_the_fiducials_and_verniers(tmp_path, polarity, cap):
    from PIL import Image

    from substrate import preset

    d = preset("1.0mm").replace(size_mm=(34.0, 32.0))
    fids = [f.to_dict() for f in place_fiducials(d)]
    p = 0.034  # no pixel centre on an outline's edge (they lie on a 50 um grid)
    path, meta = write_heightmap_png(d, tmp_path / "h.png", pixel_um=34, polarity=polarity)
    with Image.open(path) as im:
        lev = np.asarray(im).astype(np.float64)
        text = dict(im.text)
    z = float(text["substrate:height_at_level_0_mm"]) + lev * float(
        text["substrate:height_um_per_level"]) * 1e-3
    x = (np.arange(lev.shape[1]) + 0.5) * p
    y = 32.0 - (np.arange(lev.shape[0]) + 0.5) * p
    strict = _independent_marks(fids, x, y, 34.0, polarity == "master")
    closed = _independent_marks(fids, x, y, 34.0, polarity == "master", eps=1e-9)
    top, h = 2.0, d.fiducial_height_mm
    mark_z = top + h if polarity == "master" else top - h
    got = np.abs(z - mark_z) < 2 * cap.h_mm / 65535
    margin = np.ones(z.shape, bool)
    margin[117:-117, 117:-117] = False  # the 4 mm margin holds every mark and no cap
    # every pixel centre inside an outline is raised (recessed), none outside
    assert strict.sum() > 2_000 and (closed & ~strict).sum() == 0
    assert np.all(got[strict & margin]) and not np.any(got[margin & ~closed])
    assert np.all(np.abs(z[margin & ~closed] - top) < 1e-9)  # the rest of the margin is flat
    assert meta["fiducial_outlines"] == 4 + 6 * 41
