"""Profilometer scan readers: a line scan (x in mm, z in um) or an areal map, as the
instrument wrote it.

One module per format, tried in the order of :data:`READERS`; the first whose ``matches``
says yes (from the file's first bytes) reads the file:

* :mod:`.dektak` -- Dektak CSV (Vision64 export), its lateral grid rebuilt from the header;
* :mod:`.matrix` -- height matrices as text (Gwyddion's ASCII export, a bare matrix with
  the pixel size given);
* :mod:`.text` -- numeric text tables: two columns with units from the header or the
  caller, headerless KLA P-series text, or SI metres (the Dektak OPDx ASCII export);
* :mod:`.xyz` -- x, y, z text tables on a grid (an areal map);
* :mod:`.x3p` -- x3p profiles (one row), placed on the stage by their axis offsets;
* :mod:`.surfacetopography` -- every other format SurfaceTopography reads (OPDx, x3p, SDF,
  SUR, DATX, matrix text, ...), lines and areal maps.

A reader module has ``format`` (its name), ``matches(path, raw) -> bool`` and
``read(path, raw, **options) -> Scan | AreaMap`` (:class:`~.base.Reader`). Files are read
only when they are regular files under :data:`MAX_SCAN_BYTES` (a FIFO or device never
blocks the reader).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import ScanCorrupt, ScanNotRecognised
from . import dektak, matrix, surfacetopography, text, x3p, xyz
from .base import (
    HEAD_BYTES,
    MAX_SCAN_BYTES,
    AreaMap,
    Reader,
    Scan,
    finish,
    finish_map,
    read_head,
    shown,
)
from .budget import allow_large, check_memory
from .units import parse_unit, unit_factor_mm

__all__ = [
    "MAX_SCAN_BYTES",
    "READERS",
    "AreaMap",
    "Reader",
    "Scan",
    "allow_large",
    "map_row",
    "parse_unit",
    "read_data",
    "read_scan",
    "unit_factor_mm",
]

#: the readers, in the order they are tried (SurfaceTopography, the most general, last)
READERS: list[Reader] = [dektak, matrix, text, xyz, x3p, surfacetopography]  # type: ignore[list-item]


def read_data(
    path: str | Path,
    *,
    x_unit: str | None = None,
    z_unit: str | None = None,
    row: int | None = None,
    z_column: int = 1,
    pixel_um: float | None = None,
) -> Scan | AreaMap:
    """Read one scan file: a line scan, or an areal map (one row of it when ``row`` is
    given). Parameters and errors as :func:`read_scan`."""
    path = Path(path)
    head, size = read_head(path)
    if size <= len(head) and not head.strip():
        raise ScanCorrupt(f"{shown(path)}: the file is empty")
    is_text = text.decode_text(head) is not None
    _refuse_shapeless(path, head, size, is_text)
    reader = _reader(path, head, size, is_text)  # the readers look at the first bytes only
    if reader is None:
        raise ScanNotRecognised(f"{shown(path)}: no reader knows this file (tried "
                                f"{', '.join(r.format for r in READERS)})")
    check_memory(path, head, size, text=is_text,
                 streamed=reader is text and size > text.STREAM_BYTES)
    out = reader.read(path, head, x_unit=x_unit, z_unit=z_unit, row=row,
                      z_column=z_column, pixel_um=pixel_um)
    out.source = shown(path)
    if isinstance(out, AreaMap):
        return map_row(finish_map(out), row) if row is not None else finish_map(out)
    return finish(out)


#: text readers look further than the first bytes for a table's first data line (a long
#: header), up to this far
_TEXT_LOOK_AHEAD = (HEAD_BYTES, 1 << 20, 16 << 20)


def _reader(path: Path, head: bytes, size: int, is_text: bool) -> Reader | None:
    """The first reader that knows the file; a text file whose header runs past the first
    bytes is looked at further before the general reader is tried."""
    own = [r for r in READERS if r is not surfacetopography]
    for reader in own:
        if reader.matches(path, head):
            return reader
    if is_text and size > len(head):
        for n in _TEXT_LOOK_AHEAD[1:]:
            more = read_head(path, n)[0]
            for reader in (r for r in own if getattr(r, "reads_text", False)):
                if reader.matches(path, more):
                    return reader
            if size <= n:
                break
    return surfacetopography if surfacetopography.matches(path, head) else None


def _refuse_shapeless(path: Path, head: bytes, size: int, is_text: bool) -> None:
    """No scan format starts with a block of zero bytes, nor is text without a line break
    in its first bytes: refused before any reader reads the whole file."""
    if size >= HEAD_BYTES and not head.strip(b"\0"):
        raise ScanNotRecognised(f"{shown(path)}: its first {len(head):,} bytes are all zero; "
                                "no scan format starts so")
    if is_text and size > len(head) and b"\n" not in head and b"\r" not in head:
        raise ScanNotRecognised(f"{shown(path)}: text whose first {len(head):,} bytes hold no "
                                "line break: not a table or matrix an instrument writes")


def read_scan(
    path: str | Path,
    *,
    x_unit: str | None = None,
    z_unit: str | None = None,
    row: int | None = None,
    z_column: int = 1,
    pixel_um: float | None = None,
) -> Scan:
    """Read one profilometer line scan (of an areal map: row ``row``, default the middle).

    Parameters
    ----------
    path : path of the file, as the instrument wrote it
    x_unit, z_unit : units of a text file's columns, when its header does not give them
        (they override a headerless file's convention; a header's units win over neither:
        a disagreement is an error)
    row : row of an areal map to take (along x); default the middle row
    z_column : column of a text file holding z (default 1, the second)
    pixel_um : pixel size of a bare height matrix (um), when no header gives it

    Raises
    ------
    ScanNotRecognised
        No reader knows the file's format.
    ScanCorrupt
        The file is empty, or in a known format but truncated, damaged or without a usable
        profile (too few points, units that disagree, ...).
    ScanError
        The file cannot be read at all (missing, a folder, a device, no permission, over
        the size cap).
    """
    out = read_data(path, x_unit=x_unit, z_unit=z_unit, row=row, z_column=z_column,
                    pixel_um=pixel_um)
    return map_row(out, None) if isinstance(out, AreaMap) else out


def map_row(m: AreaMap, row: int | None) -> Scan:
    """Row ``row`` of an areal map (default the middle one), along x, as a line scan."""
    nx, ny = m.shape
    r = ny // 2 if row is None else int(row)
    if not 0 <= r < ny:
        raise ScanCorrupt(f"{m.source}: row={row} must be in 0..{ny - 1} of the {nx} x {ny} map")
    s = Scan(
        x_mm=m.x_mm(),
        z_um=np.asarray(m.z_um[:, r], float),
        format=m.format,
        source=m.source,
        tip_radius_um=m.meta.get("tip_radius_um"),
        notes=[*m.notes, f"areal map {nx} x {ny}: row {r} along x (choose another with --row)"],
        meta={"areal_shape": [nx, ny], "row": r, "pixel_size_mm": [m.dx_mm, m.dy_mm]},
        start_mm=(m.x0_mm, m.y0_mm + r * m.dy_mm) if m.meta.get("origin") else None,
        direction=(1.0, 0.0) if m.meta.get("origin") else None,
    )
    return finish(s)

