"""Profilometer scan readers: one line scan, x in mm and z in um, as the instrument wrote it.

Every binary and areal format is read by SurfaceTopography (OPDx, x3p, SDF, SUR, DATX, ...;
``SurfaceTopography.open_topography``). This module adds what it lacks:

* **Dektak CSV** (Vision64 export): SurfaceTopography reads the heights, units and stylus
  radius, but takes the lateral column as written, rounded to 0.1 um while the true step
  is e.g. 0.15625 um. Here x is rebuilt on the uniform grid ``Length / points`` and checked
  against the header's ``Resolution`` and against the rounded column, which also catches a
  file that lost lines (truncated at a line break).
* **Two-column text** (x, z): units from the header (``x [mm]; z [µm]``, ``Lateral um``,
  ``x_mm,z_um``) or from the caller; tab, comma, semicolon or blank separated; decimal
  commas. SurfaceTopography's text reader splits ``0,5;1,25`` into four numbers and
  reports no units for a headerless file.
* **Headerless text**: KLA P-series text (x in mm, z in um), or SI metres (the Dektak OPDx
  ASCII export) when every value is that small; anything else needs explicit units.

Areal maps give one row (``row``, default the middle one) along x.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScanCorrupt, ScanError, ScanNotRecognised

log = logging.getLogger(__name__)

__all__ = ["Scan", "read_scan", "unit_factor_mm", "parse_unit"]

#: length units -> mm
_UNIT_MM = {
    "m": 1e3,
    "mm": 1.0,
    "um": 1e-3,
    "nm": 1e-6,
    "a": 1e-7,
    "pm": 1e-9,
    "cm": 10.0,
    "in": 25.4,
    "mil": 25.4e-3,
}
_UNIT_WORDS = {
    "meter": "m",
    "metre": "m",
    "meters": "m",
    "metres": "m",
    "millimeter": "mm",
    "millimetre": "mm",
    "millimeters": "mm",
    "millimetres": "mm",
    "micrometer": "um",
    "micrometre": "um",
    "micrometers": "um",
    "micrometres": "um",
    "micron": "um",
    "microns": "um",
    "µm": "um",
    "μm": "um",
    "mum": "um",
    "nanometer": "nm",
    "nanometre": "nm",
    "nanometers": "nm",
    "nanometres": "nm",
    "angstrom": "a",
    "angstroms": "a",
    "å": "a",
    "kå": "ka",
    "inch": "in",
    "inches": "in",
}
_UNIT_MM["ka"] = 1e-4
#: KLA P-series profilers scan at most 200 mm; a headerless x span beyond this is not mm
MAX_STYLUS_SCAN_MM = 210.0
#: headerless values this small (|x| span < 0.1, |z| < 1e-3) can only be SI metres
SI_MAX_SPAN, SI_MAX_Z = 0.1, 1e-3
#: rounded lateral column vs rebuilt grid: allowed misfit (samples) beyond its rounding
LATERAL_MISFIT_STEPS = 0.25
#: relative disagreement of Length/points and the column's slope that means missing points
LATERAL_SLOPE_REL = 0.25  # of one point in the whole scan


def parse_unit(text: str | None) -> str | None:
    """Normalised unit key ('m', 'mm', 'um', 'nm', 'a', ...) of a unit string, or None."""
    if text is None:
        return None
    t = text.strip().strip("[]()").strip().lower().replace("μ", "µ")
    if t in _UNIT_MM:
        return t
    t2 = t.replace("µ", "u")
    if t2 in _UNIT_MM:
        return t2
    return _UNIT_WORDS.get(t) or _UNIT_WORDS.get(t2)


def unit_factor_mm(unit: str) -> float:
    """Millimetres per ``unit``."""
    key = parse_unit(unit)
    if key is None:
        raise ScanCorrupt(
            f"unit={unit!r} must be a length unit ({', '.join(sorted(_UNIT_MM))})"
        )
    return _UNIT_MM[key]


@dataclass(eq=False)
class Scan:
    """One line scan: positions ``x_mm`` (increasing) and heights ``z_um`` (finite)."""

    x_mm: np.ndarray
    z_um: np.ndarray
    format: str
    source: str
    tip_radius_um: float | None = None
    notes: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def points(self) -> int:
        return len(self.x_mm)

    @property
    def length_mm(self) -> float:
        return float(self.x_mm[-1] - self.x_mm[0]) if len(self.x_mm) > 1 else 0.0

    @property
    def step_mm(self) -> float:
        return float(np.median(np.diff(self.x_mm))) if len(self.x_mm) > 1 else 0.0

    @property
    def is_uniform(self) -> bool:
        d = np.diff(self.x_mm)
        return bool(len(d) and np.max(np.abs(d - np.median(d))) <= 1e-6 * abs(np.median(d)))

    def summary(self) -> dict[str, Any]:
        return {
            "format": self.format,
            "source": self.source,
            "points": self.points,
            "length_mm": self.length_mm,
            "step_mm": self.step_mm,
            "uniform": self.is_uniform,
            "tip_radius_um": self.tip_radius_um,
            "notes": list(self.notes),
        }


# -- entry point --------------------------------------------------------------------------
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
    ScanCorrupt
        The file is missing, empty, truncated, or in no format we can read.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ScanError(f"{path}: cannot read scan ({e.strerror})") from None
    if not raw.strip():
        raise ScanCorrupt(f"{path}: the file is empty")
    if raw.startswith(b"PK\x03\x04"):
        _check_zip(path)
    if raw.startswith(b"Scan Parameters"):
        if not raw.endswith((b"\n", b"\r")):
            tail = raw.rstrip().rsplit(b"\n", 1)[-1].decode("latin-1").strip()
            raise ScanCorrupt(
                f"{path}: the last line {tail!r} is incomplete: the file is truncated"
            )
        scan = _read_dektak_csv(path, raw)
    else:
        text = _decode_text(raw)
        table = _numeric_table(text, path) if text is not None else None
        if table is not None:
            scan = _scan_from_table(path, table, x_unit, z_unit, z_column)
        else:
            scan = _read_with_surfacetopography(path, x_unit, z_unit, row)
    return _finish(scan)


def _check_zip(path: Path) -> None:
    """x3p and other ZIP containers: a cut-off archive gets a clear message."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise ScanCorrupt(f"{path}: the ZIP container is truncated or damaged ({e})") from None
    if bad is not None:
        raise ScanCorrupt(
            f"{path}: member {bad!r} of the ZIP container is damaged (CRC mismatch)"
        )


