"""x, y, z text tables on a regular grid: an areal map (plain instrument exports, gridded
x-y-z sag tables). Units from the column names or ``# x unit:`` comments, or the caller's
``--x-unit`` (x and y) and ``--z-unit``; a headerless table in SI-sized values is read as
metres, any other as this tool's convention (x, y in mm, z in um), said in a note."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt, ScanNotRecognised
from . import text
from .base import HEAD_BYTES, AreaMap, read_bytes
from .units import parse_unit, unit_factor_mm

__all__ = ["format", "matches", "read"]

format = "xyz-text"
#: a text table: looked at past the first bytes when its header is long
reads_text = True


def matches(path: Path, raw: bytes) -> bool:
    """Text holding three numeric columns whose x or y repeats: a grid."""
    t = text.decode_text(raw)
    if t is None:
        return False
    if len(raw) >= HEAD_BYTES:
        t = text.whole_lines(t)
    p = _parse3(t)
    return p is not None and text.is_grid(p)


def _parse3(t: str) -> text.Parsed | None:
    """The table with three columns allowed unnamed."""
    found = text._header_and_start(t)
    if found is None:
        return None
    header, start, conv = found
    first = t[start : start + 4096].splitlines()[0]
    if len(text._split(first, conv[0], conv[1])) != 3:
        return None
    block = t[start:].rstrip()
    arr = text._fast_block(block, conv, 3)
    if arr is None:
        return None
    names = text._column_names(header, conv, 3)
    tail = block[-4096:].splitlines()[-1:] or [""]
    return text.Parsed(tail[-1], t.endswith(("\n", "\r")), header, arr, tail, conv, conv[1],
                       False, None, np.full(len(arr), 3), 3, names)


def _units(p: text.Parsed, x_unit: str | None, z_unit: str | None,
           path: Path) -> tuple[str, str, str | None]:
    hx = hz = None
    if len(p.names) == 3:
        hx, hz = text._unit_from_name(p.names[0]), text._unit_from_name(p.names[2])
    cx, cz = text._units_from_comments(p.header)
    hx, hz = hx or cx, hz or cz
    ox = parse_unit(x_unit) if x_unit else None
    oz = parse_unit(z_unit) if z_unit else None
    for given, key in ((x_unit, ox), (z_unit, oz)):
        if given and key is None:
            unit_factor_mm(given)  # raises with the rule
    for what, h, o in (("x", hx, ox), ("z", hz, oz)):
        if h and o and h != o:
            raise ScanCorrupt(f"{path}: the header gives {what} in {h} but the option says {o}")
    ux, uz = hx or ox, hz or oz
    if ux and uz:
        return ux, uz, None
    d = p.data
    if np.nanmax(np.abs(d[:, :2])) < 1.0 and np.nanmax(np.abs(d[:, 2])) < 1e-3:
        return ux or "m", uz or "m", "x-y-z text with SI-sized values: read as metres"
    return ux or "mm", uz or "um", (
        "x-y-z text without units: read as x, y in mm and z in um (else pass --x-unit, --z-unit)"
    )


def _axis(v: np.ndarray, path: Path, name: str) -> tuple[float, float, np.ndarray]:
    """(first value, step, index of each value) of a regular grid axis."""
    u = np.unique(v)
    if len(u) < 3:
        raise ScanCorrupt(f"{path}: the map has {len(u)} distinct {name} values; needs >= 3")
    d = np.diff(u)
    step = float(np.median(d))
    k = np.rint((v - u[0]) / step).astype(np.int64)
    if np.max(np.abs(v - (u[0] + k * step))) > 0.01 * step:
        raise ScanCorrupt(f"{path}: the {name} values are not on a regular grid")
    return float(u[0]), step, k


def read(path: Path, raw: bytes, *, x_unit: str | None = None, z_unit: str | None = None,
         **_: Any) -> AreaMap:
    """The grid: missing grid points and NaN heights are not measured."""
    t = text.decode_text(read_bytes(path) if len(raw) >= HEAD_BYTES else raw)
    p = _parse3(t) if t is not None else None
    if p is None:
        raise ScanNotRecognised(f"{path}: not an x, y, z table")
    ux, uz, note = _units(p, x_unit, z_unit, path)
    fx, fz = unit_factor_mm(ux), unit_factor_mm(uz) * 1e3
    d = p.data
    x0, dx, i = _axis(d[:, 0], path, "x")
    y0, dy, j = _axis(d[:, 1], path, "y")
    nx, ny = int(i.max()) + 1, int(j.max()) + 1
    if nx * ny > 4 * len(d):
        raise ScanCorrupt(f"{path}: {len(d)} points do not fill a {nx} x {ny} grid")
    z = np.full((nx, ny), np.nan)
    z[i, j] = d[:, 2] * fz
    return AreaMap(z_um=z, dx_mm=dx * fx, dy_mm=dy * fx, format=format, source=str(path),
                   x0_mm=x0 * fx, y0_mm=y0 * fx, notes=[note] if note else [],
                   meta={"origin": True, "x_unit": ux, "z_unit": uz})
