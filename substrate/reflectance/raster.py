"""The film at the printer's own resolution.

**Device grid.** At ``dpi`` a device pixel is ``p = 25.4 / dpi`` mm. Pixel ``(row, col)``
covers page ``x in [col p, (col + 1) p]`` and ``y in [H - (row + 1) p, H - row p]``: the grid
starts at the page's top-left corner, as a printer starts its raster, and has
``ceil(W / p) x ceil(H / p)`` pixels (the last column and row may run past the page by less
than a pixel). Every pixel is computed on its own from its index, so nothing accumulates
across the sheet: each dimple's square is found from the dimple's exact centre through the
artwork's page transform (toner mirror, printer factors, a master's frame), and each pixel
centre there goes back through the transform to part coordinates and to the film sample
under it.

A pixel on a dimple's sample square takes that sample's value (the cap's samples win where
two squares overlap off the caps). The land between the dimples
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

__all__ = ["DeviceGrid", "film_image", "film_bands", "artwork_dark", "layer_edges",
           "nearest_dimple", "BAND_ROWS", "DPI_RANGE"]

#: opaque land reaches this far beyond a rim (half the artwork's gap from the rims)
LAND_BAND_MM = FIELD_GAP_MM / 2
#: rows rendered at a time (memory: a band of 256 rows of an A4 sheet at 2400 dpi is 5 Mpx)
BAND_ROWS = 256
DPI_RANGE = (72, 4800)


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


def _rows_between(dev: DeviceGrid, t: PageTransform, y_lo: float, y_hi: float) -> np.ndarray:
    """Device rows whose centres lie at part y in [y_lo, y_hi]."""
    p, h = dev.pixel_mm, dev.page_mm[1]
    a, b = sorted((t.ay * y_lo + t.by, t.ay * y_hi + t.by))
    r0 = max(int(math.ceil((h - b) / p - 0.5)), 0)
    r1 = min(int(math.floor((h - a) / p - 0.5)), dev.rows - 1)
    return np.arange(r0, r1 + 1)


def _stamp(out: np.ndarray, dev: DeviceGrid, t: PageTransform, grid: SampleGrid,
           values: np.ndarray, idx: np.ndarray, xc: np.ndarray, yc: float, ext: float,
           rows: np.ndarray, band2: float, caps_only: bool) -> None:
    """Write the pixels of dimples ``idx`` (one lattice row at part y ``yc``) in ``rows``.

    Every column the row's squares and land bands can reach is taken at once: its part x,
    the row's dimple nearest to it (a pixel on a square is nearest to that square's dimple,
    the squares being narrower than the pitch) and its sample column; every device row its
    sample row. A pixel on the nearest dimple's square takes its sample (over the cap only,
    ``caps_only``); one off it within ``sqrt(band2)`` of that centre turns opaque land."""
    if not len(rows) or not len(idx):
        return
    p, n, s, half = dev.pixel_mm, grid.samples, grid.pixel_mm, grid.diameter_mm / 2
    ly = (dev.page_mm[1] - (rows + 0.5) * p - t.by) / t.ay - yc  # (R,)
    ri = np.floor((half - ly) / s).astype(np.int64)
    u = t.ax * xc + t.bx
    reach = ext * abs(t.ax)
    c0 = max(int(math.ceil((u.min() - reach) / p - 0.5)), 0)
    c1 = min(int(math.floor((u.max() + reach) / p - 0.5)) + 1, dev.cols)
    if c1 <= c0:
        return
    x = ((np.arange(c0, c1) + 0.5) * p - t.bx) / t.ax  # part x of each column (C,)
    order = np.argsort(xc, kind="stable")
    xs = xc[order]
    k = np.searchsorted(xs, x)
    lo, hi = np.clip(k - 1, 0, len(xs) - 1), np.clip(k, 0, len(xs) - 1)
    k = np.where(np.abs(xs[hi] - x) < np.abs(x - xs[lo]), hi, lo)
    lx = x - xs[k]
    ci = np.floor((lx + half) / s).astype(np.int64)
    dim = idx[order][k]
    row_in = (ri >= 0) & (ri < n)
    in_sq = row_in[:, None] & ((ci >= 0) & (ci < n))[None, :]  # (R, C)
    sample = np.clip(ri, 0, n - 1)[:, None] * n + np.clip(ci, 0, n - 1)[None, :]
    if caps_only:
        w = in_sq & grid.inside.ravel()[sample]
    else:
        w = in_sq
    vals = values.ravel().take(dim[None, :] * (n * n) + sample)
    contiguous = rows[-1] - rows[0] + 1 == len(rows)
    where = (slice(rows[0], rows[-1] + 1) if contiguous else rows, slice(c0, c1))
    blk = out[where]
    if not caps_only:
        land = ~in_sq & (((lx * lx)[None, :] + (ly * ly)[:, None]) <= band2)
        blk = np.where(land, np.uint8(0), blk)
    out[where] = np.where(w, vals, blk)


def film_image(design: Design, grid: SampleGrid, values: np.ndarray, t: PageTransform,
               dev: DeviceGrid) -> np.ndarray:
    """The film raster (rows, cols) uint8, 255 clear, 0 opaque (module doc).

    ``values`` (M, N * N) uint8 are the film samples of every dimple (255 clear). Each lattice
    row of dimples is stamped onto the pixels around it; where two rows' squares overlap
    (off the caps) the later row's land sample stays, and then the samples over every cap
    are written again, so each cap shows its own.
    """
    out = np.full((dev.rows, dev.cols), 255, np.uint8)
    c = design.lattice.centers
    half, rim = grid.diameter_mm / 2, design.cap.rim_radius_mm
    ext = half + LAND_BAND_MM
    band2 = (rim + LAND_BAND_MM) ** 2
    (cx0, cy0), (cx1, cy1) = c.min(axis=0), c.max(axis=0)
    box = _rows_between(dev, t, cy0, cy1)
    if len(box):
        u = sorted((t.ax * cx0 + t.bx, t.ax * cx1 + t.bx))
        c0 = max(int(math.ceil(u[0] / dev.pixel_mm - 0.5)), 0)
        c1 = min(int(math.floor(u[1] / dev.pixel_mm - 0.5)), dev.cols - 1)
        out[box[0]:box[-1] + 1, c0:c1 + 1] = 0
    ys, group = np.unique(np.round(c[:, 1], 9), return_inverse=True)
    order = np.argsort(group, kind="stable")
    bounds = np.searchsorted(group[order], np.arange(len(ys) + 1))
    gap = float(np.min(np.diff(ys))) if len(ys) > 1 else np.inf
    reach = gap - ext  # rows of a group nearer its centre than this no other group touches
    for caps_only in (False, True):
        for g, yc in enumerate(ys):
            idx = order[bounds[g]:bounds[g + 1]]
            rows = _rows_between(dev, t, yc - ext, yc + ext)
            if caps_only:
                ly = (dev.page_mm[1] - (rows + 0.5) * dev.pixel_mm - t.by) / t.ay - yc
                rows = rows[np.abs(ly) >= reach]
            _stamp(out, dev, t, grid, values, idx, c[idx, 0], float(yc), ext, rows, band2,
                   caps_only)
    return out


def film_bands(design: Design, grid: SampleGrid, values: np.ndarray, t: PageTransform,
               dev: DeviceGrid, band_rows: int = BAND_ROWS
               ) -> Iterator[tuple[int, np.ndarray]]:
    """:func:`film_image` band by band: ``(row0, uint8 (rows, cols))``."""
    img = film_image(design, grid, values, t, dev)
    for row0 in range(0, dev.rows, band_rows):
        yield row0, img[row0:row0 + band_rows].copy()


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


def _crossings(ylo: np.ndarray, yhi: np.ndarray, ys: np.ndarray, row0: int, dev: DeviceGrid
               ) -> tuple[np.ndarray, np.ndarray]:
    """(edge, row) pairs with ``ylo <= ys[row] < yhi``, in edge then row order: each edge's
    rows found from its y range on the uniform row grid (one row of slack each side), then
    the comparison made exactly."""
    p, h, nr = dev.pixel_mm, dev.page_mm[1], len(ys)
    i0 = np.clip(np.floor((h - yhi) / p - 0.5 - row0).astype(np.int64) - 1, 0, nr)
    i1 = np.clip(np.ceil((h - ylo) / p - 0.5 - row0).astype(np.int64) + 2, 0, nr)
    count = np.maximum(i1 - i0, 0)
    ei = np.repeat(np.arange(len(ylo)), count)
    ri = i0[ei] + np.arange(len(ei)) - np.repeat(np.cumsum(count) - count, count)
    ok = (ylo[ei] <= ys[ri]) & (ys[ri] < yhi[ei])
    return ei[ok], ri[ok]


def artwork_dark(art: Artwork, dev: DeviceGrid, row0: int, row1: int,
                 edges: list[np.ndarray] | None = None) -> np.ndarray:
    """Pixels (row1 - row0, cols) whose centre is inside the artwork (nonzero rule per layer).

    All rows of the band at once: every (edge, row centre) crossing, sorted by row and x,
    the winding number summed along each row, and each inside span from one crossing to the
    next filled through a difference array."""
    edges = layer_edges(art) if edges is None else edges
    p, cols, nr = dev.pixel_mm, dev.cols, row1 - row0
    dark = np.zeros((nr, cols), bool)
    _, ys = dev.centres(row0, row1)
    for e in edges:
        ylo, yhi = np.minimum(e[:, 1], e[:, 3]), np.maximum(e[:, 1], e[:, 3])
        sel = (yhi >= ys.min()) & (ylo <= ys.max())
        if not sel.any():
            continue
        e, ylo, yhi = e[sel], ylo[sel], yhi[sel]
        up = np.where(e[:, 3] > e[:, 1], 1, -1)
        ei, ri = _crossings(ylo, yhi, ys, row0, dev)
        if not len(ei):
            continue
        h = e[ei]
        xc = h[:, 0] + (ys[ri] - h[:, 1]) * (h[:, 2] - h[:, 0]) / (h[:, 3] - h[:, 1])
        order = np.lexsort((xc, ri))  # by row, then x; stable as the edges come
        xc, ri, wind = xc[order], ri[order], np.cumsum(up[ei][order])
        first = np.r_[True, ri[1:] != ri[:-1]]
        start = np.maximum.accumulate(np.where(first, np.arange(len(ri)), 0))
        wind = wind - (wind[start] - up[ei][order][start])  # the winding within each row
        span = (wind[:-1] != 0) & (ri[1:] == ri[:-1])
        j0 = np.clip(np.ceil(xc[:-1][span] / p - 0.5).astype(np.int64), 0, cols)
        j1 = np.clip(np.ceil(xc[1:][span] / p - 0.5).astype(np.int64), 0, cols)
        r, keep = ri[:-1][span], j1 > j0
        r, j0, j1 = r[keep], j0[keep], j1[keep]
        if not len(r):
            continue
        rows, r = np.unique(r, return_inverse=True)  # only the rows and columns spanned
        lo, width = int(j0.min()), int(j1.max() - j0.min()) + 1
        size = len(rows) * width
        diff = (np.bincount(r * width + j0 - lo, minlength=size)
                - np.bincount(r * width + j1 - lo, minlength=size))
        fill = np.cumsum(diff.reshape(len(rows), width), axis=1)[:, :-1] > 0
        dark[rows, lo:lo + width - 1] |= fill
    return dark
