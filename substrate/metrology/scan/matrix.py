"""Areal maps as plain matrix text: rows of heights, one row per y line.

Read by SurfaceTopography's ASCII matrix reader (``AscReader``: Gwyddion's ASCII export in
its languages, ``# Width: 12.34 µm`` / ``# Height:`` / ``# Value units: m``; ``x-length``,
``pixel size`` and the other headers it knows; ``nan``/``bad`` for points not measured),
which this module only routes to and completes:

* a file with such a header is claimed here before the column-table reader (a Gwyddion
  export of a 3-column map would otherwise read as an x, z table);
* a bare matrix (no header; at least 4 numbers a row, every row alike) needs the pixel size
  from the caller (``pixel_um``, the ``--pixel-um`` flag) and the height unit
  (``z_unit``, default um); a header's sizes and units win and a disagreeing ``pixel_um``
  is an error.

Orientation: column i of a row is x = i * dx, row j is y = j * dy, as written (Gwyddion's
y points down its screen: the map's own frame, taken as part coordinates as every map's).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt
from .base import HEAD_BYTES, AreaMap, read_bytes
from .text import decode_text, whole_lines
from .units import unit_factor_mm

__all__ = ["format", "matches", "read"]

format = "matrix-text"
#: a text table: looked at past the first bytes when its header is long
reads_text = True

#: fewest numbers in a row of a bare matrix (fewer is a column table)
MIN_COLUMNS = 4
_NUM = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$|^(?:nan|bad|inf)$", re.I)


def _header_labels() -> re.Pattern[str]:
    from SurfaceTopography.IO.Text import AscReader

    return re.compile(rf"^\s*#\s*(?:{AscReader._gwy_width_labels}|"
                      rf"{AscReader._gwy_height_labels})\s*:", re.M)


def _lines(raw: bytes) -> list[str] | None:
    text = decode_text(raw)
    if text is None:
        return None
    if len(raw) >= HEAD_BYTES:
        text = whole_lines(text)
    return [ln for ln in text.splitlines() if ln.strip()]


def _tokens(lines: list[str]) -> list[list[str]]:
    """Values of each line: split on blanks and commas; with semicolons, on those, commas
    being decimal commas."""
    semi = any(";" in ln for ln in lines[:5])
    return [(ln.replace(",", ".").replace(";", " ") if semi else ln.replace(",", " ")).split()
            for ln in lines]


def _bare(lines: list[str]) -> bool:
    rows = _tokens(lines[:50])
    counts = {len(r) for r in rows}
    return (len(rows) >= 3 and len(counts) == 1 and counts.pop() >= MIN_COLUMNS
            and all(_NUM.match(v) for r in rows for v in r))


def matches(path: Path, raw: bytes) -> bool:
    """A Gwyddion-style matrix header (``# Width:`` or ``# Height:``), or a bare matrix."""
    lines = _lines(raw)
    if not lines:
        return False
    head = "\n".join(ln for ln in lines[:40] if ln.lstrip().startswith("#"))
    if head and _header_labels().search(head):
        return True
    return not head and _bare(lines)


def read(path: Path, raw: bytes, *, z_unit: str | None = None, pixel_um: float | None = None,
         **_: Any) -> AreaMap:
    """The map; its pixel size from the header, else ``pixel_um``."""
    from SurfaceTopography.IO.Text import AscReader

    try:
        reader = AscReader(str(path))
        ch = reader.channels[reader.default_channel.index]
    except Exception as e:  # noqa: BLE001 (any reader failure: a damaged matrix)
        lines = _lines(raw if len(raw) < HEAD_BYTES else read_bytes(path))
        if lines and _bare(lines):  # separators AscReader does not split on
            return _separated(path, lines, z_unit, pixel_um)
        msg = (str(e).strip().splitlines() or [type(e).__name__])[0][:120]
        raise ScanCorrupt(f"{path}: cannot read as a height matrix ({msg})") from None
    nx, ny = ch.nb_grid_pts if len(ch.nb_grid_pts or ()) == 2 else (0, 0)
    if ch.dim != 2 or min(nx, ny) < 3:
        raise ScanCorrupt(f"{path}: a matrix of {nx} x {ny} values is not an areal map")
    kw: dict[str, Any] = {}
    if ch.physical_sizes is None:
        if pixel_um is None:
            raise ScanCorrupt(f"{path}: a bare {nx} x {ny} height matrix gives no pixel size; "
                              "pass --pixel-um (and --z-unit, default um)")
        if not (np.isfinite(pixel_um) and pixel_um > 0):
            raise ScanCorrupt(f"{path}: pixel_um={pixel_um!r} must be > 0")
        kw = {"physical_sizes": (nx * pixel_um, ny * pixel_um), "unit": "um"}
        zf = unit_factor_mm(z_unit or "um") * 1e3  # values -> um
    elif ch.unit is None:
        raise ScanCorrupt(f"{path}: the header gives sizes but no unit; not a height map")
    t = reader.topography(**kw)
    unit = t.unit
    fx = unit_factor_mm(unit)
    dx, dy = (float(s) * fx / n for s, n in zip(t.physical_sizes, (nx, ny), strict=True))
    if kw:
        h = t.heights()
        z = np.ma.filled(np.ma.asarray(h, float), np.nan) * zf
    else:
        if pixel_um is not None and abs(dx * 1e3 - pixel_um) > 1e-6 * pixel_um:
            raise ScanCorrupt(f"{path}: --pixel-um {pixel_um:g} disagrees with the header's "
                              f"pixel size {dx * 1e3:.6g} um")
        z = np.ma.filled(np.ma.asarray(t.heights(), float), np.nan) * (fx * 1e3)
    note = (f"height matrix {nx} x {ny}, pixel {dx * 1e3:.6g} x {dy * 1e3:.6g} um "
            + ("from the header" if not kw else "from --pixel-um"))
    return AreaMap(z_um=z, dx_mm=dx, dy_mm=dy, format=format, source=str(path), notes=[note],
                   meta={"origin": False})


def _separated(path: Path, lines: list[str], z_unit: str | None, pixel_um: float | None
               ) -> AreaMap:
    """A bare matrix with commas or semicolons between values (semicolons: decimal commas)."""
    rows = _tokens(lines)
    if len({len(r) for r in rows}) != 1:
        raise ScanCorrupt(f"{path}: the rows of the height matrix have different numbers of "
                          "values; the file is probably truncated")
    try:
        z = np.array(rows, dtype=float).T
    except ValueError:
        raise ScanCorrupt(f"{path}: the height matrix holds a value that is not a number") \
            from None
    z[np.isinf(z)] = np.nan
    nx, ny = z.shape
    if pixel_um is None:
        raise ScanCorrupt(f"{path}: a bare {nx} x {ny} height matrix gives no pixel size; "
                          "pass --pixel-um (and --z-unit, default um)")
    if not (np.isfinite(pixel_um) and pixel_um > 0):
        raise ScanCorrupt(f"{path}: pixel_um={pixel_um!r} must be > 0")
    z *= unit_factor_mm(z_unit or "um") * 1e3
    return AreaMap(z_um=z, dx_mm=pixel_um * 1e-3, dy_mm=pixel_um * 1e-3, format=format,
                   source=str(path), notes=[f"height matrix {nx} x {ny}, pixel {pixel_um:g} "
                                            "um from --pixel-um"], meta={"origin": False})
