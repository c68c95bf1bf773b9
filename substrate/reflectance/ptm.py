"""Polynomial texture maps (PTM 1.2, the HP Labs format RTI tools write): reader and writer.

Layout implemented (uncompressed formats only)::

    PTM_1.2\\n
    PTM_FORMAT_LRGB\\n                 (or PTM_FORMAT_RGB, PTM_FORMAT_LUM)
    <width>\\n<height>\\n               (whitespace-separated tokens: one line also works)
    <scale0> ... <scale5>\\n           six floats
    <bias0> ... <bias5>\\n             six integers; the binary data starts after this newline
    <binary data>

Coefficient ``k`` of a pixel is ``(byte_k - bias_k) * scale_k``; the scales and biases are
shared by all pixels and colour channels. Pixels are stored row by row from the **bottom**
row of the image to the top, left to right in each row.

* ``PTM_FORMAT_LUM``: 6 coefficient bytes per pixel.
* ``PTM_FORMAT_LRGB``: 6 coefficient bytes per pixel for all pixels, then 3 bytes R, G, B per
  pixel for all pixels.
* ``PTM_FORMAT_RGB``: one block of 6 coefficient bytes per pixel for each colour channel, the
  red block first, then green, then blue.

The polynomial ``L(u, v) = a0 u^2 + a1 v^2 + a2 u v + a3 u + a4 v + a5`` is in byte units
(0..255 for the darkest to the brightest value). The grey reflectance this package prints is
``L / 255`` for LUM; ``(L / 255) * Y(R, G, B) / 255`` for LRGB; ``sum_c w_c L_c / 255`` for RGB,
with ``Y`` and ``w`` the Rec. 709 luma weights (0.2126, 0.7152, 0.0722).

The JPEG and JPEG-LS formats are read by :mod:`.ptm_jpeg`. ``PTM_FORMAT_PTM_LUT`` and
``PTM_FORMAT_PTM_C_LUT`` are refused in one line: HP's format document lists their names, but
no public text or reader of their byte layout was found (docs/film.md says what was searched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ReflectanceCorrupt
from ..io import atomic_write_bytes
from .function import LUMA, ReflectanceMap

__all__ = ["PTM_FORMATS", "Ptm", "decode_ptm", "write_ptm", "quantize", "MAGIC", "memory_need",
           "HEADER_MAX_BYTES", "finish_ptm", "COMPRESSED_READ"]

MAGIC = b"PTM_1.2"
#: format name -> (coefficient blocks, colour bytes per pixel)
PTM_FORMATS = {"PTM_FORMAT_LUM": (1, 0), "PTM_FORMAT_LRGB": (1, 3), "PTM_FORMAT_RGB": (3, 0)}
#: the compressed formats read (:mod:`.ptm_jpeg`) and the look-up-table ones refused (no public
#: description of their layout was found: docs/film.md)
COMPRESSED_READ = ("PTM_FORMAT_JPEG_LRGB", "PTM_FORMAT_JPEG_RGB", "PTM_FORMAT_JPEGLS_LRGB",
                   "PTM_FORMAT_JPEGLS_RGB")
_LUT = ("PTM_FORMAT_PTM_LUT", "PTM_FORMAT_PTM_C_LUT")
#: the header is short: refuse to search further for it (bytes, lines)
HEADER_MAX_BYTES = 4096
_HEADER_MAX_LINES = 16
#: largest image side and pixel count read
MAX_SIDE = 65536
MAX_PIXELS = 1 << 28
#: largest bias and coefficient (byte units) read: a real file's are bytes times a small scale
MAX_BIAS = 1 << 31
MAX_COEFFICIENT = 1e7
#: the largest PTM those bounds allow: header, six coefficient bytes per pixel and channel
MAX_FILE_BYTES = HEADER_MAX_BYTES + 18 * MAX_PIXELS


@dataclass(frozen=True, eq=False)
class Ptm:
    """A PTM file's content, decoded.

    ``coefficients`` is (H, W, C, 6) float64 in byte units (C = 3 for RGB, else 1), rows
    top-down; ``rgb`` is (H, W, 3) uint8 for LRGB, else None.
    """

    format: str
    coefficients: np.ndarray
    rgb: np.ndarray | None
    scale: tuple[float, ...]
    bias: tuple[int, ...]

    @property
    def height(self) -> int:
        return int(self.coefficients.shape[0])

    @property
    def width(self) -> int:
        return int(self.coefficients.shape[1])

    def grey(self) -> np.ndarray:
        """(H, W, 6) coefficients of the grey reflectance in [0, 1] units (module doc)."""
        c = self.coefficients / 255.0
        if c.shape[2] == 3:  # RGB: one function per channel
            return np.einsum("hwck,c->hwk", c, np.asarray(LUMA))
        if self.rgb is not None:  # LRGB: luminance times colour
            y = (self.rgb.astype(float) / 255.0) @ np.asarray(LUMA)
            return c[:, :, 0, :] * y[:, :, None]
        return c[:, :, 0, :]

    def reflectance(self, path: str | Path | None = None) -> ReflectanceMap:
        src = {"format": self.format, "width": self.width, "height": self.height}
        if path is not None:
            src["file"] = str(path)
        return ReflectanceMap(coefficients=self.grey(), source=src)


def _corrupt(path: str | Path, msg: str) -> ReflectanceCorrupt:
    return ReflectanceCorrupt(f"{path}: {msg}")


def _header_lines(raw: bytes, path) -> tuple[list[str], int]:
    """The two name lines and the tokens after them up to the 14th (width, height, six
    scales, six biases), and the offset where the binary data starts."""
    lines: list[str] = []
    tokens: list[str] = []
    pos = 0
    while len(lines) < 2 or len(tokens) < 14:
        end = raw.find(b"\n", pos, HEADER_MAX_BYTES)
        if end < 0 or len(lines) + 1 > _HEADER_MAX_LINES:
            have = f"{len(tokens)} of the 14 numbers" if len(lines) == 2 else "no format line"
            raise _corrupt(path, f"truncated header: {have} (width, height, 6 scales, 6 "
                                 "biases) before the binary data")
        try:
            text = raw[pos:end].decode("ascii").strip()
        except UnicodeDecodeError:
            raise _corrupt(path, f"header line {len(lines) + len(tokens) + 1} is not ASCII "
                                 "text; a PTM header is text lines") from None
        pos = end + 1
        if len(lines) < 2:
            lines.append(text)
        else:
            tokens += text.split()
    if len(tokens) > 14:
        raise _corrupt(path, f"header has {len(tokens)} numbers after the format line, must be "
                             "14 (width, height, 6 scales, 6 biases)")
    return lines + tokens, pos


def _parse_header(raw: bytes, path, jpeg: bool = False
                  ) -> tuple[str, int, int, tuple, tuple, int]:
    if not raw.startswith(b"PTM_"):
        raise _corrupt(path, "not a PTM file: the first line must be PTM_1.2")
    head, start = _header_lines(raw, path)
    version, fmt = head[0], head[1]
    if version != MAGIC.decode():
        raise _corrupt(path, f"PTM version {version!r} is not supported: the first line must be "
                             "PTM_1.2")
    readable = (*PTM_FORMATS, *COMPRESSED_READ)
    if fmt in _LUT:
        raise _corrupt(path, f"{fmt} is not read (look-up-table PTMs: no description of their "
                             f"layout was found); the formats read are {', '.join(readable)}")
    if fmt not in PTM_FORMATS and not (jpeg and fmt in COMPRESSED_READ):
        raise _corrupt(path, f"format {fmt!r} must be one of {', '.join(readable)}")
    try:
        w, h = int(head[2]), int(head[3])
    except ValueError:
        raise _corrupt(path, f"width {head[2]!r} and height {head[3]!r} must be whole "
                             "numbers") from None
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE and w * h <= MAX_PIXELS):
        raise _corrupt(path, f"size {w} x {h} must be 1..{MAX_SIDE} px a side and at most "
                             f"{MAX_PIXELS} pixels")
    try:
        scale = tuple(float(t) for t in head[4:10])
    except ValueError:
        raise _corrupt(path, f"scales {' '.join(head[4:10])!r} must be six numbers") from None
    if not all(math.isfinite(s) for s in scale):
        raise _corrupt(path, f"scales {' '.join(head[4:10])} must be finite")
    toks = head[10:16]
    try:
        bias = tuple(int(t) for t in toks if len(t) <= 12)
    except ValueError:
        bias = ()
    if len(bias) != 6 or any(abs(b) > MAX_BIAS for b in bias):
        shown = " ".join(t if len(t) <= 12 else t[:12] + "..." for t in toks)
        raise _corrupt(path, f"biases {shown!r} must be six whole numbers within "
                             f"+-{MAX_BIAS}")
    return fmt, w, h, scale, bias, start


def _bottom_up(a: np.ndarray, h: int, w: int, k: int) -> np.ndarray:
    """File order (bottom row first) -> (h, w, k), row 0 at the top."""
    return a.reshape(h, w, k)[::-1]


def decode_ptm(raw: bytes, path: str | Path = "<bytes>") -> Ptm:
    """Decode the bytes of a PTM file (module doc); raises :class:`ReflectanceCorrupt`."""
    fmt, w, h, scale, bias, start = _parse_header(raw, path)
    blocks, colour = PTM_FORMATS[fmt]
    n = w * h
    need = n * (6 * blocks + colour)
    have = len(raw) - start
    if have < need:
        raise _corrupt(path, f"truncated: {have} bytes of pixel data, {fmt} of {w} x {h} needs "
                             f"{need}")
    if have > need:
        raise _corrupt(path, f"{have - need} bytes after the pixel data ({fmt} of {w} x {h} "
                             f"holds {need}): not a PTM_1.2 file as written")
    data = np.frombuffer(raw, dtype=np.uint8, count=need, offset=start)
    coef = data[:n * 6 * blocks].reshape(blocks, n, 6)
    rgb = data[n * 6:].reshape(n, 3) if colour else None
    return finish_ptm(fmt, coef, rgb, w, h, scale, bias, path)


def finish_ptm(fmt: str, coef: np.ndarray, rgb: np.ndarray | None, w: int, h: int,
               scale: tuple, bias: tuple, path, name: str | None = None) -> Ptm:
    """Bytes in file order -> a :class:`Ptm`: ``coef`` (blocks, n, 6) and ``rgb`` (n, 3) uint8,
    coefficients ``(byte - bias) * scale`` (refused unless finite and bounded), rows turned
    top-down."""
    blocks = coef.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        k = (coef.astype(np.float64) - np.asarray(bias, float)) * np.asarray(scale, float)
    big = float(np.max(np.abs(k))) if k.size else 0.0
    if not math.isfinite(big) or big > MAX_COEFFICIENT:
        raise _corrupt(path, f"scales {' '.join(f'{v:g}' for v in scale)} and biases "
                             f"{' '.join(str(b) for b in bias)} give coefficients of {big:g} "
                             f"(byte units): they must be finite and within +-{MAX_COEFFICIENT:g}")
    coeffs = np.stack([_bottom_up(k[b], h, w, 6) for b in range(blocks)], axis=2)
    rgb = _bottom_up(rgb, h, w, 3).copy() if rgb is not None else None
    return Ptm(format=name or fmt, coefficients=np.ascontiguousarray(coeffs), rgb=rgb,
               scale=scale, bias=bias)


def memory_need(size: int, w: int, h: int, blocks: int) -> int:
    """Bytes a PTM of ``size`` bytes and ``w x h`` pixels takes to read and turn into grey
    coefficients: the file, the float coefficients and their copies, the grey ones."""
    return size + w * h * (blocks * 6 * 8 * 3 + 6 * 8 * 3)


def _scale_text(s: float) -> str:
    return f"{s:.9g}"


def quantize(coefficients: np.ndarray) -> tuple[np.ndarray, tuple[float, ...], tuple[int, ...]]:
    """Bytes, scales and biases for float coefficients (..., 6) in byte units.

    Each coefficient gets the scale that spreads its range over 254 steps and the bias that
    puts its minimum near byte 0; a byte is ``round(c / scale + bias)``. The scale is the
    value written to the header (9 significant digits), so a reader gets back exactly the
    numbers used here.
    """
    c = np.asarray(coefficients, float).reshape(-1, 6)
    if not np.isfinite(c).all():
        raise ValueError("PTM coefficients must be finite")
    lo, hi = c.min(axis=0), c.max(axis=0)
    scales, biases = [], []
    for k in range(6):
        span = hi[k] - lo[k]
        s = span / 254.0 if span > 0 else max(abs(lo[k]), 1.0) / 127.0
        s = float(_scale_text(s))
        scales.append(s)
        biases.append(int(round(-lo[k] / s)) if span > 0 else int(round(-lo[k] / s)) + 128)
    b = np.rint(c / np.asarray(scales) + np.asarray(biases))
    out = np.clip(b, 0, 255).astype(np.uint8).reshape(np.shape(coefficients))
    return out, tuple(scales), tuple(biases)


def encode_ptm(fmt: str, coefficients: np.ndarray, rgb: np.ndarray | None = None) -> bytes:
    """The bytes of a PTM file: ``coefficients`` (H, W, C, 6) float, byte units, rows top-down
    (C = 3 for RGB, 1 otherwise); ``rgb`` (H, W, 3) uint8 for LRGB."""
    if fmt not in PTM_FORMATS:
        raise ValueError(f"format {fmt!r} must be one of {', '.join(PTM_FORMATS)}")
    blocks, colour = PTM_FORMATS[fmt]
    c = np.asarray(coefficients, float)
    if c.ndim == 3:
        c = c[:, :, None, :]
    h, w = c.shape[:2]
    if c.shape != (h, w, blocks, 6):
        raise ValueError(f"{fmt} needs coefficients of shape (H, W, {blocks}, 6), not {c.shape}")
    if colour and (rgb is None or np.shape(rgb) != (h, w, 3)):
        raise ValueError(f"{fmt} needs rgb of shape ({h}, {w}, 3)")
    q, scale, bias = quantize(c)
    head = (f"PTM_1.2\n{fmt}\n{w}\n{h}\n" + " ".join(_scale_text(s) for s in scale) + "\n"
            + " ".join(str(b) for b in bias) + "\n").encode("ascii")
    body = [q[::-1, :, i, :].tobytes() for i in range(blocks)]  # bottom row first
    if colour:
        body.append(np.asarray(rgb, np.uint8)[::-1].tobytes())
    return head + b"".join(body)


def write_ptm(path: str | Path, fmt: str, coefficients: np.ndarray,
              rgb: np.ndarray | None = None) -> Path:
    """Write a PTM 1.2 file atomically (see :func:`encode_ptm`)."""
    return atomic_write_bytes(path, encode_ptm(fmt, coefficients, rgb))
