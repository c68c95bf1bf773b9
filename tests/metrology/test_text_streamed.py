"""Large text tables are parsed in chunks of lines (issue 19: a 919 MB text line took 6.9 GB
to read). The chunked parse must give what the whole-file parse gives, value for value and
error for error: here each file is read both ways (the chunk size made small, so that files
of ~70 kB take the chunked path in many chunks) and the two compared. The files: the real
instrument exports of tests/data, and tables written here in each convention the reader
knows, whole and damaged (truncated, a footer, an interruption, a cut-short number)."""

from pathlib import Path

import numpy as np
import pytest

import substrate.metrology.scan.text as text
from substrate.errors import ScanError
from substrate.metrology.scan import read_scan

DATA = Path(__file__).resolve().parents[1] / "data" / "scan-samples"
ROWS = 5000  # 85-150 kB: past the 64 kB head, so that the whole file is parsed


def _read(path, monkeypatch, chunk):
    monkeypatch.setattr(text, "STREAM_BYTES", chunk)
    calls = []
    real = text._read_chunks
    monkeypatch.setattr(text, "_read_chunks", lambda *a: calls.append(1) or real(*a))
    try:
        s = read_scan(path, x_unit=None, z_unit=None)
        got = ("scan", s.x_mm, s.z_um, s.format, list(s.notes))
    except ScanError as e:
        got = ("error", str(e))
    return got, bool(calls)


def _same(a, b):
    assert a[0] == b[0], (a, b)
    for x, y in zip(a[1:], b[1:], strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True)
        else:
            assert x == y


def _table(tmp_path, name, *, head="x [mm]\tz [um]\n", fmt="{x:.6f}\t{z:.5f}", nl="\n",
           bom=b"", tail="", cut=0, enc="ascii"):
    i = np.arange(ROWS)
    body = nl.join(fmt.format(x=0.001 * k, z=3 * np.sin(k / 50)) for k in i) + nl + tail
    data = bom + (head.replace("\n", nl) + body).encode(enc)
    p = tmp_path / name
    p.write_bytes(data[: len(data) - cut] if cut else data)
    return p


CASES = {
    "tab": {},
    "crlf": {"nl": "\r\n"},
    "cr_only": {"nl": "\r"},
    "semicolon_decimal_comma": {"head": "x [mm];z [um]\n",
                                "fmt": "{x:.6f};{z:.5f}", "commas": True},
    "comma": {"head": "x_mm,z_um\n", "fmt": "{x:.6f},{z:.5f}"},
    "trailing_separator": {"head": "x_mm,z_um\n", "fmt": "{x:.6f},{z:.5f},,"},
    "bom_headerless": {"head": "", "bom": b"\xef\xbb\xbf", "fmt": "{x:.6f} {z:.5f}"},
    "latin1_header": {"head": "x [mm]\tHöhe [µm]\n", "enc": "latin-1"},
    "three_named": {"head": "x [mm]\tz [um]\tq [um]\n", "fmt": "{x:.6f}\t{z:.5f}\t{z:.5f}"},
    "no_final_newline": {"cut": 1},
    "truncated_mid_number": {"cut": 3},
    "truncated_to_one_column": {"cut": 9},
    "footer": {"tail": "End of data\n"},
    "interrupted": {"tail": "pause\n1.0\t2.0\n"},
    "exponent_style": {"fmt": "{x:.6e}\t{z:.6e}", "cut": 2},
    "nan_tokens": {"tail": "3.001\tnan\n"},
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_chunked_parse_is_the_whole_parse(tmp_path, monkeypatch, case):
    kw = dict(CASES[case])
    commas = kw.pop("commas", False)
    p = _table(tmp_path, f"{case}.txt", **kw)
    if commas:  # decimal commas
        p.write_bytes(p.read_bytes().replace(b".", b","))
    whole, streamed_whole = _read(p, monkeypatch, 1 << 40)
    chunked, streamed = _read(p, monkeypatch, 1000)
    assert not streamed_whole and streamed
    _same(whole, chunked)


def test_a_real_export_reads_the_same_in_chunks(monkeypatch):
    whole, _ = _read(DATA / "opdx-3.txt", monkeypatch, 1 << 40)  # Dektak OPDx ASCII export
    chunked, streamed = _read(DATA / "opdx-3.txt", monkeypatch, 1000)
    assert whole[0] == "scan" and streamed
    _same(whole, chunked)


def test_lines_longer_than_a_chunk_are_carried_over(tmp_path, monkeypatch):
    p = tmp_path / "long.txt"
    p.write_text("x [mm]\tz [um]\n" + "".join(f"{k * 0.001:.6f}\t{k % 7}\n" for k in range(6000)))
    whole, _ = _read(p, monkeypatch, 1 << 40)
    chunked, streamed = _read(p, monkeypatch, 5)  # every chunk shorter than a line
    assert whole[0] == "scan" and streamed
    _same(whole, chunked)


def test_the_budget_counts_a_chunked_table_as_such(tmp_path, monkeypatch):
    """A table read in chunks is estimated at what the chunks take (2.5 x its size), so a
    file the whole parse (6 x) could not read within the budget is read; one whose chunks
    are not clean (a footer) would be parsed whole, and is refused then, in one line."""
    import substrate.metrology.scan.budget as budget

    good = _table(tmp_path, "good.txt")
    bad = _table(tmp_path, "bad.txt", tail="End of data\n")
    size = good.stat().st_size
    monkeypatch.setattr(budget, "STREAMED_CHUNK_BYTES", 0)
    monkeypatch.setattr(budget, "budget_bytes", lambda: (4 * size, "a test budget"))
    got, streamed = _read(good, monkeypatch, 1000)
    assert got[0] == "scan" and streamed
    got, _ = _read(bad, monkeypatch, 1000)
    assert got[0] == "error" and "over the budget" in got[1] and "--allow-large" in got[1]
    monkeypatch.setattr(budget, "budget_bytes", lambda: (2 * size, "a test budget"))
    got, streamed = _read(good, monkeypatch, 1000)
    assert got[0] == "error" and "read in chunks" in got[1] and not streamed