def _finish(scan: Scan) -> Scan:
    x, z = np.asarray(scan.x_mm, float), np.asarray(scan.z_um, float)
    ok = np.isfinite(x) & np.isfinite(z)
    if not ok.all():
        scan.notes.append(f"{int((~ok).sum())} undefined points (dropouts) left out")
        x, z = x[ok], z[ok]
    if len(x) < 3:
        raise ScanCorrupt(f"{scan.source}: only {len(x)} valid points; a line scan needs more")
    if np.any(np.diff(x) < 0):
        order = np.argsort(x, kind="stable")
        x, z = x[order], z[order]
        scan.notes.append("points sorted by x (the file ran backwards or re-entered)")
    if np.any(np.diff(x) == 0):
        raise ScanCorrupt(
            f"{scan.source}: repeated x positions; a profile must advance along x"
        )
    scan.x_mm, scan.z_um = x, z
    return scan


# -- Dektak CSV ---------------------------------------------------------------------------
_NUM_UNIT = re.compile(r"^\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*([^\s/,]+)?")


def _decimals(s: str) -> int:
    s = s.strip()
    return len(s.split(".", 1)[1]) if "." in s else 0


def _read_dektak_csv(path: Path, raw: bytes) -> Scan:
    """Dektak Vision64 CSV: heights via SurfaceTopography, x rebuilt from Length/points."""
    _, t = _st_topography(path)
    if t.dim != 1:
        raise ScanCorrupt(f"{path}: a Dektak CSV with {t.dim}-D data is not a line scan")
    unit = t.unit
    z_um = np.asarray(t.heights(), float) * (unit_factor_mm(unit) * 1e3)
    meta = (t.info or {}).get("raw_metadata", {})
    n = len(z_um)
    # the lateral column as written, for its rounding and as a check of the grid
    text = raw.decode("latin-1").replace("\r", "\n")
    m = re.search(r"\nScan Data\n+[^\n]*\n", text)
    col_txt = []
    if m:
        for ln in text[m.end() :].split("\n"):
            if ln.strip():
                col_txt.append(ln.split(",")[0])
    col_txt = col_txt[:n]
    col = np.array([float(v) for v in col_txt]) if len(col_txt) == n else None
    col_unit = parse_unit(_dektak_column_unit(text)) or parse_unit(unit)
    notes: list[str] = []
    length = _num_with_unit(meta.get("Length"))
    reso = _num_with_unit(meta.get("Resolution"))
    if col is None:
        raise ScanCorrupt(f"{path}: cannot find the lateral column of the Dektak scan data")
    col_mm = col * _UNIT_MM[col_unit or "um"]
    quantum_mm = (
        10.0 ** -max(_decimals(v) for v in col_txt[: min(n, 200)]) * _UNIT_MM[col_unit or "um"]
    )
    i = np.arange(n)
    slope, icpt = np.polyfit(i, col_mm, 1)
    if length is not None:
        length_mm = length[0] * unit_factor_mm(length[1] or "um")
        step_mm = length_mm / n
        if abs(step_mm - slope) > LATERAL_SLOPE_REL / n * step_mm:
            expected = round(length_mm / slope)
            raise ScanCorrupt(
                f"{path}: {n} points over the header's Length {meta.get('Length')} make "
                f"{step_mm * 1e3:.6g} um/sample, but the lateral column advances "
                f"{slope * 1e3:.6g} um/sample: the file is truncated or edited "
                f"(the header implies {expected} points)"
            )
        if reso is not None:
            reso_mm = reso[0] * unit_factor_mm(reso[1] or "um")
            half = (
                0.5
                * 10.0 ** -_decimals(str(meta.get("Resolution")).split()[0])
                * unit_factor_mm(reso[1] or "um")
            )
            if abs(step_mm - reso_mm) > half * 1.001:
                raise ScanCorrupt(
                    f"{path}: Length/points = {step_mm * 1e3:.6g} um/sample disagrees with the "
                    f"header's Resolution {meta.get('Resolution')}: truncated or edited"
                )
        notes.append(
            f"lateral grid rebuilt from the header: Length {meta.get('Length')} / {n} points = "
            f"{step_mm * 1e3:.6g} um/sample (the column is rounded to {quantum_mm * 1e3:g} um)"
        )
        x0 = col_mm[0]
    else:
        step_mm, x0 = slope, icpt
        notes.append(
            f"lateral grid from a fit to the rounded column: {step_mm * 1e3:.6g} um/sample"
        )
    x_mm = x0 + i * step_mm
    misfit = np.max(np.abs(col_mm - x_mm))
    if misfit > 0.5 * quantum_mm + LATERAL_MISFIT_STEPS * step_mm:
        k = int(
            np.argmax(np.abs(col_mm - x_mm) > 0.5 * quantum_mm + LATERAL_MISFIT_STEPS * step_mm)
        )
        raise ScanCorrupt(
            f"{path}: the lateral column leaves the uniform grid by {misfit * 1e3:.3g} um "
            "near point "
            f"{k} (x = {col_txt[k]}): points are missing"
        )
    tip = _tip_radius_um(t.info)
    return Scan(
        x_mm=x_mm,
        z_um=z_um,
        format="dektak-csv",
        source=str(path),
        tip_radius_um=tip,
        notes=notes,
        meta={"raw_metadata": meta},
    )


