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

import contextlib
import io
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ScanCorrupt, ScanNotRecognised
from .base import HEAD_BYTES, Scan, read_bytes
from .units import parse_unit, unit_factor_mm

__all__ = ["Parsed", "Table", "complete_table", "decode_text", "format", "is_grid", "matches",
           "parse_table", "read", "whole_lines"]

format = "text"
#: a text table: looked at past the first bytes when its header is long
reads_text = True

#: KLA P-series profilers scan at most 200 mm; a headerless x span beyond this is not mm
MAX_STYLUS_SCAN_MM = 210.0
#: headerless values this small (|x| span < 0.1, |z| < 1e-3) can only be SI metres
SI_MAX_SPAN, SI_MAX_Z = 0.1, 1e-3


def matches(path: Path, raw: bytes) -> bool:
    """Whether the file's first bytes are text holding a table of 2 numeric columns (3 when
    named, and not an x, y, z grid)."""
    text = decode_text(raw)
    if text is None:
        return False
    if len(raw) >= HEAD_BYTES:  # the head of a longer file: its last line may be cut
        text = whole_lines(text)
    t = _parse(text)
    return t is not None and not is_grid(t)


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
    parsed = parse_table(path, raw)
    if parsed is None:
        raise ScanNotRecognised(f"{path}: not a table of numeric columns")
    return _scan_from_table(path, complete_table(parsed, path), x_unit, z_unit, z_column)


def parse_table(path: Path, raw: bytes) -> Parsed | None:
    """The whole file (``raw`` its first bytes) parsed as a table, or None.

    A file over :data:`STREAM_BYTES` is parsed in chunks of lines of about that size (peak
    memory: the columns and a chunk, not the file's bytes, its text and a copy of each);
    where a chunk is not a clean table (a footer, an interruption, a ragged row) the whole
    file is parsed line by line, which says what is wrong where."""
    if len(raw) >= HEAD_BYTES:
        streamed = _parse_streamed(path, raw)
        if streamed is not None:
            return streamed
        from .budget import check_memory

        with contextlib.suppress(OSError):  # read whole: the whole parse's estimate holds
            check_memory(path, raw, os.stat(path).st_size, text=True)
        raw = read_bytes(path)
    text = decode_text(raw)
    return _parse(text) if text is not None else None


def whole_lines(text: str) -> str:
    """The first bytes of a longer file, as text, without the line they cut (any of the
    three line endings: CR-only files are written too)."""
    return text[: max(text.rfind("\n"), text.rfind("\r"), 0)]


