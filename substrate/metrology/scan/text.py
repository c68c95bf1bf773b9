"""Numeric text tables: two columns (x, z), or three when named.

* Units from the header (``x [mm]; z [µm]``, ``Lateral um``, ``x_mm,z_um``) or from the
  caller; tab, comma, semicolon or blank separated; decimal commas. SurfaceTopography's
  text reader splits ``0,5;1,25`` into four numbers and reports no units for a headerless
  file.
* Headerless text: KLA P-series text (x in mm, z in um), or SI metres (the Dektak OPDx
  ASCII export) when every value is that small; anything else needs explicit units.

Other text (a height matrix, an x, y, z map) is not a table here: SurfaceTopography reads it.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt, ScanNotRecognised
from .base import Scan
from .units import parse_unit, unit_factor_mm

__all__ = ["format", "matches", "read"]

format = "text"

#: KLA P-series profilers scan at most 200 mm; a headerless x span beyond this is not mm
MAX_STYLUS_SCAN_MM = 210.0
#: headerless values this small (|x| span < 0.1, |z| < 1e-3) can only be SI metres
SI_MAX_SPAN, SI_MAX_Z = 0.1, 1e-3


def matches(path: Path, raw: bytes) -> bool:
    """Whether the file is text holding a table of 2 numeric columns (3 when named)."""
    return _parse_raw(raw) is not None


def read(
    path: Path,
    raw: bytes,
    *,
    x_unit: str | None = None,
    z_unit: str | None = None,
    z_column: int = 1,
    **_: Any,
) -> Scan:
    """The table's x and z columns; ``x_unit``, ``z_unit`` when the header gives none."""
    parsed = _parse_raw(raw)
    if parsed is None:
        raise ScanNotRecognised(f"{path}: not a table of numeric columns")
    return _scan_from_table(path, _complete_table(parsed, path), x_unit, z_unit, z_column)


@functools.lru_cache(maxsize=1)
def _parse_raw(raw: bytes) -> _Parsed | None:
    """The file parsed as a table, or None; kept for the ``read`` after ``matches``."""
    text = _decode_text(raw)
    return _parse(text) if text is not None else None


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


@dataclass(frozen=True)
class _Parsed:
    """A text file read as a numeric table, before it is checked for being complete."""

    lines: list[str]  # the file's lines, trailing blank ones left out
    ends_with_newline: bool
    header: list[str]
    data: list[list[float]]
    data_lines: list[str]
    conv: tuple[str | None, bool]  # separator, decimal comma
    decimal_comma: bool  # on any line
    footer_from: int | None  # first non-numeric line after the data started
    interrupted: int | None  # ... when data lines follow it
    widths: list[int]
    ncol: int
    names: list[str]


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


def _parse(text: str) -> _Parsed | None:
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
    return _Parsed(
        lines, ends_with_newline, header, data, data_lines, conv, dc_any, footer_from,
        interrupted, widths, ncol, names,
    )


