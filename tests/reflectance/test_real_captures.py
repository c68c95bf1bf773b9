"""The readers on real captures from public repositories (``tests/data/rti-captures``: their
provenance and licences in the README there, each file committed with its licence).

- ``tablet1.ptm``: a real ``PTM_FORMAT_JPEG_LRGB`` file (prediction between planes and inverted
  references). Checked against what a photograph of a convex tablet must show (the rim facing
  the light is the bright one) and against the one unpredicted plane decoded here with PIL.
- The OpenLIME coin: one capture fitted twice by Relight (a PTM and a 9-term HSH, planes as
  JPEG images). No real ``.rti`` file with its content was found, so the HSH planes are
  written into the ``.rti`` container here (rows top-down, as Relight's ``legacy_rti.cpp``
  reads RTIBuilder's files) and what the reader makes of them is compared with the PTM fit
  of the same capture, evaluated here from Relight's own basis.
"""

import io
import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from substrate.reflectance import read_ptm, read_reflectance
from substrate.reflectance.rti import read_rti

#: where the captures are: tests/data/rti-captures, or the folder SUBSTRATE_RTI_CAPTURES names
DATA = Path(os.environ.get("SUBSTRATE_RTI_CAPTURES")
            or Path(__file__).parents[1] / "data" / "rti-captures")
TABLET = DATA / "ptm-viewer" / "tablet1.ptm"
COIN = DATA / "openlime-coin"
LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def tablet():
    return read_reflectance(TABLET)


def test_tablet_is_a_jpeg_lrgb_capture_read_whole(tablet):
    assert tablet.source["format"] == "PTM_FORMAT_JPEG_LRGB"
    assert (tablet.width, tablet.height) == (512, 512)
    c = tablet.coefficients
    assert np.isfinite(c).all()
    top = tablet.evaluate(0.0, 0.0)
    inside = top > 0.15
    # a light tablet on a dark cloth: about half the frame, the corners dark
    assert 0.3 < inside.mean() < 0.8
    assert max(top[:40, :40].mean(), top[-40:, -40:].mean()) < 0.25 * top[inside].mean()
    # the fitted functions are smooth where the object is, not wrapped bytes of a wrong
    # prediction: neighbouring pixels' constant terms differ by little
    jump = np.abs(np.diff(c[..., 5], axis=1))[inside[:, 1:]]
    assert np.median(jump) < 0.04


