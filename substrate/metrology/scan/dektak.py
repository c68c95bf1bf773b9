"""Dektak CSV (Vision64 export).

SurfaceTopography reads the heights, units and stylus radius, but takes the lateral column
as written, rounded to 0.1 um while the true step is e.g. 0.15625 um. Here x is rebuilt on
the uniform grid ``Length / points`` and checked against the header's ``Resolution`` and
against the rounded column, which also catches a file that lost lines (truncated at a line
break).

Where the scan ran: ``Location`` (the stage position of the first point) is read, but the
Vision64 export writes no scan direction (the real file in ``tests/data`` has none, and
SurfaceTopography's reader of this format reads none). A direction is taken only from a
header field that states it (:data:`DIRECTION_KEYS`: an angle from the stage's +x axis, in
deg unless a unit says rad, or an axis ``+X``, ``-Y``, ...); without one a Location does not
place the line (it says where the line starts, not where it goes), the scan carries no
``start_mm``/``direction`` and a note says to give ``--line`` to combine crossing lines.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt
from ...model.limits import show
from .base import HEAD_BYTES, Scan, read_bytes
from .surfacetopography import tip_radius_um, topography
from .units import parse_unit, unit_factor_mm

__all__ = ["format", "matches", "read"]

format = "dektak-csv"
#: a text table: looked at past the first bytes when its header is long
reads_text = True

#: rounded lateral column vs rebuilt grid: allowed misfit (samples) beyond its rounding
LATERAL_MISFIT_STEPS = 0.25
#: relative disagreement of Length/points and the column's slope that means missing points
LATERAL_SLOPE_REL = 0.25  # of one point in the whole scan

_NUM_UNIT = re.compile(r"^\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*([^\s/,]+)?")
#: header fields that state the scan direction (case and spacing ignored), first found wins
DIRECTION_KEYS = ("scan angle", "scan direction", "direction", "angle")
_AXES = {"+x": 0.0, "x": 0.0, "x+": 0.0, "-x": 180.0, "x-": 180.0,
         "+y": 90.0, "y": 90.0, "y+": 90.0, "-y": 270.0, "y-": 270.0}
_SCAN_DATA = re.compile(r"\nScan Data\n+([^\n]*)\n")


def matches(path: Path, raw: bytes) -> bool:
    """A Vision64 CSV starts with its ``Scan Parameters`` block."""
    return raw.startswith(b"Scan Parameters")


def read(path: Path, raw: bytes, **_: Any) -> Scan:
    """Heights via SurfaceTopography, x rebuilt from Length/points (no options apply)."""
    raw = read_bytes(path) if len(raw) >= HEAD_BYTES else raw
    if not raw.endswith((b"\n", b"\r")):
        tail = raw.rstrip().rsplit(b"\n", 1)[-1].decode("latin-1").strip()
        raise ScanCorrupt(
            f"{path}: the last line {show(tail, 40)} is incomplete: the file is truncated"
        )
    _, t = topography(path, raw, format_known=True)
    if t.dim != 1:
        raise ScanCorrupt(f"{path}: a Dektak CSV with {t.dim}-D data is not a line scan")
    z_um = np.asarray(t.heights(), float) * (unit_factor_mm(t.unit) * 1e3)
    meta = (t.info or {}).get("raw_metadata", {})
    n = len(z_um)
    # the lateral column as written, for its rounding and as a check of the grid
    text = raw.decode("latin-1").replace("\r", "\n")
    col_txt, col_all = _lateral_column(text)
    col_unit = parse_unit(_column_unit(text)) or parse_unit(t.unit)
    if col_all is None or len(col_all) < n or not col_txt:
        raise ScanCorrupt(f"{path}: cannot find the lateral column of the Dektak scan data")
    f_col = unit_factor_mm(col_unit or "um")
    col_mm = col_all[:n] * f_col
    quantum_mm = 10.0 ** -max(_decimals(v) for v in col_txt[: min(n, 200)]) * f_col
    x_mm, step_mm, note = _grid(path, meta, col_mm, quantum_mm)
    _check_grid(path, col_mm, col_txt, x_mm, step_mm, quantum_mm)
    start = _location_mm(meta.get("Location"))
    direction, said = _direction(path, meta)
    notes = [note]
    if start is not None and direction is None:
        notes.append(
            f"Location {start[0]:g}, {start[1]:g} mm (the stage position of the first point) "
            "read, but the file states no scan direction: the line is not placed; give --line "
            "X0 Y0 X1 Y1 to combine crossing lines")
    elif start is not None:
        notes.append(f"placed on the stage from the header: Location {start[0]:g}, "
                     f"{start[1]:g} mm, {said}")
    placed = start is not None and direction is not None
    return Scan(
        x_mm=x_mm,
        z_um=z_um,
        format=format,
        source=str(path),
        tip_radius_um=tip_radius_um(t.info),
        notes=notes,
        meta={"raw_metadata": meta, "location_mm": list(start) if start else None,
              "direction_from": said},
        start_mm=start if placed else None,
        direction=direction if placed else None,
    )


def _direction(path: Path, meta: dict[str, Any]) -> tuple[tuple[float, float] | None,
                                                           str | None]:
    """(unit direction on the stage, the header field it came from) or (None, None); a
    field that names the direction but cannot be read is ScanCorrupt."""
    keys = {" ".join(str(k).lower().split()): k for k in meta}
    for want in DIRECTION_KEYS:
        if want not in keys:
            continue
        raw = str(meta[keys[want]]).strip()
        v = raw.lower().replace(" ", "")
        if v in _AXES:
            deg = _AXES[v]
        else:
            m = _NUM_UNIT.match(raw)
            unit = (m.group(2) or "deg").lower() if m else ""
            if not m or unit not in ("deg", "\xb0", "degrees", "rad", "radians"):
                raise ScanCorrupt(
                    f"{path}: the header's {keys[want]},{show(raw, 30)} is no scan direction "
                    "(an angle in deg or rad, or an axis +X, -X, +Y, -Y)")
            deg = float(m.group(1)) * (180 / math.pi if unit.startswith("rad") else 1.0)
        if not math.isfinite(deg):
            raise ScanCorrupt(f"{path}: the header's {keys[want]},{show(raw, 30)} is not finite")
        th = math.radians(deg)
        c, s = math.cos(th), math.sin(th)
        c, s = (0.0 if abs(c) < 1e-15 else c), (0.0 if abs(s) < 1e-15 else s)
        return (c, s), f"{keys[want]},{raw}"
    return None, None


def _grid(
    path: Path, meta: dict[str, Any], col_mm: np.ndarray, quantum_mm: float
) -> tuple[np.ndarray, float, str]:
    """The uniform lateral grid (x, step, how it was found; mm): from the header's Length
    when it gives one, checked against the column's slope and the header's Resolution;
    else a fit to the column."""
    n = len(col_mm)
    i = np.arange(n)
    slope, icpt = np.polyfit(i, col_mm, 1)
    length = _num_with_unit(meta.get("Length"))
    if length is None:
        note = f"lateral grid from a fit to the rounded column: {slope * 1e3:.6g} um/sample"
        return icpt + i * slope, slope, note
    length_mm = length[0] * unit_factor_mm(length[1] or "um")
    step_mm = length_mm / n
    if abs(step_mm - slope) > LATERAL_SLOPE_REL / n * step_mm:
        raise ScanCorrupt(
            f"{path}: {n} points over the header's Length {meta.get('Length')} make "
            f"{step_mm * 1e3:.6g} um/sample, but the lateral column advances "
            f"{slope * 1e3:.6g} um/sample: the file is truncated or edited "
            f"(the header implies {round(length_mm / slope)} points)"
        )
    reso = _num_with_unit(meta.get("Resolution"))
    if reso is not None:
        f_reso = unit_factor_mm(reso[1] or "um")
        half = 0.5 * 10.0 ** -_decimals(str(meta.get("Resolution")).split()[0]) * f_reso
        if abs(step_mm - reso[0] * f_reso) > half * 1.001:
            raise ScanCorrupt(
                f"{path}: Length/points = {step_mm * 1e3:.6g} um/sample disagrees with the "
                f"header's Resolution {meta.get('Resolution')}: truncated or edited"
            )
    note = (
        f"lateral grid rebuilt from the header: Length {meta.get('Length')} / {n} points = "
        f"{step_mm * 1e3:.6g} um/sample (the column is rounded to {quantum_mm * 1e3:g} um)"
    )
    return col_mm[0] + i * step_mm, step_mm, note


def _check_grid(
    path: Path,
    col_mm: np.ndarray,
    col_txt: list[str],
    x_mm: np.ndarray,
    step_mm: float,
    quantum_mm: float,
) -> None:
    """The rounded column must stay on the grid to its rounding: else points are missing."""
    off = np.abs(col_mm - x_mm)
    allowed = 0.5 * quantum_mm + LATERAL_MISFIT_STEPS * step_mm
    if off.max() > allowed:
        k = int(np.argmax(off > allowed))
        raise ScanCorrupt(
            f"{path}: the lateral column leaves the uniform grid by {off.max() * 1e3:.3g} um "
            f"near point {k} (x = {col_mm[k] * 1e3:.6g} um): points are missing"
        )


def _lateral_column(text: str) -> tuple[list[str], np.ndarray | None]:
    """(the first lines' lateral fields as written, the whole lateral column) after the
    ``Scan Data`` block's column names (``text`` with line breaks made ``\\n``)."""
    m = _SCAN_DATA.search(text)
    if not m:
        return [], None
    block = text[m.end() :]
    first = [ln.split(",")[0] for ln in block[:20000].split("\n") if ln.strip()]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            col = np.loadtxt(io.StringIO(block), delimiter=",", usecols=(0,), ndmin=1)
    except ValueError:
        return first, None
    return first, col


def _location_mm(v: Any) -> tuple[float, float] | None:
    """The stage position of the scan's start (``Location,0.0 um, 0.0 um``), mm."""
    if v is None:
        return None
    parts = [p.strip() for p in str(v).split(",")]
    if len(parts) != 2:
        return None
    got = [_num_with_unit(p) for p in parts]
    if any(g is None for g in got):
        return None
    try:
        return tuple(g[0] * unit_factor_mm(g[1] or "um") for g in got)  # type: ignore[return-value,index]
    except ScanCorrupt:
        return None


def _column_unit(text: str) -> str | None:
    """Unit of the lateral column from its name (``Lateral um``)."""
    m = _SCAN_DATA.search(text)
    if not m:
        return None
    first = m.group(1).split(",")[0].split()
    return first[-1] if len(first) > 1 else None


def _decimals(s: str) -> int:
    s = s.strip()
    return len(s.split(".", 1)[1]) if "." in s else 0


def _num_with_unit(v: Any) -> tuple[float, str | None] | None:
    if v is None:
        return None
    m = _NUM_UNIT.match(str(v))
    if not m:
        return None
    return float(m.group(1)), m.group(2)
