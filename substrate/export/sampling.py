"""Regular sampling grids of the surface, shared by the height map, the sag tables and the
close-up preview.

Every height these grids sample comes from :func:`substrate.model.surface.surface_height`,
the one model, in the polarity's file frame (:func:`substrate.model.surface.file_height`):
part coordinates for the substrate, mirrored (x -> W - x) for the master, like its STEP and
STL, because a cast mirrors. Each manifest entry says which (``frame``, :func:`frame_of`).

Two grids are used: :func:`plate_grid` covers the whole plate (the height map);
:func:`region_grid` is a small odd square centred on the dimple nearest the plate centre
(the sag tables; the array is periodic, so the region is a sample, not the plate).

A plate that is not a rectangle (round, wafer, polygon, rounded corners) does not fill its
bounding box: :func:`plate_mask` says which grid points lie on the plate (inside its outline,
in the polarity's file frame); the writers mark the others as not plate instead of land.
The sag tables' region sits on a dimple with all six neighbours, so on a clipped field it
samples the periodic array, not its edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ..model.design import Design
from ..model.outline import grid_inside
from ..model.polarity import Polarity
from ..model.surface import to_part_frame

__all__ = [
    "DEFAULT_PIXEL_UM", "SAG_REGION_PITCHES", "ZEMAX_MIN_POINTS", "MAX_TABLE_POINTS",
    "PixelGrid", "checked_pixel_mm", "plate_grid", "region_centre", "region_grid", "frame_of",
    "plate_mask", "OUTLINE_TOL_MM",
]

#: default pixel pitch of the plate height map and the sag tables (um): 100 px across a
#: 1.0 mm cap; 5000 x 5000 px (about 1 MB as PNG) for the 50 x 50 mm presets
DEFAULT_PIXEL_UM = 10.0
#: side of the square region of the Zemax and x-y-z tables, in pitches: one whole cap and
#: the inner halves of its six neighbours, so every kind of point of the array is in it
SAG_REGION_PITCHES = 2.0
#: Zemax needs at least this many points per side; more than this many lines is refused
ZEMAX_MIN_POINTS = 5
MAX_TABLE_POINTS = 1_000_000
#: grid points are tested against the plate outline cut into chords this close to it (mm)
OUTLINE_TOL_MM = 1e-4


@dataclass(frozen=True)
class PixelGrid:
    """A regular grid of sample points in part coordinates (mm).

    Sample ``(i, j)`` is at ``x = x0_mm + j * pixel_mm``, ``y = y0_mm - i * pixel_mm``: row 0
    is the top (largest y), as in an image.
    """

    pixel_mm: float
    nx: int
    ny: int
    x0_mm: float
    y0_mm: float

    @property
    def x_mm(self) -> np.ndarray:
        return self.x0_mm + np.arange(self.nx) * self.pixel_mm

    def y_rows_mm(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        stop = self.ny if stop is None else stop
        return self.y0_mm - np.arange(start, stop) * self.pixel_mm


def checked_pixel_mm(pixel_um: float) -> float:
    """The pixel pitch in mm; refused unless ``pixel_um`` is a finite number > 0."""
    try:
        p = float(pixel_um)
    except (TypeError, ValueError):
        raise OptionError(f"heightmap-pixel-um={pixel_um!r} must be a number") from None
    if not (math.isfinite(p) and p > 0):
        raise OptionError(f"heightmap-pixel-um={pixel_um!r} must be a finite number > 0")
    return p * 1e-3


def plate_grid(design: Design, pixel_mm: float) -> PixelGrid:
    """Pixel centres covering the whole plate (the last column/row may overhang the edge)."""
    w, h = design.size_mm  # type: ignore[misc]
    nx = max(1, math.ceil(w / pixel_mm - 1e-9))
    ny = max(1, math.ceil(h / pixel_mm - 1e-9))
    return PixelGrid(pixel_mm, nx, ny, pixel_mm / 2, h - pixel_mm / 2)


def plate_mask(design: Design, xs: np.ndarray, ys: np.ndarray, polarity: Polarity
               ) -> np.ndarray | None:
    """Which points of the grid ``xs`` x ``ys`` (file frame of ``polarity``) lie on the
    plate (:func:`substrate.model.outline.grid_inside`); None for a rectangular plate (every
    point of its grid)."""
    o = design.plate_outline
    if o.is_axis_rectangle:
        return None
    if polarity == Polarity.MASTER:
        o = o.mirrored_x(design.size_mm[0])  # type: ignore[index]
    return grid_inside(o.polyline(OUTLINE_TOL_MM), np.asarray(xs, float),
                       np.asarray(ys, float))


def _inner_sites(design: Design) -> np.ndarray:
    """Indices of the dimples whose six neighbours are all dimples (all of them if none)."""
    lat = design.lattice
    full = np.nonzero((lat.neighbour_table() >= 0).all(axis=1))[0]
    return full if len(full) else np.arange(len(lat))


def region_centre(design: Design, polarity: Polarity = Polarity.SUBSTRATE) -> tuple[float, float]:
    """The dimple nearest the plate centre that has all six neighbours (the sag tables'
    axis; on a clipped field the region then samples the array, not an edge or a keep-out),
    in the polarity's file frame (mm)."""
    c = design.lattice.centers
    w, h = design.size_mm  # type: ignore[misc]
    if len(c) == 0:
        return (w / 2, h / 2)
    inner = _inner_sites(design)
    k = int(inner[np.argmin(np.hypot(c[inner, 0] - w / 2, c[inner, 1] - h / 2))])
    x, y = to_part_frame(design, polarity, c[k, 0], c[k, 1])  # its own inverse
    return (float(x), float(y))


def frame_of(polarity: Polarity) -> str:
    """How a polarity's files place the part (for the manifest entries)."""
    if polarity == Polarity.MASTER:
        return "master file frame: mirrored, x = plate width - x_part (a cast mirrors)"
    return "part coordinates (substrate face up)"


def region_grid(design: Design, pixel_mm: float, side_mm: float | None = None,
                polarity: Polarity = Polarity.SUBSTRATE) -> PixelGrid:
    """An odd square grid centred on :func:`region_centre` (the middle point is on the axis)."""
    side = SAG_REGION_PITCHES * design.pitch_mm if side_mm is None else side_mm
    half = max(ZEMAX_MIN_POINTS // 2, int(math.floor(side / 2 / pixel_mm + 1e-9)))
    n = 2 * half + 1
    if n * n > MAX_TABLE_POINTS:
        raise OptionError(
            f"heightmap-pixel-um={pixel_mm * 1e3:g} gives {n} x {n} points over the "
            f"{side:g} mm sag-table region; must give at most {MAX_TABLE_POINTS} points: "
            "use a coarser pitch"
        )
    cx, cy = region_centre(design, polarity)
    return PixelGrid(pixel_mm, n, n, cx - half * pixel_mm, cy + half * pixel_mm)
