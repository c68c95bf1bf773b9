"""Sag tables of a region for optical design software: Zemax grid sag and an x-y-z table.

Both sample a square region centred on the dimple nearest the plate centre (a few pitches;
the array is periodic, so the region is a sample, not the plate), from the one surface
model in the polarity's file frame (:mod:`substrate.export.sampling`).

Zemax OpticStudio grid sag (``*_zemax_grid_sag.dat``)::

    nx ny delx dely unitflag xdec ydec          first line; unitflag 0 = mm, xdec = ydec = 0
    z dz/dx dz/dy d2z/dxdy nodata               nx * ny lines, z in mm, nodata 0

Points run from the upper-left corner (-x, +y) along a row towards +x, then row by row
towards -y; grid point (nx // 2, ny // 2) is on the dimple axis. ``z`` is the height above the
plate top (positive out of the plate: master caps positive, substrate dimples negative).
The derivatives are central differences of the model with a step of
:data:`DERIVATIVE_STEP_MM`.

x-y-z sag table (``*_sag_xyz.txt``), the same region and points, in micrometres: ``#``
comment lines (region, units, origin), then one ``x_um y_um z_um`` line per point, x and y
relative to the same dimple axis, rows from -y to +y, x ascending within a row.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_open
from ..model.design import Design
from ..model.polarity import Polarity
from ..model.surface import file_height
from .sampling import DEFAULT_PIXEL_UM, PixelGrid, checked_pixel_mm, frame_of, region_grid

__all__ = ["DERIVATIVE_STEP_MM", "write_zemax_grid_sag", "write_sag_xyz"]

#: finite-difference step for the Zemax slopes (mm): 0.1 um, far below a pixel
DERIVATIVE_STEP_MM = 1e-4
#: rows formatted per ``%`` call (a region can hold a million points)
_CHUNK_ROWS = 65_536


def _rows_text(row_format: str, rows: np.ndarray) -> str:
    """``rows`` (n x k) as text, one ``row_format`` line each (no newline after the last):
    one ``%`` over many rows at once, the same digits as formatting each number alone."""
    fmt = row_format + "\n"
    parts = [(fmt * len(c)) % tuple(c.ravel().tolist())
             for c in np.array_split(rows, max(1, -(-len(rows) // _CHUNK_ROWS)))]
    return "".join(parts)[:-1]


def _region(design: Design, pixel_um: float, side_mm: float | None, polarity: Polarity):
    """The sag-table grid, its samples (rows top first) and its manifest meta.

    Returns ``grid, xx, yy, z, x, y, meta``: ``xx, yy`` relative to the axis (mm), ``z``
    above the plate top (mm), ``x, y`` the part coordinates (row and column vectors).
    """
    grid = region_grid(design, checked_pixel_mm(pixel_um), side_mm, polarity)
    x = grid.x_mm[None, :]
    y = grid.y_rows_mm()[:, None]
    z = file_height(design, x, y, polarity) - design.base_thickness_mm
    cx = grid.x0_mm + (grid.nx // 2) * grid.pixel_mm
    cy = grid.y0_mm - (grid.ny // 2) * grid.pixel_mm
    xx, yy = np.broadcast_arrays(x - cx, y - cy)
    meta = _region_meta(design, grid, np.array([cx, cy]), polarity)
    return grid, xx, yy, z, x, y, meta


def _region_meta(design: Design, grid: PixelGrid, centre: np.ndarray, polarity: Polarity) -> dict:
    return {
        "points_x": grid.nx,
        "points_y": grid.ny,
        "pixel_um": grid.pixel_mm * 1e3,
        "polarity": polarity,
        "region_mm": [(grid.nx - 1) * grid.pixel_mm, (grid.ny - 1) * grid.pixel_mm],
        "region_centre_mm": [float(centre[0]), float(centre[1])],
        "frame": frame_of(polarity),
        "region": (
            f"{(grid.nx - 1) * grid.pixel_mm:.4g} mm square centred on the dimple at "
            f"x={centre[0]:.4f}, y={centre[1]:.4f} mm ({polarity} file frame); the array repeats "
            f"with pitch {design.pitch_mm:g} mm"
        ),
        "z_reference": (
            "height above the plate top (master caps positive, substrate dimples negative)"
        ),
    }


def write_zemax_grid_sag(
    design: Design,
    path: str | Path,
    *,
    pixel_um: float = DEFAULT_PIXEL_UM,
    polarity: Polarity = Polarity.MASTER,
    side_mm: float | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Write a Zemax OpticStudio grid-sag ``.dat`` file of a region (see the module doc)."""
    grid, _, _, z, x, y, meta = _region(design, pixel_um, side_mm, polarity)
    h = DERIVATIVE_STEP_MM
    base = design.base_thickness_mm

    def f(dx: float, dy: float) -> np.ndarray:
        return file_height(design, x + dx, y + dy, polarity) - base

    dzdx = (f(h, 0) - f(-h, 0)) / (2 * h)
    dzdy = (f(0, h) - f(0, -h)) / (2 * h)
    dxy = (f(h, h) - f(h, -h) - f(-h, h) + f(-h, -h)) / (4 * h * h)
    p = grid.pixel_mm
    rows = np.column_stack([a.ravel() for a in (z, dzdx, dzdy, dxy)])
    header = f"{grid.nx} {grid.ny} {p!r} {p!r} 0 0 0\n"
    # z to 0.1 nm, slopes to 1e-7, the cross derivative to 1e-4 /mm: far below any process
    body = _rows_text("%.7f %.7f %.7f %.4f 0", rows)
    with atomic_open(path) as fh:
        fh.write(header.encode("ascii"))
        fh.write(body.encode("ascii") + b"\n")
    meta.update(
        format="OpticStudio grid sag: 'nx ny delx dely unitflag xdec ydec', then "
        "'z dz/dx dz/dy d2z/dxdy nodata' per point from (-x, +y) along +x, rows towards -y",
        unitflag=0,
        units="mm",
    )
    return Path(path), meta


def write_sag_xyz(
    design: Design,
    path: str | Path,
    *,
    pixel_um: float = DEFAULT_PIXEL_UM,
    polarity: Polarity = Polarity.MASTER,
    side_mm: float | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Write an x-y-z sag table in micrometres over a region (see the module doc)."""
    grid, xx, yy, z, _, _, meta = _region(design, pixel_um, side_mm, polarity)
    # rows from -y to +y: flip the image-ordered rows
    pts = np.column_stack([a[::-1].ravel() * 1e3 for a in (xx, yy, z)])
    head = [
        f"# {design.name} sag table ({polarity}), x y z in micrometres",
        f"# region: {meta['region']}",
        f"# x, y relative to that dimple axis; z = {meta['z_reference']}",
        f"# {grid.nx} x {grid.ny} points at {grid.pixel_mm * 1e3:g} um; rows from -y to +y",
        "# x_um y_um z_um",
    ]
    body = _rows_text("%.4f %.4f %.5f", pts)
    with atomic_open(path) as fh:
        fh.write(("\n".join(head) + "\n" + body + "\n").encode("ascii"))
    meta.update(format="whitespace-separated x_um y_um z_um, '#' comment lines", units="um")
    return Path(path), meta
