"""Writing the film: a PDF whose one image is the TIFF's raster at exact physical size on
the device pixel grid, and the TIFF at the device resolution.

**PDF** (written here, 1.4, no dates or ids, so the same film gives the same bytes): one
page on the device pixel grid. Its MediaBox is ``cols x rows`` device pixels (p = 25.4 / dpi
mm, ``cols = ceil(W / p)``), anchored at the plate's top-left corner: ``[0, H - rows p,
cols p, H]`` in points, so the page covers the plate and at most one pixel more to the right
and below, and page coordinates stay the plate's (``fiducials_csv`` needs no shift). A RIP at
the film's dpi makes a bitmap of exactly ``cols x rows`` pixels whose pixel (row, col) is
image pixel (row, col): the sizes are written a hair (< 1e-6 pt) under the exact value, so
no renderer rounds up to one pixel more and stretches. The image is the TIFF's raster, the
registration artwork included (drawn into it at the same pixel centres), filling that box:

- a halftone (1 bit) is an **image mask** (``/ImageMask true``, samples 0 painted black, 1
  left clear): renderers copy a stencil at one sample per device pixel as it is, while a
  1-bit grey *image* at 1:1 is resampled by some (poppler's Splash interpolates any image
  scaled less than 4 x, whatever ``/Interpolate`` says: 1.5 % grey pixels on the image's
  edges at 1200 dpi);
- a grayscale film (8 bits) is a DeviceGray image, 255 = clear, ``/Interpolate false``.

The artwork is not drawn again as vector paths over the image: a RIP paints every pixel a
path touches (the PDF's scan-conversion rule, poppler's without anti-aliasing) where the
TIFF fills the pixels whose centre is inside, so vector marks over the raster made a RIP's
bitmap differ from the TIFF along every edge of the artwork (1.7 % of the pixels at 600 dpi
on the 2.3 mm preset). The registration artwork as vectors is the mask PDF's
(``mask_pdf``).

**TIFF**: the same raster, 1-bit (CCITT group 4) or 8-bit grey (deflate), with the
resolution tags at the device dpi.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path

from ..io import atomic_open, atomic_path
from .raster import DeviceGrid

__all__ = ["write_film_pdf", "write_film_tiff", "PT_PER_MM", "device_box_pt"]

PT_PER_MM = 72 / 25.4
_ZLIB_LEVEL = 6


def _pdf_text(s: str) -> bytes:
    """A PDF text string: UTF-16BE with its byte-order mark, as hex."""
    return b"<FEFF" + s.encode("utf-16-be").hex().upper().encode("ascii") + b">"


def _pdf_bytes(objects: list[bytes], info: int) -> bytes:
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, 1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    out += b"".join(f"{o:010d} 00000 n \n".encode() for o in offsets)
    out += (f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R /Info {info} 0 R >>\n"
            f"startxref\n{xref}\n%%EOF\n").encode()
    return bytes(out)


def _stream(head: bytes, data: bytes) -> bytes:
    return head[:-2] + f" /Length {len(data)} >>\nstream\n".encode() + data + b"\nendstream"


def _pt_floor(v: float) -> str:
    """``v`` points written with 6 decimals, rounded down."""
    return f"{math.floor(v * 1e6) / 1e6:.6f}"


def device_box_pt(dev: DeviceGrid) -> tuple[str, str, str, str]:
    """The page and image box on the device grid (module doc): width, height, bottom and top
    in points, as written. Width and height are whole device pixels less < 1e-6 pt."""
    top = f"{dev.page_mm[1] * PT_PER_MM:.6f}"
    iw = _pt_floor(dev.cols * 72 / dev.dpi)
    ih = _pt_floor(dev.rows * 72 / dev.dpi)
    bottom = f"{float(top) - float(ih):.6f}"
    ih = f"{float(top) - float(bottom):.6f}"
    return iw, ih, bottom, top


def write_film_pdf(path: str | Path, dev: DeviceGrid, image: bytes, bits: int,
                   info: dict[str, str]) -> Path:
    """The film PDF (module doc). ``image``: the TIFF's raster, rows top-down, ``bits`` 1
    (packed, MSB first, rows padded to a byte, 1 = clear) or 8."""
    iw, ih, bottom, top = device_box_pt(dev)
    paint = "0 g " if bits == 1 else ""
    content = f"q\n{paint}{iw} 0 0 {ih} 0 {bottom} cm\n/Im0 Do\nQ\n".encode()
    kind = ("/ImageMask true" if bits == 1 else "/ColorSpace /DeviceGray")
    img_head = (f"<< /Type /XObject /Subtype /Image /Width {dev.cols} /Height {dev.rows} "
                f"{kind} /BitsPerComponent {bits} /Interpolate false "
                "/Filter /FlateDecode >>").encode()
    info_dict = b"<< " + b" ".join(f"/{k} ".encode() + _pdf_text(v)
                                   for k, v in info.items()) + b" >>"
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (f"<< /Type /Page /Parent 2 0 R /MediaBox [0 {bottom} {iw} {top}] "
         "/Resources << /XObject << /Im0 5 0 R >> >> /Contents 4 0 R >>").encode(),
        _stream(b"<< /Filter /FlateDecode >>", zlib.compress(content, _ZLIB_LEVEL)),
        _stream(img_head, zlib.compress(image, _ZLIB_LEVEL)),
        info_dict,
    ]
    with atomic_open(path) as fh:
        fh.write(_pdf_bytes(objects, info=6))
    return Path(path)


def write_film_tiff(path: str | Path, dev: DeviceGrid, image: bytes, bits: int,
                    description: str) -> Path:
    """The film TIFF (module doc): ``image`` as for :func:`write_film_pdf`."""
    from PIL import Image, TiffImagePlugin

    size = (dev.cols, dev.rows)
    im = Image.frombytes("1" if bits == 1 else "L", size, image)
    tags = TiffImagePlugin.ImageFileDirectory_v2()
    tags[270] = description  # ImageDescription
    with atomic_path(path) as tmp:
        im.save(tmp, format="TIFF", compression="group4" if bits == 1 else "tiff_adobe_deflate",
                dpi=(dev.dpi, dev.dpi), tiffinfo=tags)
    return Path(path)
