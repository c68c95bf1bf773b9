"""Grayscale GDSII of the plate for grayscale lithography and laser writers: N height levels,
with hierarchy, so an A4 sheet is kilobytes where a flat raster is gigabytes. The level count
is chosen from the form tolerance (:func:`levels_for`: quantisation RMS step / sqrt(12) <=
form RMS and PV, one step, <= form PV), at most :data:`MAX_LEVELS`; every boundary has at
most :data:`MAX_POINTS` vertices, so no record reaches 32 kB.

Structure (user unit 1 um, database unit 1 nm)::

    TOP   AREFs of CAP: the hex lattice is two interleaved rectangular arrays (rows of one
          parity each); a clipped field (round plate, field outline, keep-outs) is cut into
          runs of sites one pitch apart along a row, runs of one parity with the same start
          and length in consecutive rows form one AREF, and a run of one site is a single
          reference (SREF); plus one SREF of MARKS
    CAP   one dimple as contour polygons: level k (1..N) is the annulus where the cap's
          height above the land, rounded to the nearest level, is k (the top level a disc)
    MARKS the fiducial marks and vernier bars, on the level nearest their height, and the
          plate outline (round, flat, notch, polygon) as one polygon on the outline layer
          :data:`OUTLINE_LAYER` (a reference, not a level)

Level k means ``k * step`` above the land on the master (convex caps, marks standing) and
``k * step`` below it on the substrate (dimples, marks recessed); level 0, the land, is not
drawn. ``step = span / N`` with ``span`` the sag (or the marks' height where larger). Each
level is its own datatype of layer :data:`LEVEL_LAYER` (``level_map="datatype"``) or its own
layer ``LEVEL_LAYER + k`` (``level_map="layer"``). Every contour radius comes from the sphere
of :mod:`substrate.model.geometry` (the one model); the polygons are inscribed within
:data:`CIRCLE_TOL_UM`.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from ..errors import OptionError
from ..io import atomic_path
from ..model.design import Design
from ..model.polarity import Polarity
from .features import Feature, features_for, mirrored

log = logging.getLogger(__name__)

__all__ = ["write_grayscale_gds", "level_radii", "level_step", "lattice_arrays",
           "layer_map_text", "LEVEL_LAYER", "OUTLINE_LAYER", "DEFAULT_LEVELS", "LEVEL_MAPS",
           "LevelMap", "check_levels", "levels_for", "check_levels_tolerance", "MAX_LEVELS",
           "MAX_POINTS", "record_lengths"]

LEVEL_LAYER = 100
OUTLINE_LAYER = 1
#: ``None``: the level count is chosen from the form tolerance (:func:`levels_for`)
DEFAULT_LEVELS = None
#: the writer maximum: 8-bit grayscale writers expose 256 doses, the land and 255 levels
MAX_LEVELS = 255
#: vertices per boundary: 4,094 and the closing point are 4,095 XY pairs, a 32,764-byte XY
#: record, under the 32 kB (signed 16-bit) record length every reader takes
MAX_POINTS = 4094
#: a level is a datatype of layer LEVEL_LAYER, or a layer of its own (``--gds-level-map``)
LevelMap = Literal["datatype", "layer"]
LEVEL_MAPS: tuple[LevelMap, ...] = get_args(LevelMap)
#: contour polygons are inscribed in their circles within this (um)
CIRCLE_TOL_UM = 0.005
#: an AREF's step vectors must lie on the 1 nm grid (readers split them otherwise); arrays
#: are cut so that no element drifts further than this from its lattice site (nm)
MAX_DRIFT_NM = 2.0
_UNIT_M, _PRECISION_M = 1e-6, 1e-9
_FIXED_DATE = (2000, 1, 1)


def check_levels(levels: Any, level_map: LevelMap = "datatype") -> int | None:
    """The level count (None: chosen from the tolerance), or :class:`OptionError` naming the
    value and the rule."""
    if levels is None:
        if level_map not in LEVEL_MAPS:
            raise OptionError(f"gds-level-map={level_map!r} must be one of "
                              f"{', '.join(LEVEL_MAPS)}")
        return None
    if isinstance(levels, bool) or not isinstance(levels, int) or not 2 <= levels <= MAX_LEVELS:
        raise OptionError(f"gds-levels={levels!r} must be a whole number in 2 .. {MAX_LEVELS}")
    if level_map not in LEVEL_MAPS:
        raise OptionError(f"gds-level-map={level_map!r} must be one of {', '.join(LEVEL_MAPS)}")
    return levels


def level_step(design: Design, levels: int) -> float:
    """Height (mm) of one level: the sag, or the marks' height where larger, over N."""
    span = design.cap.sag_mm
    if design.fiducial_kind != "none":
        span = max(span, design.fiducial_height_mm)
    return span / levels


