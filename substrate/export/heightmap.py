"""Height maps for vendors who take them: 16-bit PNG, Zemax grid sag, x-y-z sag table.

Every height is sampled from :func:`substrate.surface.surface_height`, the one model, in the
polarity's file frame (:func:`substrate.surface.file_height`): part coordinates for the
substrate, mirrored (x -> W - x) for the master, like its STEP and STL, because a cast
mirrors. Each manifest entry says which (``frame``).

Plate height map (``*_heightmap.png``), 16-bit grayscale, the whole plate::

    column j -->                      pixel (i, j) is the square of side p centred at
    +--------------------+  y = H       x = (j + 1/2) p,   y = H - (i + 1/2) p   (mm)
    | (0,0)              |  row i       (row 0 at the top edge, as images are read)
    |    O  O  O  O      |    |
    |   O  O  O  O       |    v         z = z0 + level * dz
    |                    |              z0 = lowest surface height (level 0, black)
    +--------------------+  y = 0       dz = sag / 65535 (level 65535, white, is the highest)
    x = 0              x = W

The pixel size and the height scale are in the PNG's ``tEXt`` chunks (keys starting with
``substrate:``), in its ``pHYs`` chunk (pixels per metre) and in the manifest entry.

Zemax OpticStudio grid sag (``*_zemax_grid_sag.dat``), a square region centred on the
dimple nearest the plate centre (a few pitches; the array is periodic, so the region is a
sample, not the plate)::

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

import logging
import math
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError
from ..io import atomic_open
from ..model.design import Design
from ..model.polarity import Polarity
from ..model.surface import file_height, to_part_frame
from ..version import __version__

log = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_PIXEL_UM", "LEVELS", "PixelGrid", "plate_grid", "region_grid",
    "write_heightmap_png", "read_heightmap_png", "write_zemax_grid_sag", "write_sag_xyz",
    "check_pixel_um",
]

#: default pixel pitch of the plate height map and the sag tables (um): 100 px across a
#: 1.0 mm cap; 5000 x 5000 px (about 1 MB as PNG) for the 50 x 50 mm presets
DEFAULT_PIXEL_UM = 10.0
#: highest 16-bit grey level
LEVELS = 65535
#: the plate height map is coarsened (default pitch) or refused (chosen pitch) above this
MAX_HEIGHTMAP_PIXELS = 120_000_000
#: side of the square region of the Zemax and x-y-z tables, in pitches: one whole cap and
#: the inner halves of its six neighbours, so every kind of point of the array is in it
SAG_REGION_PITCHES = 2.0
#: Zemax needs at least this many points per side; more than this many lines is refused
ZEMAX_MIN_POINTS = 5
MAX_TABLE_POINTS = 1_000_000
#: finite-difference step for the Zemax slopes (mm): 0.1 um, far below a pixel
DERIVATIVE_STEP_MM = 1e-4
#: rows of the plate height map computed at once (bounds memory, not results)
_CHUNK_PIXELS = 2_000_000
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_TEXT_PREFIX = "substrate:"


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


def _pixel_mm(pixel_um: float) -> float:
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


def region_centre(design: Design, polarity: str = "substrate") -> tuple[float, float]:
    """The dimple nearest the plate centre (the sag tables' axis), in the polarity's file
    frame (mm)."""
    c = design.lattice.centers
    w, h = design.size_mm  # type: ignore[misc]
    if len(c) == 0:
        return (w / 2, h / 2)
    k = int(np.argmin(np.hypot(c[:, 0] - w / 2, c[:, 1] - h / 2)))
    x, y = to_part_frame(design, polarity, c[k, 0], c[k, 1])  # its own inverse
    return (float(x), float(y))


def frame_of(polarity: str) -> str:
    """How a polarity's files place the part (for the manifest entries)."""
    if polarity == "master":
        return "master file frame: mirrored, x = plate width - x_part (a cast mirrors)"
    return "part coordinates (substrate face up)"


def region_grid(design: Design, pixel_mm: float, side_mm: float | None = None,
                polarity: str = "substrate") -> PixelGrid:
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


def _height_rows(design: Design, grid: PixelGrid, polarity: str) -> Iterator[np.ndarray]:
    """Heights (mm) of the grid, a block of whole rows at a time, top row first."""
    step = max(1, _CHUNK_PIXELS // grid.nx)
    x = grid.x_mm[None, :]
    for i0 in range(0, grid.ny, step):
        y = grid.y_rows_mm(i0, min(grid.ny, i0 + step))[:, None]
        yield file_height(design, x, y, polarity)


def height_scale(design: Design, polarity: str) -> tuple[float, float]:
    """(z at level 0, mm per level): level 0 is the lowest height, 65535 the highest."""
    sag = design.cap.sag_mm
    top = design.base_thickness_mm
    z0 = top if Polarity.parse(polarity).sign > 0 else top - sag
    return z0, sag / LEVELS


# -- 16-bit PNG, written row by row (no whole-image buffer, no timestamp) ------------------
def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png_rows_filtered(levels: np.ndarray, prev: np.ndarray | None) -> tuple[bytes, np.ndarray]:
    """PNG scanlines of 16-bit grey rows with filter type 2 ("Up"), and the last raw row."""
    raw = levels.astype(">u2").view(np.uint8).reshape(levels.shape[0], -1)
    above = np.vstack([np.zeros_like(raw[:1]) if prev is None else prev[None, :], raw[:-1]])
    up = (raw.astype(np.int16) - above).astype(np.uint8)  # byte-wise, modulo 256
    lines = np.hstack([np.full((raw.shape[0], 1), 2, np.uint8), up])
    return lines.tobytes(), raw[-1]


def write_heightmap_png(
    design: Design,
    path: str | Path,
    *,
    pixel_um: float = DEFAULT_PIXEL_UM,
    polarity: str = "master",
) -> tuple[Path, dict[str, Any]]:
    """Write the plate height map as a 16-bit grayscale PNG; returns the path and its meta.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from substrate import preset
    >>> d = preset("1.0mm").replace(size_mm=(6, 6), margin_mm=1)
    >>> with tempfile.TemporaryDirectory() as t:
    ...     p, meta = write_heightmap_png(d, pathlib.Path(t) / "h.png", pixel_um=50)
    ...     z, m = read_heightmap_png(p)
    >>> z.shape, meta["pixel_um"], round(meta["height_um_per_level"], 6)
    ((120, 120), 50.0, 0.002406)
    """
    path = Path(path)
    pixel_mm = _pixel_mm(pixel_um)
    grid = plate_grid(design, pixel_mm)
    z0, dz = height_scale(design, polarity)
    meta: dict[str, Any] = {
        "width_px": grid.nx,
        "height_px": grid.ny,
        "pixel_um": pixel_mm * 1e3,
        "bit_depth": 16,
        "polarity": polarity,
        "height_at_level_0_mm": z0,
        "height_um_per_level": dz * 1e3,
        "levels": LEVELS,
        "encoding": "z_mm = height_at_level_0_mm + level * height_um_per_level / 1000",
        "pixel_origin": (
            "pixel (row 0, column 0) centred at x = pixel/2, y = plate height - pixel/2 (mm, "
            "file frame); columns towards +x, rows towards -y"
        ),
        "frame": frame_of(polarity),
    }
    text = {
        "Title": f"{design.name} height map ({polarity})",
        "Software": f"substrate {__version__}",
        "Description": (
            f"Surface height of the {polarity}, {grid.nx} x {grid.ny} px at "
            f"{pixel_mm * 1e3:g} um; z_mm = {z0!r} + level * {dz!r}"
        ),
        **{f"{_TEXT_PREFIX}{k}": repr(v) if isinstance(v, float) else str(v)
           for k, v in meta.items()},
    }
    ppm = round(1.0 / (pixel_mm * 1e-3))
    comp = zlib.compressobj(6, zlib.DEFLATED, 15, 9)
    prev = None
    lo_hi = [LEVELS, 0]
    with atomic_open(path) as fh:
        fh.write(_PNG_SIGNATURE)
        fh.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", grid.nx, grid.ny, 16, 0, 0, 0, 0)))
        fh.write(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
        for k, v in text.items():
            fh.write(_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")))
        for z in _height_rows(design, grid, polarity):
            lev = np.clip(np.rint((z - z0) / dz), 0, LEVELS).astype(np.uint16)
            lo_hi = [min(lo_hi[0], int(lev.min())), max(lo_hi[1], int(lev.max()))]
            lines, prev = _png_rows_filtered(lev, prev)
            data = comp.compress(lines)
            if data:
                fh.write(_chunk(b"IDAT", data))
        fh.write(_chunk(b"IDAT", comp.flush()))
        fh.write(_chunk(b"IEND", b""))
    meta["level_range"] = lo_hi
    log.info("height map %s: %d x %d px", path.name, grid.nx, grid.ny)
    return Path(path), meta


def read_heightmap_png(path: str | Path) -> tuple[np.ndarray, dict[str, str]]:
    """Heights (mm) of a height map written by :func:`write_heightmap_png`, and its text."""
    from PIL import Image

    with Image.open(path) as im:
        text = {k[len(_TEXT_PREFIX):]: v for k, v in im.text.items() if k.startswith(_TEXT_PREFIX)}
        lev = np.asarray(im, dtype=np.float64)
    z0 = float(text["height_at_level_0_mm"])
    dz_mm = float(text["height_um_per_level"]) * 1e-3
    return z0 + lev * dz_mm, text


# -- sag tables over a region -------------------------------------------------------------
def _region(design: Design, pixel_um: float, side_mm: float | None, polarity: str):
    """The sag-table grid, its samples (rows top first) and its manifest meta.

    Returns ``grid, xx, yy, z, x, y, meta``: ``xx, yy`` relative to the axis (mm), ``z``
    above the plate top (mm), ``x, y`` the part coordinates (row and column vectors).
    """
    grid = region_grid(design, _pixel_mm(pixel_um), side_mm, polarity)
    x = grid.x_mm[None, :]
    y = grid.y_rows_mm()[:, None]
    z = file_height(design, x, y, polarity) - design.base_thickness_mm
    cx = grid.x0_mm + (grid.nx // 2) * grid.pixel_mm
    cy = grid.y0_mm - (grid.ny // 2) * grid.pixel_mm
    xx, yy = np.broadcast_arrays(x - cx, y - cy)
    meta = _region_meta(design, grid, np.array([cx, cy]), polarity)
    return grid, xx, yy, z, x, y, meta


def _region_meta(design: Design, grid: PixelGrid, centre: np.ndarray, polarity: str) -> dict:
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
    polarity: str = "master",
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
    body = "\n".join(f"{a:.7f} {b:.7f} {c:.7f} {d:.4f} 0" for a, b, c, d in rows.tolist())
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
    polarity: str = "master",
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
    body = "\n".join(f"{a:.4f} {b:.4f} {c:.5f}" for a, b, c in pts.tolist())
    with atomic_open(path) as fh:
        fh.write(("\n".join(head) + "\n" + body + "\n").encode("ascii"))
    meta.update(format="whitespace-separated x_um y_um z_um, '#' comment lines", units="um")
    return Path(path), meta


def plate_pixel_um(design: Design, requested_um: float | None) -> tuple[float, str | None]:
    """The plate map's pixel pitch: the requested one (refused if too many pixels) or the
    default, coarsened in whole micrometres until the plate fits :data:`MAX_HEIGHTMAP_PIXELS`."""
    w, h = design.size_mm  # type: ignore[misc]
    px = lambda um: math.ceil(w / (um * 1e-3)) * math.ceil(h / (um * 1e-3))  # noqa: E731
    if requested_um is not None:
        _pixel_mm(requested_um)
        if px(requested_um) > MAX_HEIGHTMAP_PIXELS:
            raise OptionError(
                f"heightmap-pixel-um={requested_um:g} gives {px(requested_um):,} px for a "
                f"{w:g} x {h:g} mm plate; must give at most {MAX_HEIGHTMAP_PIXELS:,}: use "
                f">= {math.sqrt(w * h / MAX_HEIGHTMAP_PIXELS) * 1e3:.3g} um"
            )
        return float(requested_um), None
    um = DEFAULT_PIXEL_UM
    while px(um) > MAX_HEIGHTMAP_PIXELS:
        um += 1.0
    note = None if um == DEFAULT_PIXEL_UM else (
        f"default pixel {DEFAULT_PIXEL_UM:g} um coarsened to {um:g} um to keep the "
        f"{w:g} x {h:g} mm plate under {MAX_HEIGHTMAP_PIXELS:,} px"
    )
    return um, note


def check_pixel_um(design: Design, requested_um: float | None) -> None:
    """Refuse a pixel pitch the build could not honour, before anything is written."""
    plate_pixel_um(design, requested_um)
    region_grid(design, (DEFAULT_PIXEL_UM if requested_um is None else requested_um) * 1e-3)
