"""The film at the printer's own resolution.

**Device grid.** At ``dpi`` a device pixel is ``p = 25.4 / dpi`` mm. Pixel ``(row, col)``
covers page ``x in [col p, (col + 1) p]`` and ``y in [H - (row + 1) p, H - row p]``: the grid
starts at the page's top-left corner, as a printer starts its raster, and has
``ceil(W / p) x ceil(H / p)`` pixels (the last column and row may run past the page by less
than a pixel). Every pixel is computed on its own from its centre, so nothing accumulates
across the sheet: the centre goes through the artwork's page transform backwards (toner
mirror, printer factors, a master's frame) to part coordinates, to the nearest dimple
(hexagonal rounding on the lattice) and to the film sample under it.

A pixel on a dimple's sample square takes that sample's value. The land between the dimples
is opaque (its flat mirror would flash when the light stands behind the viewer) within the
box of the dimple centres and within ``LAND_BAND_MM`` of every rim; everything else is clear,
so the registration artwork's windows, which keep ``FIELD_GAP_MM`` from every rim, stay
open. The artwork's regions (marks' frames, verniers, scale bars, text) are dark:
:func:`artwork_dark` fills them at the same pixel centres with the nonzero rule, as the PDF
does.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from registration.artwork import Artwork, PageTransform
from registration.fiducials import FIELD_GAP_MM

from ..errors import ReflectanceError
from ..model.design import Design
from .sampling import SampleGrid

__all__ = ["DeviceGrid", "film_bands", "artwork_dark", "layer_edges", "nearest_dimple",
           "BAND_ROWS", "DPI_RANGE"]

#: opaque land reaches this far beyond a rim (half the artwork's gap from the rims)
LAND_BAND_MM = FIELD_GAP_MM / 2
#: rows rendered at a time (memory: a band of 256 rows of an A4 sheet at 2400 dpi is 5 Mpx)
BAND_ROWS = 256
DPI_RANGE = (72, 9600)


@dataclass(frozen=True)
class DeviceGrid:
    """The printer's pixel grid over the page (module doc)."""

    dpi: int
    page_mm: tuple[float, float]

    def __post_init__(self) -> None:
        lo, hi = DPI_RANGE
        if isinstance(self.dpi, bool) or not isinstance(self.dpi, (int, np.integer)) or not (
                lo <= self.dpi <= hi):
            raise ReflectanceError(f"dpi={self.dpi!r} must be a whole number in {lo}..{hi}")

    @property
    def pixel_mm(self) -> float:
        return 25.4 / self.dpi

    @property
    def cols(self) -> int:
        return int(math.ceil(self.page_mm[0] / self.pixel_mm - 1e-9))

    @property
    def rows(self) -> int:
        return int(math.ceil(self.page_mm[1] / self.pixel_mm - 1e-9))

    def centres(self, row0: int, row1: int) -> tuple[np.ndarray, np.ndarray]:
        """Page x of every column's centre and page y of rows ``row0 .. row1 - 1`` (mm)."""
        p = self.pixel_mm
        x = (np.arange(self.cols) + 0.5) * p
        y = self.page_mm[1] - (np.arange(row0, row1) + 0.5) * p
        return x, y

    def pixel_of(self, page_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the pixels under page positions (may fall outside the grid)."""
        p = self.pixel_mm
        xy = np.asarray(page_xy, float)
        col = np.floor(xy[..., 0] / p).astype(np.int64)
        row = np.floor((self.page_mm[1] - xy[..., 1]) / p).astype(np.int64)
        return row, col


def nearest_dimple(design: Design, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Index of the nearest dimple of each part position (-1 beyond the lattice)."""
    lat = design.lattice
    inv = np.linalg.inv(lat.basis)
    dx, dy = x - lat.origin[0], y - lat.origin[1]
    fx = dx * inv[0, 0] + dy * inv[1, 0]
    fz = dx * inv[0, 1] + dy * inv[1, 1]
    fy = -fx - fz
    rx, ry, rz = np.round(fx), np.round(fy), np.round(fz)
    ex, ey, ez = np.abs(rx - fx), np.abs(ry - fy), np.abs(rz - fz)
    fix_x = (ex > ey) & (ex > ez)
    fix_z = ~fix_x & (ez >= ey)
    rx = np.where(fix_x, -ry - rz, rx)
    rz = np.where(fix_z, -rx - ry, rz)
    axial = np.stack([rx, rz], axis=-1).astype(np.int64)
    return lat.index_of(axial)


def film_bands(design: Design, grid: SampleGrid, values: np.ndarray, t: PageTransform,
               dev: DeviceGrid, band_rows: int = BAND_ROWS
               ) -> Iterator[tuple[int, np.ndarray]]:
    """The film raster band by band: ``(row0, uint8 (rows, cols))``, 255 clear, 0 opaque.

    ``values`` (M, N * N) uint8 are the film samples of every dimple (255 clear).
    """
    centres = design.lattice.centers
    (cx0, cy0), (cx1, cy1) = centres.min(axis=0), centres.max(axis=0)
    band = (design.cap.rim_radius_mm + LAND_BAND_MM) ** 2
    half = grid.diameter_mm / 2
    n, p = grid.samples, grid.pixel_mm
    for row0 in range(0, dev.rows, band_rows):
        row1 = min(row0 + band_rows, dev.rows)
        px, py = dev.centres(row0, row1)
        x = ((px - t.bx) / t.ax)[None, :]
        y = ((py - t.by) / t.ay)[:, None]
        x, y = np.broadcast_arrays(x, y)
        m = nearest_dimple(design, x, y)
        mm = np.maximum(m, 0)
        lx = x - centres[mm, 0]
        ly = y - centres[mm, 1]
        col = np.floor((lx + half) / p).astype(np.int64)
        row = np.floor((half - ly) / p).astype(np.int64)
        ok = (m >= 0) & (col >= 0) & (col < n) & (row >= 0) & (row < n)
        land = (m >= 0) & (((x >= cx0) & (x <= cx1) & (y >= cy0) & (y <= cy1))
                           | (lx * lx + ly * ly <= band))
        out = np.where(land, 0, 255).astype(np.uint8)
        out[ok] = values[mm[ok], row[ok] * n + col[ok]]
        yield row0, out


def layer_edges(art: Artwork) -> list[np.ndarray]:
    """Per layer the directed edges of all its loops, (E, 4): x0, y0, x1, y1 (page mm)."""
    out = []
    for lay in art.layers:
        if lay.dots is not None or lay.rings is not None:
            raise ReflectanceError("mask-lattice must be none with a reflectance film: the "
                                   "lattice layer would cover the image")
        loops = [lp for pc in lay.pieces for lp in pc.loops()]
        if not loops:
            continue
        e = np.concatenate([np.c_[lp, np.roll(lp, -1, axis=0)] for lp in loops])
        out.append(e[e[:, 1] != e[:, 3]])  # horizontal edges cross no row centre
    return out


def artwork_dark(art: Artwork, dev: DeviceGrid, row0: int, row1: int,
                 edges: list[np.ndarray] | None = None) -> np.ndarray:
    """Pixels (row1 - row0, cols) whose centre is inside the artwork (nonzero rule per layer)."""
    edges = layer_edges(art) if edges is None else edges
    p = dev.pixel_mm
    dark = np.zeros((row1 - row0, dev.cols), bool)
    _, ys = dev.centres(row0, row1)
    for e in edges:
        ylo, yhi = np.minimum(e[:, 1], e[:, 3]), np.maximum(e[:, 1], e[:, 3])
        sel = (yhi >= ys.min()) & (ylo <= ys.max())
        if not sel.any():
            continue
        e = e[sel]
        ylo, yhi = ylo[sel], yhi[sel]
        up = np.where(e[:, 3] > e[:, 1], 1, -1)
        for i, yc in enumerate(ys):
            hit = (ylo <= yc) & (yc < yhi)
            if not hit.any():
                continue
            h = e[hit]
            xc = h[:, 0] + (yc - h[:, 1]) * (h[:, 2] - h[:, 0]) / (h[:, 3] - h[:, 1])
            order = np.argsort(xc, kind="stable")
            xc, wind = xc[order], np.cumsum(up[hit][order])
            inside = wind[:-1] != 0
            a = np.ceil(xc[:-1][inside] / p - 0.5).astype(np.int64)
            b = np.ceil(xc[1:][inside] / p - 0.5).astype(np.int64)
            for j0, j1 in zip(np.clip(a, 0, dev.cols), np.clip(b, 0, dev.cols), strict=True):
                dark[i, j0:j1] = True
    return dark
