"""The plate height map as a 16-bit grayscale PNG (``*_heightmap.png``), for grayscale
lithography and vendors who take height maps.

The whole plate is sampled on :func:`substrate.export.sampling.plate_grid` from the one
surface model, in the polarity's file frame (mirrored for the master, see
:mod:`substrate.export.sampling`)::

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

The registration marks and the vernier main scales are in the map too (standing on the
master, recessed on the substrate, as in the STEP): a pixel whose centre lies inside a
feature's outline has the feature's height. Pin holes go through the plate and are not
drawn (their depth is outside the scale; the STEP has them).

A plate that is not a rectangle (round, wafer, polygon, rounded or chamfered corners) leaves
part of its bounding box empty: a pixel whose centre lies outside the plate outline is not
plate and is written as level 0 (manifest facts ``outside_plate``, ``plate_pixels``,
``outside_pixels``); keep-outs are plate, drawn as land. Level 0 is also the land of a master,
so such a build writes the plate mask beside it (:func:`write_plate_mask_png`, 8-bit, 255 on
the plate and 0 off it, on the same grid).
"""

from __future__ import annotations

import logging
import math
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError
from ..io import atomic_open
from ..model.design import Design
from ..model.outline import grid_inside
from ..model.polarity import Polarity
from ..model.surface import file_height
from ..version import __version__
from .features import Feature, features_for, mirrored
from .sampling import (
    DEFAULT_PIXEL_UM,
    MAX_TABLE_POINTS,
    SAG_REGION_PITCHES,
    PixelGrid,
    checked_pixel_mm,
    frame_of,
    plate_grid,
    plate_mask,
    region_grid,
)

log = logging.getLogger(__name__)

__all__ = [
    "LEVELS", "MAX_HEIGHTMAP_PIXELS", "height_scale", "write_heightmap_png",
    "read_heightmap_png", "plate_pixel_um", "check_pixel_um", "relief_features", "paint_relief",
    "write_plate_mask_png", "error_bound",
]

#: highest 16-bit grey level
LEVELS = 65535
#: the plate height map is coarsened (default pitch) or refused (chosen pitch) above this
MAX_HEIGHTMAP_PIXELS = 120_000_000
#: rows of the plate height map computed at once (bounds memory, not results)
_CHUNK_PIXELS = 2_000_000
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_TEXT_PREFIX = "substrate:"


def relief_features(design: Design, polarity: Polarity,
                    features: list[Feature] | None = None) -> list[tuple[np.ndarray, float]]:
    """(outline in the file frame, top z in mm) of every mark and vernier bar; pins left out."""
    feats = features_for(design) if features is None else features
    if polarity == Polarity.MASTER:
        feats = [mirrored(f, design.size_mm[0]) for f in feats]
    t = design.base_thickness_mm
    return [(f.polyline(1e-4), f.z1(t, polarity)) for f in feats if f.kind == "mark"]


def paint_relief(z: np.ndarray, xs: np.ndarray, ys: np.ndarray,
           relief: list[tuple[np.ndarray, float]]) -> np.ndarray:
    """``z`` with every feature's height where a pixel centre lies inside its outline."""
    for poly, ztop in relief:
        (bx0, by0), (bx1, by1) = poly.min(axis=0), poly.max(axis=0)
        jx = np.nonzero((xs >= bx0) & (xs <= bx1))[0]
        iy = np.nonzero((ys >= by0) & (ys <= by1))[0]
        if len(jx) and len(iy):
            sub = grid_inside(poly, xs[jx], ys[iy])
            block = z[iy[0]:iy[-1] + 1, jx[0]:jx[-1] + 1]
            block[sub] = ztop
    return z


