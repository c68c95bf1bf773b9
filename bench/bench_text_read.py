"""Benchmark: peak memory of reading a large text line scan (issue 19: a 919 MB text line
took 6.9 GB). Writes a two-column table (``x [mm]``, ``z [um]``, tab-separated, 18 bytes a
row) of ``--mb`` MB, then reads it with ``read_scan`` in a fresh child process, chunked (the
default for files over ``text.STREAM_BYTES``) and whole (the chunk size set past the file:
the parse before), and prints for each the wall time and the peak RSS above the child's
RSS after its imports (``VmHWM`` less ``VmRSS``), as a multiple of the file's size and of
the data (the two columns as doubles, 16 bytes a row). Not part of pytest.

    .venv/bin/python bench/bench_text_read.py [--mb 200] [--whole]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import sys, time
sys.path.insert(0, {root!r})
import numpy as np
import substrate.metrology.scan.text as text
from substrate.metrology.scan import allow_large, read_scan
if {whole}:
    text.STREAM_BYTES = 1 << 62
allow_large(True)
def status(key):  # this image's own figures (ru_maxrss keeps the forked parent's size)
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
rss0 = status("VmRSS")
t0 = time.perf_counter()
s = read_scan({path!r})
wall = time.perf_counter() - t0
peak = status("VmHWM")
print(wall, peak - rss0, s.points, float(s.x_mm[-1]), float(np.sum(s.z_um)))
"""


def _write(path: Path, mb: float) -> int:
    rows = int(mb * 1e6 / 18)
    with open(path, "w", encoding="ascii") as fh:
        fh.write("x [mm]\tz [um]\n")
        step = 1_000_000
        for a in range(0, rows, step):
            k = np.arange(a, min(a + step, rows))
            xs = np.char.mod("%.6f", k * 1e-4)
            zs = np.char.mod("%.5f", 3 * np.sin(k / 500.0))
            fh.write("\n".join(np.char.add(np.char.add(xs, "\t"), zs)) + "\n")
    return rows


def _run(path: Path, whole: bool) -> tuple[float, int, str]:
    code = _CHILD.format(root=str(ROOT), whole=whole, path=str(path))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    if r.returncode:
        raise SystemExit(r.stderr[-2000:])
    wall, peak, *rest = r.stdout.split()
    return float(wall), int(peak), " ".join(rest)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mb", type=float, default=200.0)
    ap.add_argument("--whole", action="store_true", help="also the whole-file parse")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "line.txt"
        rows = _write(path, a.mb)
        size = path.stat().st_size
        data = rows * 16
        print(f"file {size / 1e6:.0f} MB, {rows:,} rows, data {data / 1e6:.0f} MB as doubles")
        res = {}
        for whole in ((False, True) if a.whole else (False,)):
            wall, peak, facts = _run(path, whole)
            res[whole] = (wall, peak, facts)
            print(f"{'whole  ' if whole else 'chunked'}: {wall:.1f} s, peak {peak / 1e6:.0f} MB "
                  f"above the imports = {peak / size:.2f} x the file, {peak / data:.2f} x the "
                  f"data  [{facts}]")
        if a.whole:
            same = res[False][2] == res[True][2]
            print(f"chunked / whole: peak {res[False][1] / res[True][1]:.2f}, wall "
                  f"{res[False][0] / res[True][0]:.2f}; same points, last x and sum z: {same}")
            return 0 if same else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