def _dektak_column_unit(text: str) -> str | None:
    m = re.search(r"\nScan Data\n+([^\n]*)\n", text)
    if not m:
        return None
    first = m.group(1).split(",")[0].split()
    return first[-1] if len(first) > 1 else None


def _num_with_unit(v: Any) -> tuple[float, str | None] | None:
    if v is None:
        return None
    m = _NUM_UNIT.match(str(v))
    if not m:
        return None
    return float(m.group(1)), m.group(2)


def _tip_radius_um(info: dict | None) -> float | None:
    try:
        tr = info["instrument"]["parameters"]["tip_radius"]  # type: ignore[index]
        return float(tr["value"]) * unit_factor_mm(tr.get("unit") or "um") * 1e3
    except (KeyError, TypeError, ValueError, ScanCorrupt):
        return None


# -- SurfaceTopography ------------------------------------------------------------------
def _st_topography(path: Path):
    """(format name, topography) read by SurfaceTopography; any failure is a ScanCorrupt."""
    try:
        import SurfaceTopography as st

        reader = st.open_topography(str(path))
        return str(reader.format()), reader.topography()
    except Exception as e:  # noqa: BLE001 (any reader failure is a format error for the user)
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ScanNotRecognised(
            f"{path}: cannot read as a scan ({type(e).__name__}: {msg})"
        ) from None