def _complete_table(t: _Parsed, path: Path) -> _Table:
    """The columns, once the table is known complete: not truncated, not interrupted."""
    lines, ncol, widths = t.lines, t.ncol, t.widths
    tail = lines[-1].strip()
    if (
        t.footer_from == len(lines) - 1
        and not t.ends_with_newline
        and re.match(r"[-+]?\.?\d", tail)
    ):
        raise ScanCorrupt(
            f"{path}: the last line {tail!r} is incomplete: the file is truncated"
        )
    if t.interrupted is not None:
        raise ScanCorrupt(
            f"{path}: line {t.interrupted + 1} ({lines[t.interrupted].strip()[:40]!r}) "
            "interrupts the data"
        )
    # a truncated last line: fewer fields, or a number cut short where the column is
    # written in one fixed format (e.g. 1.2345678e-05)
    if not t.ends_with_newline and (widths[-1] < ncol or _cut_short(t.data_lines, t.conv)):
        raise ScanCorrupt(
            f"{path}: the last line {t.data_lines[-1].strip()!r} is incomplete: "
            "the file is truncated"
        )
    bad = [i for i, w in enumerate(widths) if w != ncol]
    if bad:
        i = bad[0]
        raise ScanCorrupt(
            f"{path}: data line {i + 1} has {widths[i]} columns, the others {ncol}"
            + ("; the file is truncated" if i == len(widths) - 1 else "")
        )
    cols = [np.array([row[j] for row in t.data], float) for j in range(ncol)]
    return _Table(cols, t.header, list(t.names), t.conv[0] or " ", t.decimal_comma, len(t.data))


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
    hx, hz = _header_units(tab, z_column)
    ox, oz = parse_unit(x_unit) if x_unit else None, parse_unit(z_unit) if z_unit else None
    if x_unit and ox is None:
        unit_factor_mm(x_unit)  # raises with the rule
    if z_unit and oz is None:
        unit_factor_mm(z_unit)
    for what, h, o in (("x", hx, ox), ("z", hz, oz)):
        if h and o and h != o:
            raise ScanCorrupt(f"{path}: the header gives {what} in {h} but the option says {o}")
    real_header = [h for h in tab.header if h.strip("#").strip()]
    notes: list[str] = []
    if (hx or ox) and (hz or oz):
        ux, uz, fmt = hx or ox, hz or oz, "text"
    elif real_header and not (ox and oz):
        raise ScanCorrupt(
            f"{path}: cannot tell the units of the columns from the header "
            f"{real_header[-1][:60]!r}; pass --x-unit and --z-unit"
        )
    else:
        ux, uz, fmt, note = _headerless_units(path, x, z, ox, oz)
        if note:
            notes.append(note)
    sep = {";": "semicolon", ",": "comma", "\t": "tab", " ": "blank"}[tab.sep]
    style = f"{sep}-separated" + (", decimal commas" if tab.decimal_comma else "")
    notes.append(f"text: {tab.rows} rows, {style}, x in {ux}, z in {uz}")
    return Scan(
        x_mm=x * unit_factor_mm(ux),
        z_um=z * (unit_factor_mm(uz) * 1e3),
        format=fmt,
        source=str(path),
        notes=notes,
        meta={"columns": tab.names, "x_unit": ux, "z_unit": uz},
    )


def _header_units(tab: _Table, z_column: int) -> tuple[str | None, str | None]:
    """Units of x and z from the column names, else from ``# x unit: mm`` comments."""
    hx = hz = None
    if len(tab.names) == len(tab.columns):
        hx, hz = _unit_from_name(tab.names[0]), _unit_from_name(tab.names[z_column])
    if hx is None or hz is None:
        cx, cz = _units_from_comments(tab.header)
        hx, hz = hx or cx, hz or cz
    return hx, hz


def _headerless_units(
    path: Path, x: np.ndarray, z: np.ndarray, ox: str | None, oz: str | None
) -> tuple[str, str, str, str | None]:
    """(x unit, z unit, format, note) of a table without units: the options' (mm and um
    for the one not given), SI metres when every value is that small, else KLA text."""
    span = float(np.nanmax(x) - np.nanmin(x))
    zmax = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 0.0
    if ox or oz:
        return ox or "mm", oz or "um", "text", None
    if span < SI_MAX_SPAN and zmax < SI_MAX_Z:
        return "m", "m", "text-si", (
            "headerless text with SI-sized values: read as metres (Dektak OPDx ASCII export)"
        )
    if span <= MAX_STYLUS_SCAN_MM:
        return "mm", "um", "kla-text", (
            "headerless text: read as KLA P-series text (x in mm, z in um)"
        )
    raise ScanCorrupt(
        f"{path}: headerless text whose x spans {span:g}: neither metres nor a KLA "
        f"P-series scan in mm (at most {MAX_STYLUS_SCAN_MM:g}); pass --x-unit and --z-unit"
    )
