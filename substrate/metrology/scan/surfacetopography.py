"""Every other format, areal ones included, read by SurfaceTopography (OPDx, x3p, SDF, SUR,
DATX, ...; ``SurfaceTopography.open_topography``). Areal maps give one row along x.

SurfaceTopography finds the format by trying its readers in turn, each skipped when the
file's first bytes rule its format out (``can_read`` gives ``MagicMatch.NO``); when none
opens the file it raises ``CannotDetectFileFormat`` (``UnknownFileFormat`` is only for a
format name it does not have). A failure, to open the file or then to read its heights, is
:class:`ScanCorrupt` when the format is known: a reader's file magic claims the file
(``MagicMatch.YES``), SurfaceTopography calls the file corrupt (``CorruptFile``), or the
caller knows the format; otherwise it is :class:`ScanNotRecognised` (readers without file
magic open many files on a guess: random bytes of 2 n^2 bytes open as an HGT height file).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt, ScanNotRecognised
from .base import Scan
from .units import unit_factor_mm

__all__ = ["format", "matches", "read", "tip_radius_um", "topography"]

format = "surfacetopography"


def _magic(raw: bytes) -> dict[str, str]:
    """SurfaceTopography format name -> what its reader's file magic says of the file:
    "YES", "NO" or "MAYBE" (also for every reader of a version without file magic)."""
    import SurfaceTopography.IO as stio

    buf = raw[: getattr(stio, "MAGIC_BUFFER_SIZE", 512)]
    out = {}
    for reader in stio.readers:
        can_read = getattr(reader, "can_read", None)
        out[reader.format()] = can_read(buf).name if can_read is not None else "MAYBE"
    return out


def matches(path: Path, raw: bytes) -> bool:
    """Whether some SurfaceTopography reader's file magic leaves the file possible."""
    return any(v != "NO" for v in _magic(raw).values())


def topography(path: Path, raw: bytes, *, format_known: bool = False) -> tuple[str, Any]:
    """(format name, topography) as SurfaceTopography reads the file; failures as the module
    says (``format_known``: the caller knows the format, so any failure is ``ScanCorrupt``)."""
    import SurfaceTopography as st
    from SurfaceTopography.Exceptions import CorruptFile

    try:
        reader = st.open_topography(str(path))
        return str(reader.format()), reader.topography()
    except Exception as e:  # noqa: BLE001 (any reader failure is a format error for the user)
        known = (
            format_known
            or isinstance(e, CorruptFile)
            or any(v == "YES" for v in _magic(raw).values())
        )
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise (ScanCorrupt if known else ScanNotRecognised)(
            f"{path}: cannot read as a scan ({type(e).__name__}: {msg})"
        ) from None


def tip_radius_um(info: dict | None) -> float | None:
    """The stylus tip radius a file's metadata gives (um), or None."""
    try:
        tr = info["instrument"]["parameters"]["tip_radius"]  # type: ignore[index]
        return float(tr["value"]) * unit_factor_mm(tr.get("unit") or "um") * 1e3
    except (KeyError, TypeError, ValueError, ScanCorrupt):
        return None


def _check_zip(path: Path) -> None:
    """x3p and other ZIP containers: a cut-off archive gets a clear message."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise ScanCorrupt(f"{path}: the ZIP container is truncated or damaged ({e})") from None
    if bad is not None:
        raise ScanCorrupt(
            f"{path}: member {bad!r} of the ZIP container is damaged (CRC mismatch)"
        )


def read(
    path: Path,
    raw: bytes,
    *,
    x_unit: str | None = None,
    z_unit: str | None = None,
    row: int | None = None,
    **_: Any,
) -> Scan:
    """The line scan, or row ``row`` (default the middle one) of an areal map."""
    if raw.startswith(b"PK\x03\x04"):
        _check_zip(path)
    fmt, t = topography(path, raw)
    unit = t.unit or x_unit
    if unit is None:
        raise ScanCorrupt(f"{path}: the file gives no length unit; pass --x-unit and --z-unit")
    fx = unit_factor_mm(unit)
    fz = fx if z_unit is None else unit_factor_mm(z_unit)
    notes: list[str] = []
    meta: dict[str, Any] = {}
    if t.dim == 1:
        x, h = t.positions_and_heights()
        x = np.asarray(x, float)
        h = np.ma.filled(np.ma.asarray(h, float), np.nan)
    elif t.dim == 2:
        hh = np.ma.filled(np.ma.asarray(t.heights(), float), np.nan)
        nx, ny = hh.shape
        r = ny // 2 if row is None else int(row)
        if not 0 <= r < ny:
            raise ScanCorrupt(
                f"{path}: row={row} must be in 0..{ny - 1} of the {nx} x {ny} map"
            )
        dx = float(t.physical_sizes[0]) / nx
        x = np.arange(nx) * dx
        h = hh[:, r]
        notes.append(f"areal map {nx} x {ny}: row {r} along x (choose another with --row)")
        meta.update(areal_shape=[nx, ny], row=r, pixel_size_mm=[s * fx for s in t.pixel_size])
    else:
        raise ScanCorrupt(f"{path}: {t.dim}-D data is not a profile")
    return Scan(
        x_mm=x * fx,
        z_um=h * (fz * 1e3),
        format=fmt,
        source=str(path),
        tip_radius_um=tip_radius_um(t.info),
        notes=notes,
        meta=meta,
    )
