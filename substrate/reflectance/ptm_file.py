"""Reading a PTM 1.2 file of any format read here: the uncompressed ones (:mod:`.ptm`) and
the JPEG- and JPEG-LS-compressed ones (:mod:`.ptm_jpeg`), after a memory estimate from the
header."""

from __future__ import annotations

from pathlib import Path

from ..errors import ReflectanceCorrupt
from ..io import read_input
from .budget import check_memory
from .ptm import (
    HEADER_MAX_BYTES,
    MAX_FILE_BYTES,
    PTM_FORMATS,
    Ptm,
    _parse_header,
    decode_ptm,
    memory_need,
)
from .ptm_jpeg import JPEG_FORMATS, decode_jpeg_ptm

__all__ = ["read_ptm"]


def read_ptm(path: str | Path, allow_large: bool = False) -> Ptm:
    """Read a PTM 1.2 file (LUM, LRGB, RGB, JPEG_LRGB, JPEG_RGB, JPEGLS_LRGB, JPEGLS_RGB); see
    :mod:`.ptm` and :mod:`.ptm_jpeg` for the layouts. The memory it needs is estimated from its
    header and refused above the budget (:mod:`.budget`)."""
    head, size = read_input(path, limit=MAX_FILE_BYTES, what="PTM file",
                            error=ReflectanceCorrupt, head=HEADER_MAX_BYTES)
    fmt = _format_line(head)
    if fmt in JPEG_FORMATS:
        raw, _ = read_input(path, limit=MAX_FILE_BYTES, what="PTM file",
                            error=ReflectanceCorrupt)
        return decode_jpeg_ptm(raw, path, allow_large=allow_large)
    _, w, h, _, _, _ = _parse_header(head, path)
    check_memory(path, memory_need(size, w, h, PTM_FORMATS[fmt][0]), f"a {w} x {h} px PTM",
                 allow_large)
    raw, _ = read_input(path, limit=MAX_FILE_BYTES, what="PTM file", error=ReflectanceCorrupt)
    return decode_ptm(raw, path)


def _format_line(head: bytes) -> str:
    """The second line of a PTM header (the format name), or '' when there is none."""
    lines = head.split(b"\n", 2)
    return lines[1].strip().decode("ascii", "replace") if len(lines) > 1 else ""