def decode_text(raw: bytes) -> str | None:
    """The file as text, or None when it is binary."""
    if raw.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):  # UTF-32, before UTF-16
        try:
            return raw[: len(raw) // 4 * 4].decode("utf-32")
        except UnicodeDecodeError:
            return None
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
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
#: header lines looked at before the first data line; more and the file is no table
_MAX_HEADER_LINES = 200
#: the last data lines kept to check how the file ends
_TAIL_LINES = 200


@dataclass
class Table:
    """A complete numeric table: its columns and what its header said."""

    columns: list[np.ndarray]
    header: list[str]  # non-numeric lines before the data (comments included)
    names: list[str]  # column names from the last header line, if it splits like the data
    sep: str
    decimal_comma: bool
    rows: int


@dataclass(frozen=True)
class Parsed:
    """A text file read as a numeric table, before it is checked for being complete."""

    last_line: str  # the file's last non-blank line
    ends_with_newline: bool
    header: list[str]
    data: np.ndarray  # (rows, ncol), NaN where a row has fewer fields
    tail_lines: list[str]  # the last data lines, as written
    conv: tuple[str | None, bool]  # separator, decimal comma
    decimal_comma: bool  # on any line
    footer_is_last: bool  # the only non-numeric line after the data is the last line
    interrupted: str | None  # a non-numeric line that data lines follow, with its number
    widths: np.ndarray  # fields per data row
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


def _header_and_start(text: str) -> tuple[list[str], int, tuple[str | None, bool]] | None:
    """(header lines, offset of the first data line, its convention), or None."""
    header: list[str] = []
    pos = 0
    for m in _LINE_BREAK.finditer(text + "\n"):
        ln, start, pos = text[pos : m.start()], pos, m.end()
        s = ln.strip()
        if not s:
            continue
        if s.startswith(("#", "//", "%", ";")):
            header.append(s)
        else:
            c = _convention(s)
            if _numeric_fields(s, *c) is not None:
                return header, start, c
            header.append(s)
        if len(header) > _MAX_HEADER_LINES:
            return None
    return None


def _fast_block(block: str, conv: tuple[str | None, bool], ncol: int,
                commas: bool | None = None) -> np.ndarray | None:
    """The data block parsed in one pass by numpy, or None if it is not a clean table (a
    footer, an interruption, a ragged row: the line-by-line parser then says which);
    ``commas``: whether commas are decimal commas (default: as the block's start says)."""
    sep, dc = conv
    if commas is None:
        commas = dc or (sep != "," and "," in block[:4096])
    if commas:
        block = block.replace(",", ".")
    first = block[: block.find("\n") if "\n" in block else len(block)]
    trailing = sep is not None and first.rstrip().endswith(sep)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.loadtxt(
                io.StringIO(block),
                delimiter=sep,
                comments="#",
                ndmin=2,
                usecols=range(ncol) if trailing else None,
            )
    except (ValueError, IndexError):
        return None
    return arr if arr.shape[1] == ncol and len(arr) else None


def _table_start(head: str, text: str
                 ) -> tuple[list[str], int, tuple[str | None, bool], int, list[str]] | None:
    """(header, where the data starts in ``text``, convention, columns, their names) of a
    table of 2 (or 3, when named) columns found in ``head`` (``text`` or its whole lines);
    None where there is none, or for a height matrix or an x, y, z map."""
    found = _header_and_start(head)
    if found is None:
        return None
    header, start, conv = found
    first = text[start : start + 4096].splitlines()[0]
    ncol = len(_split(first, conv[0], conv[1]))
    names = _column_names(header, conv, ncol)
    if ncol > 3 or (ncol == 3 and not names):
        return None  # a height matrix or an x, y, z map
    return header, start, conv, ncol, names


def _parse(text: str) -> Parsed | None:
    """Parse a text file of 2 (or 3, when named) numeric columns; None if it is not one."""
    table = _table_start(text, text)
    if table is None:
        return None
    header, start, conv, ncol0, names = table
    block = text[start:].rstrip()
    ends_with_newline = text.endswith(("\n", "\r"))
    tail = _LINE_BREAK.split(block[-(1 << 16) :])[-_TAIL_LINES:]
    arr = _fast_block(block, conv, ncol0)
    if arr is not None:
        dc_any = conv[1] or (conv[0] != "," and "," in block)
        return Parsed(
            tail[-1], ends_with_newline, header, arr, tail, conv, dc_any, False, None,
            np.full(len(arr), ncol0), ncol0, names,
        )
    before = len(_LINE_BREAK.findall(text[:start]))
    return _parse_lines(header, block, conv, ends_with_newline, names, before)


#: a text file larger than this is parsed in chunks of lines of about this size (bytes)
STREAM_BYTES = 8 << 20
_BREAK_BYTES = re.compile(rb"\r\n|\r|\n")


def _parse_streamed(path: Path, raw: bytes) -> Parsed | None:
    """A large one-byte-encoded file (``raw`` its head) parsed chunk by chunk, as
    :func:`_parse` parses it whole when every chunk is a clean table; None otherwise (the
    caller then parses the whole file)."""
    if raw.startswith((b"\xff\xfe", b"\xfe\xff", b"\x00\x00\xfe\xff")):
        return None  # UTF-16 and UTF-32: read whole
    try:
        size = os.stat(path).st_size
    except OSError:
        return None
    text = decode_text(raw)
    if size <= STREAM_BYTES or text is None:
        return None
    table = _table_start(whole_lines(text), text)
    if table is None:
        return None
    header, start, conv, ncol, names = table
    breaks = len(_LINE_BREAK.findall(text[:start]))  # the data's first byte: after as many
    at = [m.end() for m in _BREAK_BYTES.finditer(raw)][breaks - 1] if breaks else 0
    if raw.startswith(b"\xef\xbb\xbf") and not breaks:
        at = 3
    commas = conv[1] or (conv[0] != "," and "," in text[start : start + 4096])
    got = _read_chunks(path, at, conv, ncol, commas)
    if got is None:
        return None
    arr, tail, dc_any, ends = got
    tail = tail[-_TAIL_LINES:]
    return Parsed(tail[-1], ends, header, arr, tail, conv, dc_any, False, None,
                  np.full(len(arr), ncol), ncol, names)


def _read_chunks(path: Path, at: int, conv: tuple[str | None, bool], ncol: int,
                 commas: bool) -> tuple[np.ndarray, list[str], bool, bool] | None:
    """(the rows, the last lines, whether a comma was seen, whether the file ends with a
    line break) of the file from byte ``at``, read in chunks; None when a chunk is not clean
    or not ASCII. The rows go into one array by column, sized from the first chunk's bytes
    per row (pages not written to take no memory): the peak is the data and one chunk."""
    out, n = np.empty((0, ncol), order="F"), 0
    dc_any, tail = conv[1], ""
    carry: list[bytes] = []  # the line a chunk ended in (a line may outrun chunks)
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        fh.seek(-1, 2)
        ends = fh.read(1) in (b"\n", b"\r")
        fh.seek(at)
        while True:
            chunk = fh.read(STREAM_BYTES)
            cut = max(chunk.rfind(b"\n"), chunk.rfind(b"\r")) + 1
            if chunk and not cut:
                carry.append(chunk)
                continue
            buf = b"".join([*carry, chunk[:cut] if chunk else b""])
            carry = [chunk[cut:]]
            if buf.strip():
                if not buf.isascii():
                    return None
                block = buf.decode("ascii").lstrip("\r\n")  # a CR LF cut between chunks
                dc_any = dc_any or (conv[0] != "," and "," in block)
                arr = _fast_block(block, conv, ncol, commas)
                if arr is None:
                    return None
                if n + len(arr) > len(out):
                    rows = max(int((size - at) / len(buf) * len(arr) * 1.02) + 16,
                               2 * len(out), n + len(arr))
                    grown = np.empty((rows, ncol), order="F")
                    grown[:n] = out[:n]
                    out = grown
                out[n : n + len(arr)] = arr
                n += len(arr)
                tail = (tail + block[-(1 << 17):])[-(1 << 17):]
            if not chunk:
                break
    if not n:
        return None
    return out[:n], _LINE_BREAK.split(tail.rstrip()[-(1 << 16):]), dc_any, ends


def _parse_lines(
    header: list[str],
    block: str,
    conv: tuple[str | None, bool],
    ends_with_newline: bool,
    names: list[str],
    lines_before: int,
) -> Parsed | None:
    """The data block line by line: footers, interruptions, ragged rows, NaN tokens
    (``lines_before``: the file's lines before the block, for messages)."""
    lines = _LINE_BREAK.split(block)
    data: list[list[float]] = []
    data_lines: list[str] = []
    footer_from: int | None = None
    interrupted: int | None = None
    dc_any = False
    for k, ln in enumerate(lines):
        s = ln.strip()
        if not s or s.startswith("#"):
            continue
        c = (conv[0], _decimal_comma(s, conv[0]))
        vals = _numeric_fields(s, *c)
        if vals is None:
            footer_from = footer_from if footer_from is not None else k
            continue
        if footer_from is not None and interrupted is None:
            interrupted = footer_from
        dc_any = dc_any or c[1] or conv[1]
        data.append(vals)
        data_lines.append(ln)
    widths = np.array([len(v) for v in data])
    ncol = int(np.bincount(widths).argmax())
    if ncol > 3 or (ncol == 3 and not names):
        return None
    arr = np.full((len(data), ncol), np.nan)
    for i, row in enumerate(data):
        arr[i, : min(ncol, len(row))] = row[:ncol]
    where = None
    if interrupted is not None:
        where = f"line {lines_before + interrupted + 1} ({lines[interrupted].strip()[:40]!r})"
    return Parsed(
        lines[-1], ends_with_newline, header, arr, data_lines[-_TAIL_LINES:], conv, dc_any,
        footer_from == len(lines) - 1, where, widths, ncol, names,
    )


def is_grid(t: Parsed) -> bool:
    """Whether a 3-column table is an x, y, z map: x or y repeats and x is not strictly
    monotonic (a line's x never repeats)."""
    n = len(t.data)
    if t.ncol != 3 or n < 4:
        return False
    dx = np.diff(t.data[:, 0])
    if np.all(dx > 0) or np.all(dx < 0):
        return False  # x strictly monotonic: a line with two height columns
    return any(len(np.unique(t.data[:, j])) <= n / 3 for j in (0, 1))


def complete_table(t: Parsed, path: Path) -> Table:
    """The columns, once the table is known complete: not truncated, not interrupted."""
    ncol, widths = t.ncol, t.widths
    tail = t.last_line.strip()
    if t.footer_is_last and not t.ends_with_newline and re.match(r"[-+]?\.?\d", tail):
        raise ScanCorrupt(
            f"{path}: the last line {tail[:40]!r} is incomplete: the file is truncated"
        )
    if t.interrupted is not None:
        raise ScanCorrupt(f"{path}: {t.interrupted} interrupts the data")
    # a truncated last line: fewer fields, or a number cut short where the column is
    # written in one fixed format (e.g. 1.2345678e-05)
    if not t.ends_with_newline and (widths[-1] < ncol or _cut_short(t.tail_lines, t.conv)):
        raise ScanCorrupt(
            f"{path}: the last line {t.tail_lines[-1].strip()[:40]!r} is incomplete: "
            "the file is truncated"
        )
    bad = np.nonzero(widths != ncol)[0]
    if len(bad):
        i = int(bad[0])
        raise ScanCorrupt(
            f"{path}: data line {i + 1} has {widths[i]} columns, the others {ncol}"
            + ("; the file is truncated" if i == len(widths) - 1 else "")
        )
    cols = [np.ascontiguousarray(t.data[:, j]) for j in range(ncol)]
    return Table(cols, t.header, list(t.names), t.conv[0] or " ", t.decimal_comma, len(t.data))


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
        if not s or re.fullmatch(_NUM, s):  # a point count on a line of its own
            continue
        if conv[0] is not None:
            tries = [s.split(conv[0]), s.split()]  # units alone: blank-separated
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
    path: Path, tab: Table, x_unit: str | None, z_unit: str | None, z_column: int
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
    return Scan(  # scaled in place: the table's columns are not used again (a copy less)
        x_mm=np.multiply(x, unit_factor_mm(ux), out=x),
        z_um=np.multiply(z, unit_factor_mm(uz) * 1e3, out=z),
        format=fmt,
        source=str(path),
        notes=notes,
        meta={"columns": tab.names, "x_unit": ux, "z_unit": uz},
    )


def _header_units(tab: Table, z_column: int) -> tuple[str | None, str | None]:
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
