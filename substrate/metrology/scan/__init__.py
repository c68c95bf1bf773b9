"""Profilometer scan readers: one line scan, x in mm and z in um, as the instrument wrote it.

One module per format, tried in the order of :data:`READERS`; the first whose ``matches``
says yes reads the file:

* :mod:`.dektak` -- Dektak CSV (Vision64 export), its lateral grid rebuilt from the header;
* :mod:`.text` -- numeric text tables: two columns with units from the header or the
  caller, headerless KLA P-series text, or SI metres (the Dektak OPDx ASCII export);
* :mod:`.surfacetopography` -- every other format SurfaceTopography reads (OPDx, x3p, SDF,
  SUR, DATX, ...); areal maps give one row (``row``, default the middle one) along x.

A reader module has ``format`` (its name), ``matches(path, raw) -> bool`` and
``read(path, raw, **options) -> Scan`` (:class:`~.base.Reader`).
"""

from __future__ import annotations

from pathlib import Path

from ...errors import ScanCorrupt, ScanError, ScanNotRecognised
from . import dektak, surfacetopography, text
from .base import Reader, Scan, finish
from .units import parse_unit, unit_factor_mm

__all__ = ["READERS", "Reader", "Scan", "parse_unit", "read_scan", "unit_factor_mm"]

#: the readers, in the order they are tried (SurfaceTopography, the most general, last)
READERS: list[Reader] = [dektak, text, surfacetopography]  # type: ignore[list-item]


def read_scan(
    path: str | Path,
    *,
    x_unit: str | None = None,
    z_unit: str | None = None,
    row: int | None = None,
    z_column: int = 1,
) -> Scan:
    """Read one profilometer line scan.

    Parameters
    ----------
    path : path of the file, as the instrument wrote it
    x_unit, z_unit : units of a text file's columns, when its header does not give them
        (they override a headerless file's convention; a header's units win over neither:
        a disagreement is an error)
    row : row of an areal map to take (along x); default the middle row
    z_column : column of a text file holding z (default 1, the second)

    Raises
    ------
    ScanNotRecognised
        No reader knows the file's format.
    ScanCorrupt
        The file is empty, or in a known format but truncated, damaged or without a usable
        profile (too few points, units that disagree, ...).
    ScanError
        The file cannot be read at all (missing, a folder, no permission).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ScanError(f"{path}: cannot read scan ({e.strerror})") from None
    if not raw.strip():
        raise ScanCorrupt(f"{path}: the file is empty")
    for reader in READERS:
        if reader.matches(path, raw):
            scan = reader.read(path, raw, x_unit=x_unit, z_unit=z_unit, row=row, z_column=z_column)
            return finish(scan)
    raise ScanNotRecognised(
        f"{path}: no reader knows this file (tried {', '.join(r.format for r in READERS)})"
    )