def _span_um(design: Design) -> float:
    return level_step(design, 1) * 1e3


def levels_for(design: Design) -> int:
    """The fewest levels whose quantisation holds the form tolerance: RMS step / sqrt(12) <=
    the form RMS and PV (one step) <= the form PV; :class:`OptionError` above the writer
    maximum :data:`MAX_LEVELS`."""
    span = _span_um(design)
    rms, pv = design.tolerances.form_rms_um, design.order.form_pv_um
    n = max(2, math.ceil(span / (rms * math.sqrt(12)) - 1e-9), math.ceil(span / pv - 1e-9))
    if n > MAX_LEVELS:
        raise OptionError(
            f"grayscale GDS: the form tolerance (RMS {rms:g} um, PV {pv:g} um) needs {n} levels "
            f"over the {span:.4g} um relief; the writer maximum is {MAX_LEVELS} levels")
    return n


def check_levels_tolerance(design: Design, levels: int | None) -> int:
    """The level count to write (chosen, or the one given if it holds the tolerance)."""
    need = levels_for(design)
    if levels is None:
        return need
    if levels < need:
        step = _span_um(design) / levels
        raise OptionError(
            f"gds-levels={levels} gives steps of {step:.4g} um: quantisation RMS "
            f"{step / math.sqrt(12):.3g} um, PV {step:.3g} um, beyond the form tolerance (RMS "
            f"{design.tolerances.form_rms_um:g} um, PV {design.order.form_pv_um:g} um); at "
            f"least {need} levels")
    return levels


def record_lengths(path: str | Path) -> tuple[int, int]:
    """(records, longest record in bytes) of a GDSII stream, read record by record."""
    data = Path(path).read_bytes()
    i = n = longest = 0
    while i + 4 <= len(data):
        length = int.from_bytes(data[i:i + 2], "big")
        if length < 4:
            break
        longest = max(longest, length)
        n += 1
        if data[i + 2] == 0x04:  # ENDLIB
            break
        i += length
    return n, longest


def level_radii(design: Design, levels: int) -> np.ndarray:
    """Radius (mm) inside which the cap, rounded to the nearest level, is at least level k,
    for k = 1 .. N (0 where level k is never reached): rho_k = sqrt(R^2 - (c + (k - 1/2)
    step)^2), c = R - sag the sphere centre's depth below the land."""
    cap = design.cap
    step = level_step(design, levels)
    z = (np.arange(1, levels + 1) - 0.5) * step  # height above the land where level k starts
    c = cap.radius_mm - cap.sag_mm
    r2 = cap.radius_mm**2 - (c + z) ** 2
    return np.where(z <= cap.sag_mm, np.sqrt(np.clip(r2, 0.0, None)), 0.0)


def _spec(k: int, level_map: LevelMap) -> tuple[int, int]:
    return (LEVEL_LAYER, k) if level_map == "datatype" else (LEVEL_LAYER + k, 0)


def layer_map_text(design: Design, levels: int, level_map: LevelMap, polarity: Polarity,
                   gds_name: str) -> str:
    """KLayout-style layer map (``layer/datatype : name``) with the units and the tone."""
    step_um = level_step(design, levels) * 1e3
    sense = "above" if Polarity.parse(polarity).sign > 0 else "below"
    lines = [f"# layer map of {gds_name}: user unit 1 um, database unit 1 nm",
             f"# tone: level k = k x {step_um:.6g} um {sense} the land ({polarity}); the land "
             "(level 0) is not drawn; each area carries exactly one level; map levels to "
             "dose with the resist's contrast curve",
             f"{OUTLINE_LAYER}/0 : outline ({design.plate_outline.shape} plate edge, one "
             "polygon, reference only, not a level)"]
    for k in range(1, levels + 1):
        ly, dt = _spec(k, level_map)
        lines.append(f"{ly}/{dt} : level {k} ({k * step_um:.6g} um {sense} the land)")
    return "\n".join(lines) + "\n"