def _read_with_surfacetopography(
    path: Path, x_unit: str | None, z_unit: str | None, row: int | None
) -> Scan:
    fmt, t = _st_topography(path)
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
        tip_radius_um=_tip_radius_um(t.info),
        notes=notes,
        meta=meta,
    )


# -- text -------------------------------------------------------------------------------
def _decode_text(raw: bytes) -> str | None:
    """The file as text, or None when it is binary."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError:
            return None
    head = raw[:4096]
    if b"\x00" in head:
        return None
    for enc in ("utf-8-sig", "latin-1"):
        try:
            text = raw.decode(enc)
        except UnicodeDecodeError:
            continue
        ctrl = sum(1 for ch in text[:4096] if ord(ch) < 32 and ch not in "\r\n\t\f")
        return text if ctrl == 0 else None
    return None


_NUM = r"[-+]?(?:\d+(?:[.,]\d*)?|[.,]\d+)(?:[eE][-+]?\d+)?"
_BLANK_DECIMAL_COMMA = re.compile(rf"^\s*{_NUM}(?:\s+{_NUM})+\s*$")


@dataclass
class _Table:
    columns: list[np.ndarray]
    header: list[str]  # non-numeric lines before the data (comments included)
    names: list[str]  # column names from the last header line, if it splits like the data
    sep: str
    decimal_comma: bool
    rows: int


def _split(line: str, sep: str | None, decimal_comma: bool) -> list[str]:
    parts = line.split(sep) if sep else line.split()
    parts = [p.strip() for p in parts]
    while parts and parts[-1] == "":
        parts.pop()  # trailing separators (Dektak writes ",,")
    if decimal_comma:
        parts = [p.replace(",", ".") for p in parts]
    return parts


def _convention(line: str) -> tuple[str | None, bool]:
    """(separator, decimal comma) of the first data line; the separator then holds for all."""
    if ";" in line:
        return ";", True
    if "\t" in line:
        return "\t", True
    if "," in line:
        if "." not in line and _BLANK_DECIMAL_COMMA.match(line) and len(line.split()) >= 2:
            return None, True
        return ",", False
    return None, False


def _decimal_comma(line: str, sep: str | None) -> bool:
    """With a semicolon, tab or blank separator a comma can only be a decimal comma."""
    return sep != "," and "," in line


def _as_float(s: str) -> float | None:
    if s.lower() in ("nan", "-nan", "+nan", "", "-", "--", "*", "n/a", "na", "invalid"):
        return math.nan
    try:
        return float(s)
    except ValueError:
        return None


def _numeric_fields(line: str, sep: str | None, dc: bool) -> list[float] | None:
    parts = _split(line, sep, dc)
    if len(parts) < 2:
        return None
    vals = [_as_float(p) for p in parts]
    if any(v is None for v in vals) or not math.isfinite(vals[0]):  # type: ignore[arg-type]
        return None
    return vals  # type: ignore[return-value]


def _numeric_table(text: str, path: Path) -> _Table | None:
    """Parse a text file of 2 (or 3, when named) numeric columns; None if it is not one."""
    lines = re.split(r"\r\n|\r|\n", text)
    ends_with_newline = text.endswith(("\n", "\r"))
    while lines and not lines[-1].strip():
        lines.pop()
    header: list[str] = []
    data: list[list[float]] = []
    data_lines: list[str] = []
    conv: tuple[str | None, bool] | None = None
    footer_from: int | None = None
    interrupted: int | None = None
    dc_any = False
    for k, ln in enumerate(lines):
        s = ln.strip()
        if not s:
            continue
        if s.startswith(("#", "//", "%", ";")) and conv is None:
            header.append(s)
            continue
        if s.startswith("#"):
            continue
        c = _convention(s) if conv is None else (conv[0], _decimal_comma(s, conv[0]))
        vals = _numeric_fields(s, *c)
        if vals is None:
            if conv is None:
                header.append(s)
                if len(header) > 200:
                    return None
                continue
            footer_from = footer_from if footer_from is not None else k
            continue
        if footer_from is not None and interrupted is None:
            interrupted = footer_from
        if conv is None:
            conv = c
        dc_any = dc_any or c[1]
        data.append(vals)
        data_lines.append(ln.rstrip("\n"))
    if conv is None or not data:
        return None
    widths = [len(v) for v in data]
    ncol = max(set(widths), key=widths.count)
    names = _column_names(header, conv, ncol)
    if ncol > 3 or (ncol == 3 and not names):
        return None  # a height matrix or an x, y, z map: SurfaceTopography's job
    if len(data) < 3:
        return None
    tail = lines[-1].strip()
    if footer_from == len(lines) - 1 and not ends_with_newline and re.match(r"[-+]?\.?\d", tail):
        raise ScanCorrupt(
            f"{path}: the last line {tail!r} is incomplete: the file is truncated"
        )
    if interrupted is not None:
        raise ScanCorrupt(
            f"{path}: line {interrupted + 1} ({lines[interrupted].strip()[:40]!r}) "
            "interrupts the data"
        )
    # a truncated last line: fewer fields, or a number cut short where the column is
    # written in one fixed format (e.g. 1.2345678e-05)
    if not ends_with_newline and (widths[-1] < ncol or _cut_short(data_lines, conv)):
        raise ScanCorrupt(
            f"{path}: the last line {data_lines[-1].strip()!r} is incomplete: the file is truncated"
        )
    bad = [i for i, w in enumerate(widths) if w != ncol]
    if bad:
        i = bad[0]
        raise ScanCorrupt(
            f"{path}: data line {i + 1} has {widths[i]} columns, the others {ncol}"
            + ("; the file is truncated" if i == len(widths) - 1 else "")
        )
    cols = [np.array([row[j] for row in data], float) for j in range(ncol)]
    return _Table(cols, header, names, conv[0] or " ", dc_any, len(data))


def _number_style(field: str) -> tuple[str, int]:
    """('e', exponent digits) or ('f', decimals): what a writer keeps fixed within a column."""
    f = field.lower()
    if "e" in f:
        return "e", len(f.split("e", 1)[1].lstrip("+-"))
    return "f", len(f.split(".", 1)[1]) if "." in f else 0


def _cut_short(data_lines: list[str], conv: tuple[str | None, bool]) -> bool:
    """Whether the last line has a number cut short of the one style its column is written in."""
    rows = [_split(s, conv[0], False) for s in data_lines[-200:]]
    last, body = rows[-1], rows[:-1]
    if not body:
        return False
    for j, f in enumerate(last):
        styles = [_number_style(r[j]) for r in body if len(r) > j]
        common = max(set(styles), key=styles.count)
        if styles.count(common) >= 0.9 * len(styles) and _number_style(f) != common:
            return True
    return False


def _column_names(header: list[str], conv: tuple[str | None, bool], ncol: int) -> list[str]:
    """Names of the columns from the last header line, if it splits into ``ncol`` of them."""
    for h in reversed(header):
        s = h.lstrip("#").strip()
        if not s:
            continue
        if conv[0] is not None:
            tries = [s.split(conv[0])]
        else:  # blank-separated: names may hold single blanks ("Height [um]")
            tries = [re.split(r"\s{2,}|\t", s), re.split(r"\s+(?![\[(])", s), re.split(r"[;,]", s)]
        for parts in tries:
            parts = [p.strip() for p in parts if p.strip()]
            if len(parts) == ncol and ":" not in parts[0]:
                return parts
        return []
    return []


_UNIT_IN_NAME = re.compile(
    r"[\[\(]\s*([^\]\)]+?)\s*[\]\)]"  # x [mm], Height (µm)
    r"|(?:^|[_\s/])([A-Za-zµμÅ]+)\s*$"  # x_mm, Lateral um, z/um
)


def _unit_from_name(name: str) -> str | None:
    m = _UNIT_IN_NAME.search(name)
    if not m:
        return None
    return parse_unit(m.group(1) or m.group(2))


def _units_from_comments(header: list[str]) -> tuple[str | None, str | None]:
    xu = zu = None
    for h in header:
        m = re.match(r"#?\s*(lateral|x)[ _-]*units?\s*[:=]\s*(\S+)", h, re.I)
        if m:
            xu = parse_unit(m.group(2))
        m = re.match(r"#?\s*(value|height|z)[ _-]*units?\s*[:=]\s*(\S+)", h, re.I)
        if m:
            zu = parse_unit(m.group(2))
    return xu, zu


def _scan_from_table(
    path: Path, tab: _Table, x_unit: str | None, z_unit: str | None, z_column: int
) -> Scan:
    ncol = len(tab.columns)
    if not 1 <= z_column < ncol:
        raise ScanCorrupt(f"{path}: z_column={z_column} must be in 1..{ncol - 1}")
    x, z = tab.columns[0], tab.columns[z_column]
    hx = hz = None
    if len(tab.names) == ncol:
        hx, hz = _unit_from_name(tab.names[0]), _unit_from_name(tab.names[z_column])
    if hx is None or hz is None:
        cx, cz = _units_from_comments(tab.header)
        hx, hz = hx or cx, hz or cz
    ox, oz = parse_unit(x_unit) if x_unit else None, parse_unit(z_unit) if z_unit else None
    if x_unit and ox is None:
        unit_factor_mm(x_unit)  # raises with the rule
    if z_unit and oz is None:
        unit_factor_mm(z_unit)
    notes = []
    sep = {";": "semicolon", ",": "comma", "\t": "tab", " ": "blank"}[tab.sep]
    style = f"{sep}-separated" + (", decimal commas" if tab.decimal_comma else "")
    for what, h, o in (("x", hx, ox), ("z", hz, oz)):
        if h and o and h != o:
            raise ScanCorrupt(f"{path}: the header gives {what} in {h} but the option says {o}")
    real_header = [h for h in tab.header if h.strip("#").strip()]
    if (hx or ox) and (hz or oz):
        ux, uz = hx or ox, hz or oz
        fmt = "text"
    elif real_header and not (ox and oz):
        raise ScanCorrupt(
            f"{path}: cannot tell the units of the columns from the header "
            f"{real_header[-1][:60]!r}; pass --x-unit and --z-unit"
        )
    else:
        span = float(np.nanmax(x) - np.nanmin(x))
        zmax = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 0.0
        if ox or oz:
            ux, uz = ox or "mm", oz or "um"
            fmt = "text"
        elif span < SI_MAX_SPAN and zmax < SI_MAX_Z:
            ux, uz = "m", "m"
            fmt = "text-si"
            notes.append(
                "headerless text with SI-sized values: read as metres (Dektak OPDx ASCII export)"
            )
        elif span <= MAX_STYLUS_SCAN_MM:
            ux, uz = "mm", "um"
            fmt = "kla-text"
            notes.append("headerless text: read as KLA P-series text (x in mm, z in um)")
        else:
            raise ScanCorrupt(
                f"{path}: headerless text whose x spans {span:g}: neither metres nor a KLA "
                f"P-series scan in mm (at most {MAX_STYLUS_SCAN_MM:g}); pass --x-unit and --z-unit"
            )
    notes.append(f"text: {tab.rows} rows, {style}, x in {ux}, z in {uz}")
    return Scan(
        x_mm=x * _UNIT_MM[ux],
        z_um=z * (_UNIT_MM[uz] * 1e3),
        format=fmt,
        source=str(path),
        notes=notes,
        meta={"columns": tab.names, "x_unit": ux, "z_unit": uz},
    )
