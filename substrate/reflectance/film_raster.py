"""The film raster in memory: what the PDF's image and the TIFF hold, and lookups into it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from registration.artwork import Artwork, PageTransform

from ..model.design import Design
from .compose import FilmSamples
from .raster import DeviceGrid, artwork_dark, film_bands, layer_edges

__all__ = ["FilmRaster", "render_film"]


@dataclass(frozen=True, eq=False)
class FilmRaster:
    """A film at device resolution: ``bits`` 1 (rows packed MSB first, 1 = clear) or 8
    (0 opaque .. 255 clear); ``transform`` maps part to page coordinates."""

    dev: DeviceGrid
    transform: PageTransform
    bits: int
    data: np.ndarray

    def at_page(self, page_xy: np.ndarray) -> np.ndarray:
        """Transmittance in [0, 1] of the pixels under page positions (clear off the sheet)."""
        row, col = self.dev.pixel_of(page_xy)
        ok = (row >= 0) & (row < self.dev.rows) & (col >= 0) & (col < self.dev.cols)
        r, c = np.where(ok, row, 0), np.where(ok, col, 0)
        if self.bits == 1:
            v = ((self.data[r, c >> 3] >> (7 - (c & 7))) & 1).astype(np.float64)
        else:
            v = self.data[r, c].astype(np.float64) / 255.0
        return np.where(ok, v, 1.0)

    def at_part(self, xy: np.ndarray) -> np.ndarray:
        """Transmittance at part positions (mm)."""
        return self.at_page(self.transform.points(xy))

    def tobytes(self) -> bytes:
        return self.data.tobytes()


def render_film(design: Design, fs: FilmSamples, art: Artwork | None, t: PageTransform,
                dev: DeviceGrid) -> tuple[FilmRaster, FilmRaster]:
    """The film without the artwork (the PDF's image) and with it (the TIFF; what prints)."""
    bits = fs.bits
    width = (dev.cols + 7) // 8 if bits == 1 else dev.cols
    plain = np.empty((dev.rows, width), np.uint8)
    full = np.empty((dev.rows, width), np.uint8)
    edges = layer_edges(art) if art is not None else []
    for row0, band in film_bands(design, fs.grid, fs.values, t, dev):
        row1 = row0 + len(band)
        dark = artwork_dark(art, dev, row0, row1, edges) if edges else None
        if bits == 1:
            clear = band >= 128
            plain[row0:row1] = np.packbits(clear, axis=1)
            if dark is not None:
                clear &= ~dark
            full[row0:row1] = np.packbits(clear, axis=1)
        else:
            plain[row0:row1] = band
            if dark is not None:
                band[dark] = 0
            full[row0:row1] = band
    return FilmRaster(dev, t, bits, plain), FilmRaster(dev, t, bits, full)