def lattice_arrays(centres: np.ndarray, pitch_mm: float, angle_deg: float
                   ) -> list[tuple[tuple[float, float], int, int, tuple[float, float]]]:
    """Rectangular arrays ``(origin, columns, rows, spacing)`` (mm; columns along x, rows
    along y, as in a GDSII AREF) whose union is exactly ``centres``: each row is cut into
    runs of sites one pitch apart; runs of one parity with the same start and length in
    consecutive rows form one array; a run that fits no array is one (1 x 1: one site)."""
    if not len(centres):
        return []
    along, across = (0, 1) if angle_deg == 0 else (1, 0)
    row_dy = pitch_mm * math.sqrt(3) / 2
    tol = 1e-6 * pitch_mm
    order = np.lexsort((centres[:, along], np.round(centres[:, across] / tol)))
    c = centres[order]
    keys = np.round(c[:, across] / (row_dy / 4))
    runs = []
    for v in np.unique(keys):
        r = c[keys == v]
        breaks = np.nonzero(np.abs(np.diff(r[:, along]) - pitch_mm) > tol)[0] + 1
        runs += np.split(r, breaks)
    groups: list[list[np.ndarray]] = []
    open_at: dict[tuple[int, float], list[np.ndarray]] = {}  # (length, start) -> its group
    for r in runs:
        key = (len(r), round(float(r[0, along]) / tol))
        g = open_at.get(key)
        if g is not None and abs(r[0, across] - g[-1][0, across] - 2 * row_dy) < tol:
            g.append(r)
        else:
            g = [r]
            groups.append(g)
        open_at[key] = g
    out = []
    for g in groups:
        first = g[0][0]
        spacing = [0.0, 0.0]
        spacing[along] = pitch_mm
        spacing[across] = 2 * row_dy
        n_along, n_across = len(g[0]), len(g)
        cols, nrows = (n_along, n_across) if along == 0 else (n_across, n_along)
        out.append(((float(first[0]), float(first[1])), cols, nrows, (spacing[0], spacing[1])))
    return out


def on_grid(arrays) -> list[tuple[tuple[float, float], int, int, tuple[float, float]]]:
    """The arrays in um with step vectors on the 1 nm grid, cut into sub-arrays short
    enough that the rounding of the step moves no element more than :data:`MAX_DRIFT_NM`."""
    out = []
    for (x, y), nc, nr, (sx, sy) in arrays:
        sx_nm, sy_nm = sx * 1e6, sy * 1e6
        gx, gy = round(sx_nm), round(sy_nm)
        mx = nc if abs(gx - sx_nm) < 1e-6 else max(1, int(MAX_DRIFT_NM / abs(gx - sx_nm)))
        my = nr if abs(gy - sy_nm) < 1e-6 else max(1, int(MAX_DRIFT_NM / abs(gy - sy_nm)))
        for i0 in range(0, nc, mx):
            for j0 in range(0, nr, my):
                ox = round(x * 1e6 + i0 * sx_nm) / 1e3
                oy = round(y * 1e6 + j0 * sy_nm) / 1e3
                out.append(((ox, oy), min(mx, nc - i0), min(my, nr - j0), (gx / 1e3, gy / 1e3)))
    return out


def _cap_cell(lib, radii_um: np.ndarray, level_map: LevelMap):
    import gdstk

    cell = lib.new_cell("CAP")
    for k in range(1, len(radii_um) + 1):
        r_out = radii_um[k - 1]
        r_in = radii_um[k] if k < len(radii_um) else 0.0
        if r_out <= 0 or r_out <= r_in:
            continue
        ly, dt = _spec(k, level_map)
        cell.add(gdstk.ellipse((0.0, 0.0), r_out, inner_radius=r_in if r_in > 0 else None,
                               tolerance=CIRCLE_TOL_UM, layer=ly, datatype=dt))
    return cell


def _marks_cell(lib, design: Design, polarity: Polarity, levels: int, level_map: LevelMap,
                features: list[Feature] | None):
    import gdstk

    cell = lib.new_cell("MARKS")
    w, h = design.size_mm  # type: ignore[misc]
    outline = design.plate_outline
    if polarity == Polarity.MASTER:
        outline = outline.mirrored_x(w)
    cell.add(gdstk.Polygon(outline.polyline(CIRCLE_TOL_UM * 1e-3) * 1e3, layer=OUTLINE_LAYER))
    feats = features_for(design) if features is None else features
    if polarity == Polarity.MASTER:
        feats = [mirrored(f, w) for f in feats]
    marks = [f for f in feats if f.kind == "mark"]
    k = min(levels, max(1, round(design.fiducial_height_mm / level_step(design, levels))))
    ly, dt = _spec(k, level_map)
    for f in marks:
        cell.add(gdstk.Polygon(f.polyline(CIRCLE_TOL_UM * 1e-3) * 1e3, layer=ly, datatype=dt))
    return cell, len(marks), k