def _rim_strips(inside):
    rows = np.flatnonzero(inside.mean(axis=1) > 0.5)
    cols = np.flatnonzero(inside.mean(axis=0) > 0.5)
    r0, r1, c0, c1 = rows[0], rows[-1], cols[0], cols[-1]
    band = max(8, (c1 - c0) // 12)
    mid_r = slice(r0 + (r1 - r0) // 4, r1 - (r1 - r0) // 4)
    mid_c = slice(c0 + (c1 - c0) // 4, c1 - (c1 - c0) // 4)
    return {"left": (mid_r, slice(c0, c0 + band)), "right": (mid_r, slice(c1 - band, c1)),
            "top": (slice(r0, r0 + band), mid_c), "bottom": (slice(r1 - band, r1), mid_c)}


@pytest.mark.parametrize("light,bright,dark", [
    ((-0.7, 0.0), "left", "right"), ((0.7, 0.0), "right", "left"),
    ((0.0, 0.7), "top", "bottom"), ((0.0, -0.7), "bottom", "top")])
def test_tablet_rim_facing_the_light_is_the_bright_one(tablet, light, bright, dark):
    """Light towards +x (right) and +y (up, image axes of the PTM format) lights the rim of
    the tablet on that side: rows come out top-down and x, y the right way round."""
    strips = _rim_strips(tablet.evaluate(0.0, 0.0) > 0.15)
    img = tablet.evaluate(*light)
    assert img[strips[bright]].mean() > img[strips[dark]].mean() + 0.1


def test_tablet_unpredicted_plane_matches_its_jpeg_stream_decoded_here():
    """Plane 0 (a0, reference -1) is a plain grey JPEG stream: cut out by the size line and
    decoded with PIL, bottom row first, it is the reader's a0 in byte units."""
    raw = TABLET.read_bytes()
    lines = raw.split(b"\n", 14)  # version, format, width, height, scales, biases, quality,
    # transform, motion x, motion y, order, reference, sizes, side information, then the streams
    scale = float(lines[4].split()[0])
    bias = int(lines[5].split()[0])
    reference = [int(t) for t in lines[11].split()]
    sizes = [int(t) for t in lines[12].split()]
    assert reference[0] == -1
    start = len(b"\n".join(lines[:14])) + 1
    stream = raw[start:start + sizes[0]]
    assert stream[:2] == b"\xff\xd8"
    with Image.open(io.BytesIO(stream)) as im:
        plane = np.asarray(im.convert("L"), float)[::-1]
    ptm = read_ptm(TABLET)
    np.testing.assert_allclose(ptm.coefficients[:, :, 0, 0], (plane - bias) * scale)


def _relight(folder: Path, files: list[Path]) -> np.ndarray:
    """(planes, H, W, 3) coefficients ``(byte / 255 - bias) * scale`` of Relight's web layout."""
    info = json.loads((folder / "info.json").read_text())
    scale = np.asarray(info["materials"][0]["scale"]).reshape(-1, 3)
    bias = np.asarray(info["materials"][0]["bias"]).reshape(-1, 3)
    out = []
    for i, f in enumerate(files):
        with Image.open(f) as im:
            a = np.asarray(im.convert("RGB"), float) / 255.0
        out.append((a - bias[i]) * scale[i])
    return np.stack(out)


def _rti_file(path: Path, terms: np.ndarray) -> None:
    """An HSH ``.rti``: ``terms`` (T, H, W, 3) in [0, 1] units, one scale and bias per term
    (over the three colours), per pixel (rows top-down) per band per term one byte."""
    t, h, w, _ = terms.shape
    lo = terms.min(axis=(1, 2, 3))
    span = np.maximum(terms.max(axis=(1, 2, 3)) - lo, 1e-9)
    q = np.rint((terms - lo[:, None, None, None]) / span[:, None, None, None] * 255)
    body = np.clip(q, 0, 255).astype(np.uint8).transpose(1, 2, 3, 0)  # (H, W, band, term)
    head = f"#HSH1.2\n3\n{w} {h} 3\n{t} 2 1\n".encode()
    path.write_bytes(head + struct.pack(f"<{t}f", *span) + struct.pack(f"<{t}f", *lo)
                     + body.tobytes())


@pytest.fixture(scope="module")
def coin(tmp_path_factory):
    hsh = _relight(COIN / "hsh", [COIN / "hsh" / f"plane_{i}_files" / "0" / "0_0.jpg"
                                  for i in range(9)])
    path = tmp_path_factory.mktemp("coin") / "coin.rti"
    _rti_file(path, hsh)
    ptm = _relight(COIN / "ptm", [COIN / "ptm" / f"plane_{i}.jpg" for i in range(6)])
    return read_rti(path), ptm @ LUMA  # the grey of each coefficient plane


def _ptm_reference(grey: np.ndarray, x: float, y: float) -> np.ndarray:
    """Relight's PTM fit (grey planes) at light (x, y) (basis 1, x, y, x^2, x y, y^2),
    averaged 4 x 4 to the 256 px of the HSH level read."""
    b = np.array([1.0, x, y, x * x, x * y, y * y])
    g = np.clip(np.tensordot(b, grey, axes=1), 0, 1)
    n = g.shape[0] // 256
    return g.reshape(256, n, 256, n).mean(axis=(1, 3))


def _lights(polar_deg=40.0):
    s, c = math.sin(math.radians(polar_deg)), math.cos(math.radians(polar_deg))
    return [(s * math.cos(a), s * math.sin(a), c) for a in np.radians(np.arange(0, 360, 45))]


def test_coin_hsh_read_from_rti_agrees_with_the_ptm_fit_of_the_same_capture(coin):
    rmap, ptm = coin
    assert (rmap.width, rmap.height) == (256, 256)
    assert rmap.source["terms"] == 9
    for x, y, _ in _lights():
        ours, ref = rmap.evaluate(x, y), _ptm_reference(ptm, x, y)
        assert abs(ours.mean() - ref.mean()) < 0.03
        assert np.sqrt(np.mean((ours - ref) ** 2)) < 0.12


def test_coin_shading_turns_with_the_light_as_in_the_ptm_fit(coin):
    """What changes when the light swings to the opposite side (the relief's shading, the
    albedo cancelled) correlates with the PTM fit's; the same HSH read mirrored left to right
    does not, so the check tells the axes apart."""
    rmap, ptm = coin
    for x, y, _ in _lights():
        ref = _ptm_reference(ptm, x, y) - _ptm_reference(ptm, -x, -y)
        ours = rmap.evaluate(x, y) - rmap.evaluate(-x, -y)
        mirrored = rmap.evaluate(-x, y) - rmap.evaluate(x, -y)
        good = np.corrcoef(ours.ravel(), ref.ravel())[0, 1]
        bad = np.corrcoef(mirrored.ravel(), ref.ravel())[0, 1]
        assert good > 0.7, (x, y, good)
        if abs(x) > 0.1:  # mirroring x changes nothing for a light along y
            assert bad < good - 0.5, (x, y, good, bad)


@pytest.mark.slow
def test_no_flashes_on_the_real_tablet(gen):
    """The tablet's cast shadows (the signs and the seal's relief lit from low angles): in no
    frame is a dimple brighter than its own target by more than one film step; without the
    rule the compensation flashes in every frame (the check can fail on this capture; with
    the film rounded to the nearest step alone one frame came out just over one step)."""
    d = gen.small(size_mm=(30.0, 24.0))
    over = gen.flash_run(d, TABLET, True)[0]
    assert over.max() <= 1 / 255 + 1e-9, over * 255
    free = gen.flash_run(d, TABLET, False)[0]
    assert free.max() > 5 / 255 and (free > 1 / 255).sum() >= 6
