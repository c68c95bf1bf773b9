"""PTM 1.2 with compressed coefficient planes: JPEG (``PTM_FORMAT_JPEG_LRGB``,
``PTM_FORMAT_JPEG_RGB``), as HP's PTM tools, RTIViewer and Relight write them, and JPEG-LS
(``PTM_FORMAT_JPEGLS_LRGB``, ``PTM_FORMAT_JPEGLS_RGB``), HP's lossless and near-lossless coding.

After the six header lines of every PTM (version, format, width, height, scales, biases)
come seven more lines, then the planes::

    <compression parameter>        JPEG: the quality; JPEG-LS: the NEAR bound (informative)
    <transform x P>                0, or 1: predict from the inverted reference (255 - ref)
    <motion x x P> <motion y x P>  motion compensation: must be 0 here (refused otherwise)
    <order x P>                    order[p] = the step at which plane p is decoded
    <reference x P>                the plane p is predicted from (-1: none)
    <size x P>                     bytes of plane p's stream
    <side info x P>                bytes of plane p's corrections after its stream
    then for p = 0 .. P-1: the stream of plane p, then its side information

``P`` = 9 for LRGB (a0..a5, then R, G, B) and 18 for RGB (coefficient ``k`` of channel
``c`` is plane ``3 k + c``, Relight's layout). Each stream is an 8-bit grey image of
``width x height`` pixels, its rows in the file's pixel order (bottom row of the image
first, as the uncompressed formats): a JPEG stream (read with Pillow) for ``JPEG_*``, a JPEG-LS
stream (ITU-T T.87, read with CharLS through the optional ``imagecodecs`` package) for
``JPEGLS_*``. A predicted plane is ``(decoded - 128 + reference) mod 256``; side information
is 5-byte records, a big-endian pixel index (file order) and the byte that replaces the value
there. Coefficients are then ``(byte - bias) * scale`` as for the uncompressed formats
(:mod:`.ptm`). The look-up-table formats are refused in one line (:mod:`.ptm`).

Sources of the layout: the JPEG formats as RTIViewer's and Relight's readers read them
(docs/film.md). That the JPEG-LS formats carry the same seven lines and the same planes,
each plane a JPEG-LS stream instead, is how the two public readers that parse their header
read them: ``thefranke/ptmconvert`` ``src/taf_ptm.h`` (commit
af7d0585fa40f22e887ddb88e764bc1b05111fdd, ``is_compressed`` and ``get_epp``: JPEG and
JPEG-LS alike, 9 planes for LRGB, 18 for RGB) and REMOTION's
Cinema 4D PTM shader (``PTMshader``, 2004: one header path for ``JPEG_*`` and ``JPEGLS_*``); the
coding is HP Labs' (Motta and Weinberger, "Compression of Polynomial Texture Maps",
HPL-2000-143: lossless, near-lossless and lossy coding of PTMs with JPEG and JPEG-LS). Neither
reader decodes the JPEG-LS planes, and no JPEG-LS PTM file is public.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..errors import ReflectanceCorrupt, ReflectanceError
from .budget import check_memory
from .ptm import Ptm, _corrupt, _parse_header, finish_ptm, memory_need

__all__ = ["JPEG_FORMATS", "decode_jpeg_ptm"]

#: format -> number of planes
JPEG_FORMATS = {"PTM_FORMAT_JPEG_LRGB": 9, "PTM_FORMAT_JPEG_RGB": 18,
                "PTM_FORMAT_JPEGLS_LRGB": 9, "PTM_FORMAT_JPEGLS_RGB": 18}
_MAX_QUALITY_DIGITS = 4
#: JPEG-LS markers: start of image, start of frame (SOF55), start of scan, end of image
_SOI, _SOF55, _SOS, _EOI = 0xD8, 0xF7, 0xDA, 0xD9


def _int_line(raw: bytes, pos: int, count: int, name: str, path) -> tuple[list[int], int]:
    end = raw.find(b"\n", pos, pos + 4096)
    if end < 0:
        raise _corrupt(path, f"truncated compression header: no {name} line")
    toks = raw[pos:end].split()
    try:
        vals = [int(t) for t in toks if len(t) <= 10]
    except ValueError:
        vals = []
    if len(vals) != count or len(toks) != count:
        raise _corrupt(path, f"compression header line {name!r} must hold {count} whole "
                             f"numbers, not {raw[pos:end][:80]!r}")
    return vals, end + 1


def _jpegls_frame(stream: bytes) -> tuple[int, int, int, int] | None:
    """(bits per sample, width, height, components) from a JPEG-LS stream's SOF55 segment
    (ITU-T T.87 C.2.2), read before decoding; None when the stream has none before its scan."""
    if stream[:2] != bytes((0xFF, _SOI)):
        return None
    pos = 2
    while pos + 4 <= len(stream) and stream[pos] == 0xFF:
        marker, length = stream[pos + 1], int.from_bytes(stream[pos + 2:pos + 4], "big")
        if marker == _SOF55 and length >= 8 and pos + 10 <= len(stream):
            f = stream[pos + 4:pos + 10]
            return f[0], int.from_bytes(f[3:5], "big"), int.from_bytes(f[1:3], "big"), f[5]
        if marker == _SOS or length < 2:
            return None
        pos += 2 + length
    return None


def _jpegls_plane(stream: bytes, w: int, h: int, p: int, path, fmt: str) -> np.ndarray:
    try:
        import imagecodecs
    except ImportError:
        raise ReflectanceError(f"{path}: {fmt} needs the imagecodecs package (its JPEG-LS "
                               "decoder): pip install imagecodecs, or the package's [film] "
                               "extra") from None
    frame = _jpegls_frame(stream)
    if frame != (8, w, h, 1):
        got = ("no JPEG-LS frame header" if frame is None else
               f"a {frame[1]} x {frame[2]} px JPEG-LS of {frame[3]} component(s), "
               f"{frame[0]} bits")
        raise _corrupt(path, f"plane {p} is {got}, must be an 8-bit grey JPEG-LS of {w} x {h}")
    if stream[-2:] != bytes((0xFF, _EOI)):  # CharLS can take 20 s over a cut stream
        raise _corrupt(path, f"plane {p}: its JPEG-LS stream does not end with the end-of-image "
                             "marker (FF D9): truncated")
    try:
        a = np.asarray(imagecodecs.jpegls_decode(stream))
    except (RuntimeError, ValueError, MemoryError) as e:
        raise _corrupt(path, f"plane {p}: not a readable JPEG-LS stream ({type(e).__name__})"
                       ) from None
    if a.shape != (h, w) or a.dtype != np.uint8:
        raise _corrupt(path, f"plane {p} decodes to {a.dtype} {a.shape}, must be uint8 "
                             f"({h}, {w})")
    return a.reshape(-1)


def _plane(stream: bytes, w: int, h: int, p: int, path, fmt: str) -> np.ndarray:
    if fmt.startswith("PTM_FORMAT_JPEGLS"):
        return _jpegls_plane(stream, w, h, p, path, fmt)
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(stream)) as im:
            if im.format != "JPEG" or im.size != (w, h):
                raise _corrupt(path, f"plane {p} is a {im.format} of {im.size[0]} x "
                                     f"{im.size[1]} px, must be a JPEG of {w} x {h}")
            im.draft("L", (w, h))
            a = np.asarray(im.convert("L"), dtype=np.uint8)
    except ReflectanceCorrupt:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as e:
        raise _corrupt(path, f"plane {p}: not a readable JPEG stream ({type(e).__name__})"
                       ) from None
    return a.reshape(-1)


def decode_jpeg_ptm(raw: bytes, path: str | Path = "<bytes>", allow_large: bool = False) -> Ptm:
    """Decode a JPEG- or JPEG-LS-compressed PTM (module doc); raises :class:`ReflectanceCorrupt`
    (:class:`ReflectanceError` for JPEG-LS without the imagecodecs package)."""
    fmt, w, h, scale, bias, pos = _parse_header(raw, path, jpeg=True)
    count = JPEG_FORMATS[fmt]
    check_memory(path, memory_need(len(raw), w, h, 3 if count == 18 else 1) + count * w * h,
                 f"a {w} x {h} px {fmt}", allow_large)
    end = raw.find(b"\n", pos, pos + 64)
    q = raw[pos:end].strip() if end >= 0 else b""
    if not (q.isdigit() and len(q) <= _MAX_QUALITY_DIGITS):
        raise _corrupt(path, f"{fmt} header: the quality line must be a whole number, not "
                             f"{raw[pos:end if end >= 0 else pos + 40][:40]!r}")
    pos = end + 1
    lines = {}
    for name in ("transform", "motion x", "motion y", "order", "reference", "size",
                 "side info"):
        lines[name], pos = _int_line(raw, pos, count, name, path)
    if any(lines["motion x"]) or any(lines["motion y"]):
        raise _corrupt(path, "motion-compensated planes (non-zero motion vectors) are not read")
    order, ref, tf = lines["order"], lines["reference"], lines["transform"]
    if sorted(order) != list(range(count)):
        raise _corrupt(path, f"plane order {order} must be a permutation of 0..{count - 1}")
    for p in range(count):
        if tf[p] not in (0, 1) or not -1 <= ref[p] < count or (
                ref[p] >= 0 and order[ref[p]] >= order[p]):
            raise _corrupt(path, f"plane {p}: transform {tf[p]} must be 0 or 1 and reference "
                                 f"{ref[p]} -1 or a plane decoded before it")
    sizes, side = lines["size"], lines["side info"]
    if any(s < 0 for s in sizes + side) or pos + sum(sizes) + sum(side) != len(raw):
        raise _corrupt(path, f"the planes' sizes add up to {sum(sizes) + sum(side)} bytes, the "
                             f"file holds {len(raw) - pos} after the header")
    starts = np.cumsum([pos] + [a + b for a, b in zip(sizes, side, strict=True)])[:-1]
    planes: list[np.ndarray | None] = [None] * count
    n = w * h
    for p in sorted(range(count), key=lambda k: order[k]):
        s0 = int(starts[p])
        a = _plane(raw[s0:s0 + sizes[p]], w, h, p, path, fmt).astype(np.int32)
        if ref[p] >= 0:
            r = planes[ref[p]].astype(np.int32)
            a = (a - 128 + (255 - r if tf[p] else r)) % 256
        info = np.frombuffer(raw, np.uint8, side[p], s0 + sizes[p])
        if side[p] % 5:
            raise _corrupt(path, f"plane {p}: side information of {side[p]} bytes is not "
                                 "5-byte records")
        rec = info.reshape(-1, 5).astype(np.int64)
        idx = (rec[:, 0] << 24) | (rec[:, 1] << 16) | (rec[:, 2] << 8) | rec[:, 3]
        if len(idx) and int(idx.max()) >= n:
            raise _corrupt(path, f"plane {p}: a correction names pixel {int(idx.max())}, the "
                                 f"image has {n}")
        a[idx] = rec[:, 4]
        planes[p] = a.astype(np.uint8)
    stack = np.stack(planes)  # (P, n) file order
    if count == 9:
        coef = stack[:6].T.reshape(1, n, 6)
        colour = stack[6:].T.reshape(n, 3)
        return finish_ptm("PTM_FORMAT_LRGB", coef, colour, w, h, scale, bias, path,
                          name=fmt)
    coef = stack.reshape(6, 3, n).transpose(1, 2, 0)  # (channel, pixel, k)
    return finish_ptm("PTM_FORMAT_RGB", coef, None, w, h, scale, bias, path, name=fmt)