def write_grayscale_gds(design: Design, path: str | Path, *, polarity: Polarity = Polarity.MASTER,
                        levels: int | None = DEFAULT_LEVELS, level_map: LevelMap = "datatype",
                        features: list[Feature] | None = None) -> tuple[Path, dict[str, Any]]:
    """Write the grayscale GDSII (see the module doc); returns the path and its meta.

    ``features`` (marks, part coordinates) default to the design's fiducials; the master is
    drawn in its file frame, mirrored (x -> W - x), like its STEP.
    """
    import gdstk

    check_levels(levels, level_map)
    need = levels_for(design)  # the build refuses fewer (check_levels_tolerance); a caller may not
    levels = need if levels is None else levels
    pol = Polarity.parse(polarity)
    path = Path(path)
    lib = gdstk.Library("SUBSTRATE_LEVELS", unit=_UNIT_M, precision=_PRECISION_M)
    radii = level_radii(design, levels) * 1e3
    cap_cell = _cap_cell(lib, radii, level_map)
    marks, n_marks, mark_level = _marks_cell(lib, design, pol, levels, level_map, features)
    top = lib.new_cell("TOP")
    lat = design.lattice
    c = (lat.mirrored_x(design.size_mm[0]) if pol == Polarity.MASTER else lat).centers
    arrays = on_grid(lattice_arrays(c, design.pitch_mm, design.lattice_angle_deg))
    for origin, cols, rows, spacing in arrays:
        if cols == rows == 1:
            top.add(gdstk.Reference(cap_cell, origin))
        else:
            top.add(gdstk.Reference(cap_cell, origin, columns=cols, rows=rows, spacing=spacing))
    top.add(gdstk.Reference(marks))
    if sum(a[1] * a[2] for a in arrays) != len(c):  # pragma: no cover - a bug, not input
        raise RuntimeError("lattice arrays do not cover the lattice")
    with atomic_path(path) as tmp:
        from datetime import datetime

        lib.write_gds(str(tmp), max_points=MAX_POINTS, timestamp=datetime(*_FIXED_DATE))
        records, longest = record_lengths(tmp)
    step_um = level_step(design, levels) * 1e3
    t = design.tolerances
    meta = {
        "polarity": pol, "levels": levels, "level_map": level_map,
        "level_layer": LEVEL_LAYER, "level_step_um": step_um,
        "user_unit_um": 1.0, "database_unit_nm": 1.0,
        "cells": ["TOP", "CAP", "MARKS"], "arrays": sum(a[1] * a[2] > 1 for a in arrays),
        "single_references": sum(a[1] * a[2] == 1 for a in arrays), "dimples": len(c),
        "outline": f"{design.plate_outline.shape} plate outline on layer {OUTLINE_LAYER}/0",
        "max_position_error_nm": MAX_DRIFT_NM + 0.5,
        "marks": n_marks, "mark_level": mark_level,
        "max_quantisation_um": step_um / 2,
        "quantisation_rms_um": step_um / math.sqrt(12), "quantisation_pv_um": step_um,
        "levels_rule": (f"fewest levels with step/sqrt(12) <= form RMS {t.form_rms_um:g} um and "
                        f"step <= form PV {design.order.form_pv_um:g} um, writer maximum "
                        f"{MAX_LEVELS}"),
        "levels_needed": need, "within_form_tolerance": levels >= need,
        "max_points": MAX_POINTS, "records": records, "max_record_bytes": longest,
        "tone": (f"level k = k x {step_um:.6g} um "
                 f"{'above' if Polarity.parse(pol).sign > 0 else 'below'} the land; level 0 "
                 "(the land) not drawn"),
        "frame": ("master file frame: mirrored, x = plate width - x_part" if pol == Polarity.MASTER
                  else "part coordinates (substrate face up)"),
    }
    log.info("grayscale GDS %s: %d levels, %d arrays", path.name, levels, len(arrays))
    return path, meta
