"""The echo figures through the printer's raster.

The discrete model (:mod:`.halftone`) scores a film at sample resolution: direction ``d``
shows ``t_d t_entry(d)``. What prints is the device raster, where every point takes the
sample under its pixel's centre: at 1200 dpi a 21 um pixel against a 31 um sample (1.0 mm
dimples, 32 samples), so samples merge and shift by up to half a pixel. Here each cap
sample's direction is looked up where its light really leaves (straight above the sample's
centre) and enters (the exact entry point of its primary direction) the ink plane, in the
raster as the printer makes it from a film's samples, and scored against the same ideal as
the discrete model (the first-stage halftone for binary films, the reflectance for grey
ones): ``raster_rms_before`` (the first-stage film), ``raster_rms_after`` (the film), over an
evenly spread subset of at most ``LIMIT`` dimples on the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from registration.artwork import PageTransform

from ..model.design import Design
from ..optics import Film, echo_map
from .raster import DeviceGrid, nearest_dimple
from .sampling import SampleGrid, ink_offset, targets

__all__ = ["LIMIT", "PrintedSamples", "echo_through_raster"]

LIMIT = 3000


@dataclass(frozen=True, eq=False)
class PrintedSamples:
    """A film's samples as the device raster shows them (artwork and land aside): a part
    position takes the sample under the centre of its device pixel."""

    design: Design
    grid: SampleGrid
    values: np.ndarray  # (M, N * N) uint8
    transform: PageTransform
    dev: DeviceGrid

    def samples_at(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dimple, sample) under the device pixel of each part position, -1 where none."""
        t, p = self.transform, self.dev.pixel_mm
        row, col = self.dev.pixel_of(t.points(xy))
        u, v = (col + 0.5) * p, self.dev.page_mm[1] - (row + 0.5) * p
        x, y = (u - t.bx) / t.ax, (v - t.by) / t.ay
        m = nearest_dimple(self.design, x, y)
        c = self.design.lattice.centers[np.maximum(m, 0)]
        j = self.grid.index_at(x - c[..., 0], y - c[..., 1])
        ok = (m >= 0) & (j >= 0)
        return np.where(ok, m, -1), np.where(ok, j, -1)

    def values_at(self, where: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Transmittance at positions found by :meth:`samples_at` (clear where none)."""
        m, j = where
        ok = m >= 0
        return np.where(ok, self.values[np.maximum(m, 0), np.maximum(j, 0)] / 255.0, 1.0)

    def at_part(self, xy: np.ndarray) -> np.ndarray:
        return self.values_at(self.samples_at(xy))


def echo_through_raster(design: Design, grid: SampleGrid, first: np.ndarray,
                        values: np.ndarray, coefficients: np.ndarray, coverage: np.ndarray,
                        binary: bool, transform: PageTransform, dev: DeviceGrid,
                        film: Film) -> dict:
    """``raster_rms_before`` and ``raster_rms_after`` (module doc), and the dimples scored."""
    on = np.flatnonzero(coverage > 0.999)
    idx = on if len(on) <= LIMIT else on[np.linspace(0, len(on) - 1, LIMIT).astype(np.int64)]
    cap = np.flatnonzero(grid.inside.ravel())
    e = echo_map(design, grid.local_xy_mm[..., 0], grid.local_xy_mm[..., 1], film)
    s1 = e.primary_point_mm.reshape(-1, 3)[cap]
    d1 = e.primary.reshape(-1, 3)[cap]
    leave = grid.local_xy_mm.reshape(-1, 2)[cap]
    enter = s1[:, :2] + ink_offset(s1, d1, film)
    c = design.lattice.centers[idx][:, None, :]
    if binary:
        ideal = first[idx][:, cap] >= 128
    else:
        ideal = targets(coefficients[idx], d1)
    out = {"raster_dimples": int(len(idx))}
    look = PrintedSamples(design, grid, first, transform, dev)
    where = look.samples_at(c + leave[None]), look.samples_at(c + enter[None])  # both films'
    for name, vals in (("raster_rms_before", first), ("raster_rms_after", values)):
        look = PrintedSamples(design, grid, vals, transform, dev)
        obs = look.values_at(where[0]) * look.values_at(where[1])
        if binary:
            obs = obs >= 0.5
        err = obs.astype(float) - ideal.astype(float)
        out[name] = float(np.sqrt(np.mean(err * err))) if err.size else float("nan")
    return out