def _height_rows(design: Design, grid: PixelGrid, polarity: Polarity,
                 relief: list[tuple[np.ndarray, float]] | None = None
                 ) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
    """Heights (mm) of the grid, a block of whole rows at a time, top row first, and which
    of its pixels lie on the plate (None: all of them)."""
    step = max(1, _CHUNK_PIXELS // grid.nx)
    x = grid.x_mm
    for i0 in range(0, grid.ny, step):
        y = grid.y_rows_mm(i0, min(grid.ny, i0 + step))
        z = file_height(design, x[None, :], y[:, None], polarity)
        yield (paint_relief(z, x, y, relief) if relief else z), plate_mask(design, x, y,
                                                                            polarity)


def height_scale(design: Design, polarity: Polarity) -> tuple[float, float]:
    """(z at level 0, mm per level): level 0 is the lowest height, 65535 the highest. The
    range spans the sag, or the marks' height where that is larger."""
    span = design.cap.sag_mm
    if design.fiducial_kind != "none":
        span = max(span, design.fiducial_height_mm)
    top = design.base_thickness_mm
    z0 = top if Polarity.parse(polarity).sign > 0 else top - span
    return z0, span / LEVELS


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


def _png_meta(grid: PixelGrid, polarity: Polarity, z0: float, dz: float) -> dict[str, Any]:
    """The height map's manifest entry (also written into its ``tEXt`` chunks)."""
    return {
        "width_px": grid.nx,
        "height_px": grid.ny,
        "pixel_um": grid.pixel_mm * 1e3,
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


def _png_text(design: Design, grid: PixelGrid, polarity: Polarity, z0: float, dz: float,
              meta: dict[str, Any]) -> dict[str, str]:
    """The ``tEXt`` chunks: title, software, description and every meta entry."""
    return {
        "Title": f"{design.name} height map ({polarity})",
        "Software": f"substrate {__version__}",
        "Description": (
            f"Surface height of the {polarity}, {grid.nx} x {grid.ny} px at "
            f"{grid.pixel_mm * 1e3:g} um; z_mm = {z0!r} + level * {dz!r}"
        ),
        **{f"{_TEXT_PREFIX}{k}": repr(v) if isinstance(v, float) else str(v)
           for k, v in meta.items()},
    }


def write_heightmap_png(
    design: Design,
    path: str | Path,
    *,
    pixel_um: float = DEFAULT_PIXEL_UM,
    polarity: Polarity = Polarity.MASTER,
    features: list[Feature] | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Write the plate height map as a 16-bit grayscale PNG; returns the path and its meta.

    ``features`` (marks, in part coordinates) default to the design's own fiducials.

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
    pixel_mm = checked_pixel_mm(pixel_um)
    grid = plate_grid(design, pixel_mm)
    z0, dz = height_scale(design, polarity)
    relief = relief_features(design, polarity, features)
    meta = _png_meta(grid, polarity, z0, dz)
    meta["fiducial_outlines"] = len(relief)
    text = _png_text(design, grid, polarity, z0, dz, meta)
    ppm = round(1.0 / (pixel_mm * 1e-3))
    comp = zlib.compressobj(6, zlib.DEFLATED, 15, 9)
    prev = None
    lo_hi = [LEVELS, 0]
    outside = 0
    with atomic_open(path) as fh:
        fh.write(_PNG_SIGNATURE)
        fh.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", grid.nx, grid.ny, 16, 0, 0, 0, 0)))
        fh.write(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
        for k, v in text.items():
            fh.write(_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")))
        for z, on in _height_rows(design, grid, polarity, relief):
            lev = np.clip(np.rint((z - z0) / dz), 0, LEVELS).astype(np.uint16)
            if on is not None:
                lev[~on] = 0
                outside += int(on.size - np.count_nonzero(on))
            lo_hi = [min(lo_hi[0], int(lev.min())), max(lo_hi[1], int(lev.max()))]
            lines, prev = _png_rows_filtered(lev, prev)
            data = comp.compress(lines)
            if data:
                fh.write(_chunk(b"IDAT", data))
        fh.write(_chunk(b"IDAT", comp.flush()))
        fh.write(_chunk(b"IEND", b""))
    meta["level_range"] = lo_hi
    meta.update(error_bound(design, grid.pixel_mm * 1e3, dz))
    if not design.plate_outline.is_axis_rectangle:
        shape = design.plate_outline.shape
        meta["outside_plate"] = (f"pixels whose centre lies outside the {shape} plate "
                                 "outline are not plate: level 0")
        meta["plate_pixels"] = grid.nx * grid.ny - outside
        meta["outside_pixels"] = outside
    log.info("height map %s: %d x %d px", path.name, grid.nx, grid.ny)
    return Path(path), meta


def write_plate_mask_png(design: Design, path: str | Path, *, pixel_um: float,
                         polarity: Polarity = Polarity.MASTER) -> tuple[Path, dict[str, Any]]:
    """The plate mask of the height map: an 8-bit grey PNG on the same grid, 255 where the
    pixel centre lies on the plate (inside its outline), 0 where it does not."""
    path = Path(path)
    pixel_mm = checked_pixel_mm(pixel_um)
    grid = plate_grid(design, pixel_mm)
    ppm = round(1.0 / (pixel_mm * 1e-3))
    comp = zlib.compressobj(6, zlib.DEFLATED, 15, 9)
    step = max(1, _CHUNK_PIXELS // grid.nx)
    on_plate = 0
    with atomic_open(path) as fh:
        fh.write(_PNG_SIGNATURE)
        fh.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", grid.nx, grid.ny, 8, 0, 0, 0, 0)))
        fh.write(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
        text = f"{design.name} plate mask ({polarity}): 255 on the plate, 0 off it"
        fh.write(_chunk(b"tEXt", b"Title\0" + text.encode("latin-1")))
        for i0 in range(0, grid.ny, step):
            y = grid.y_rows_mm(i0, min(grid.ny, i0 + step))
            on = plate_mask(design, grid.x_mm, y, polarity)
            on = np.ones((len(y), grid.nx), bool) if on is None else on
            on_plate += int(np.count_nonzero(on))
            rows = np.hstack([np.zeros((len(y), 1), np.uint8), on.astype(np.uint8) * 255])
            data = comp.compress(rows.tobytes())
            if data:
                fh.write(_chunk(b"IDAT", data))
        fh.write(_chunk(b"IDAT", comp.flush()))
        fh.write(_chunk(b"IEND", b""))
    meta = {"width_px": grid.nx, "height_px": grid.ny, "pixel_um": grid.pixel_mm * 1e3,
            "bit_depth": 8, "polarity": polarity, "plate_pixels": on_plate,
            "encoding": "255: the pixel centre lies on the plate; 0: off the plate (not plate, "
                        "whatever the height map's level there)",
            "pixel_origin": _png_meta(grid, polarity, 0.0, 1.0)["pixel_origin"],
            "frame": frame_of(polarity)}
    return path, meta


def read_heightmap_png(path: str | Path) -> tuple[np.ndarray, dict[str, str]]:
    """Heights (mm) of a height map written by :func:`write_heightmap_png`, and its text."""
    from PIL import Image

    with Image.open(path) as im:
        text = {k[len(_TEXT_PREFIX):]: v for k, v in im.text.items() if k.startswith(_TEXT_PREFIX)}
        lev = np.asarray(im, dtype=np.float64)
    z0 = float(text["height_at_level_0_mm"])
    dz_mm = float(text["height_um_per_level"]) * 1e-3
    return z0 + lev * dz_mm, text


def error_bound(design: Design, pixel_um: float, dz_mm: float | None = None) -> dict[str, Any]:
    """What the map's pixel costs in height, as facts the spec sheet prints: a point
    anywhere in a pixel is within p / sqrt(2) of its centre, so taking the pixel's value
    there errs by at most p / sqrt(2) tan(theta) on the steepest slope theta (the cap's rim);
    bilinear interpolation between pixel centres errs by at most p^2 / 8 (|z_xx| + |z_yy|),
    on a sphere cap (1 + cos^2 a) / (R cos^3 a) at the rim; mark edges are steps (their
    height); plus half a grey level. ``coarsened_from_um`` when the default was coarsened."""
    cap = design.cap
    a = math.radians(cap.max_normal_tilt_deg)
    p = pixel_um * 1e-3
    near = p / math.sqrt(2) * math.tan(a)
    curv = (1 + math.cos(a) ** 2) / (cap.radius_mm * math.cos(a) ** 3)
    out: dict[str, Any] = {
        "steepest_slope_deg": cap.max_normal_tilt_deg,
        "height_error_bound_um": near * 1e3,
        "interpolated_error_bound_um": p * p / 8 * curv * 1e3,
        "error_bound": ("nearest pixel: p/sqrt(2) tan(slope); bilinear between pixel centres "
                        "on a cap: p^2/8 (|z_xx| + |z_yy|); mark edges are steps"),
    }
    if dz_mm is not None:
        out["level_quantisation_um"] = dz_mm / 2 * 1e3
    default_um, note = plate_pixel_um(design, None)
    if note and abs(default_um - pixel_um) < 1e-9:
        out["coarsened_from_um"] = DEFAULT_PIXEL_UM
    return out


def plate_pixel_um(design: Design, requested_um: float | None) -> tuple[float, str | None]:
    """The plate map's pixel pitch: the requested one (refused if too many pixels) or the
    default, coarsened in whole micrometres until the plate fits :data:`MAX_HEIGHTMAP_PIXELS`."""
    w, h = design.size_mm  # type: ignore[misc]
    px = lambda um: math.ceil(w / (um * 1e-3)) * math.ceil(h / (um * 1e-3))  # noqa: E731
    if requested_um is not None:
        checked_pixel_mm(requested_um)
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


def table_pixel_um(design: Design, requested_um: float | None) -> tuple[float, str | None]:
    """The sag tables' point pitch: the requested one, or the default coarsened in whole
    micrometres until the two-pitch region fits :data:`MAX_TABLE_POINTS` (a large pitch)."""
    if requested_um is not None:
        return float(requested_um), None
    side = SAG_REGION_PITCHES * design.pitch_mm
    um = max(DEFAULT_PIXEL_UM, math.ceil(side * 1e3 / (math.sqrt(MAX_TABLE_POINTS) - 1)))
    note = None if um == DEFAULT_PIXEL_UM else (
        f"sag-table pitch {DEFAULT_PIXEL_UM:g} um coarsened to {um:g} um to keep the "
        f"{side:g} mm region under {MAX_TABLE_POINTS:,} points")
    return float(um), note


def check_pixel_um(design: Design, requested_um: float | None) -> None:
    """Refuse a pixel pitch the build could not honour, before anything is written."""
    plate_pixel_um(design, requested_um)
    region_grid(design, table_pixel_um(design, requested_um)[0] * 1e-3)
