"""Scale benchmark of ``substrate check``: a 10,000 x 10,000 point areal map, a 32,000-point
line and a 10 M point (200 MB) text line scan, each against a numpy baseline on the same
file in the same run. Not part of pytest.

Run from the repository root::

    .venv/bin/python bench/bench_check.py            # full run, about 2 minutes
    .venv/bin/python bench/bench_check.py --quick    # 2,000 x 2,000 map, 1 M point text

Every measurement runs in a fresh worker process (this script re-invoked with ``--worker``),
whose peak resident memory is its own ``ru_maxrss`` (read with ``os.wait4``). Inside the
worker the clock runs from before the file is read to the finished result (the check as
the command runs it: read, level, find, fit, judge); the command's own start-up (imports)
is timed separately as the wall time of ``python -m substrate check``.

Baselines, on the same file: for the map, reading it with SurfaceTopography and one
``np.nanmean`` pass over it (what any look at every height costs); for the text lines,
``np.loadtxt`` of the file. The ratios say how far the check is above reading its input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

AREAL_MAX_S = 20.0
AREAL_MAX_BYTES = 3e9
LINE_MAX_S = 2.0
ROOT = Path(__file__).resolve().parents[1]


# -- the files, drawn here (70 deg caps of the 1.0 mm preset on a tilted noisy land) ------
def _cap70(d_mm: float) -> tuple[float, float]:
    R = d_mm / 2 / math.sin(math.radians(35))
    return R, R * (1 - math.cos(math.radians(35)))


def make_map(path: Path, n: int) -> tuple[float, float]:
    """An x3p of n x n points over 10 x 10 mm around the 1.0 mm preset's central dimple
    (NA 0.5: the rim ring unmeasured); returns the part position of its first point."""
    import numpy as np
    import SurfaceTopography as st

    sys.path.insert(0, str(ROOT))
    from substrate import preset

    d = preset("1.0mm")
    c = d.lattice.centers
    mid = c[np.argmin(np.hypot(*(c - c.mean(axis=0)).T))]
    x0, y0 = mid - 5.0
    px = 10.0 / n
    R, h = _cap70(1.0)
    a = 0.5
    x = x0 + np.arange(n) * px
    y = y0 + np.arange(n) * px
    z = np.zeros((n, n), np.float32)
    rng = np.random.default_rng(1)
    for cx, cy in c[np.all(np.abs(c - mid) < 6, axis=1)]:
        i0, i1 = np.searchsorted(x, [cx - a, cx + a])
        j0, j1 = np.searchsorted(y, [cy - a, cy + a])
        if i1 <= i0 or j1 <= j0:
            continue
        rho2 = (x[i0:i1, None] - cx) ** 2 + (y[None, j0:j1] - cy) ** 2
        cap = np.where(rho2 < a * a, np.sqrt(np.clip(R * R - rho2, 0, None)) - (R - h), 0)
        blk = z[i0:i1, j0:j1]
        blk -= (cap * 1e3).astype(np.float32)
        blk[(rho2 < a * a) & (np.sqrt(rho2) > 0.5 * R)] = np.nan
    for i0 in range(0, n, 1000):  # tilt and noise in strips
        z[i0 : i0 + 1000] += (3.0 * (x[i0 : i0 + 1000, None] - x0) - 2.0 * (y[None, :] - y0)
                              + 0.05 * rng.standard_normal((min(1000, n - i0), n))
                              ).astype(np.float32)
    t = st.Topography(np.ma.masked_invalid(z * np.float32(1e-6)), (10e-3, 10e-3), unit="m")
    t.to_x3p(str(path), dtype="F")
    return float(x0), float(y0)


def make_line(path: Path, n_points: int, step_mm: float) -> None:
    """Headerless KLA text (x mm, z um) over as many 1.0 mm dimples as fit, 0.1 um noise."""
    import numpy as np

    R, h = _cap70(1.0)
    x = np.arange(n_points) * step_mm
    z = np.zeros(n_points)
    for c in np.arange(0.75, x[-1] - 0.5, 1.05):
        u = np.abs(x - c) < 0.5
        z[u] = -(np.sqrt(R * R - (x[u] - c) ** 2) - (R - h)) * 1e3
    z += 0.1 * np.random.default_rng(2).standard_normal(n_points) + 2.0 * x
    with open(path, "w") as fh:
        np.savetxt(fh, np.column_stack([x, z]), fmt=["%.7f", "%.5f"], delimiter="\t")


# -- workers ----------------------------------------------------------------------------
def worker(kind: str, path: str, design: str, origin: list[float] | None) -> dict:
    sys.path.insert(0, str(ROOT))
    import numpy as np

    if kind == "make":
        return {"origin": list(make_files(Path(path), int(design), int(origin[0])))}
    if kind == "check":
        from substrate import load_design
        from substrate.metrology.check.run import check_files

        d = load_design(design)
        t = time.perf_counter()
        r = check_files([path], d, origin=origin)[0]
        return {"s": time.perf_counter() - t, "verdict": r.verdict, "dimples": len(r.dimples)}
    if kind == "map-baseline":
        import SurfaceTopography as st

        t = time.perf_counter()
        h = st.open_topography(path).topography().heights()
        float(np.nanmean(np.ma.filled(h, np.nan)))
        return {"s": time.perf_counter() - t}
    t = time.perf_counter()
    np.loadtxt(path, delimiter="\t")
    return {"s": time.perf_counter() - t}


def run_worker(*args: str) -> tuple[dict, int]:
    """(the worker's JSON, its peak resident bytes)."""
    proc = subprocess.Popen([sys.executable, __file__, "--worker", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = proc.stdout.read()  # type: ignore[union-attr]
    proc.stderr.read()  # type: ignore[union-attr]
    _, status, ru = os.wait4(proc.pid, 0)
    if status != 0:
        raise SystemExit(f"worker {args} failed (status {status})")
    return json.loads(out.strip().splitlines()[-1]), ru.ru_maxrss * 1024


def cli_wall(path: Path, design: Path, *extra: str) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "substrate", "check", str(path), "--design",
                    str(design), *extra], cwd=ROOT, capture_output=True)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--worker", nargs="+")
    a = ap.parse_args()
    if a.worker:
        kind, path, design, *org = a.worker
        print(json.dumps(worker(kind, path, design, [float(v) for v in org] or None)))
        return 0
    return run(a)


def make_files(tmp: Path, n_map: int, n_text: int) -> tuple[float, float]:
    """The map and the two line files in ``tmp`` (a worker: the drawing's memory is not the
    parent's, whose size every later worker would inherit in its peak)."""
    x0, y0 = make_map(tmp / "map.x3p", n_map)
    make_line(tmp / "line32k.txt", 32_000, 0.5e-3)
    make_line(tmp / "big.txt", n_text, 20.0 / n_text)
    return x0, y0


def run(a: argparse.Namespace) -> int:
    sys.path.insert(0, str(ROOT))
    from substrate import preset

    n_map = 2000 if a.quick else 10000
    n_text = 1_000_000 if a.quick else 10_000_000
    rows, ok = [], True
    with tempfile.TemporaryDirectory(prefix="bench-check-") as tmp:
        tmp = Path(tmp)
        design = preset("1.0mm").save(tmp / "design.toml")
        t = time.perf_counter()
        made, _ = run_worker("make", str(tmp), str(n_map), str(n_text))
        x0, y0 = made["origin"]
        print(f"files drawn in {time.perf_counter() - t:.0f} s "
              f"(map {(tmp / 'map.x3p').stat().st_size / 1e6:.0f} MB, text "
              f"{(tmp / 'big.txt').stat().st_size / 1e6:.0f} MB)")
        cases = [
            ("areal map", "map.x3p", [f"{x0}", f"{y0}"], "map-baseline", AREAL_MAX_S,
             AREAL_MAX_BYTES),
            ("32,000-point line", "line32k.txt", [], "loadtxt", LINE_MAX_S, None),
            (f"{n_text:,}-point text line", "big.txt", [], "loadtxt", None, None),
        ]
        for name, fn, org, base, max_s, max_b in cases:
            ours, rss = run_worker("check", str(tmp / fn), str(design), *org)
            ref, rss_ref = run_worker(base, str(tmp / fn), str(design))
            extra = ["--origin", *org] if org else []
            wall = cli_wall(tmp / fn, design, *extra)
            rows.append({"case": name, "check_s": ours["s"], "peak_bytes": rss,
                         "verdict": ours["verdict"], "dimples": ours["dimples"],
                         "baseline": base, "baseline_s": ref["s"],
                         "baseline_peak_bytes": rss_ref, "ratio": ours["s"] / ref["s"],
                         "cli_wall_s": wall})
            r = rows[-1]
            print(f"{name:28s} check {r['check_s']:6.2f} s  peak {rss / 1e9:5.2f} GB  "
                  f"{r['verdict']} ({r['dimples']} dimples)  {base} {r['baseline_s']:6.2f} s"
                  f"  ratio {r['ratio']:5.2f}  command wall {wall:6.2f} s")
            for what, got, lim in (("time", r["check_s"], max_s), ("memory", rss, max_b)):
                if lim is None or (a.quick and name == "areal map"):
                    continue
                good = got <= lim
                ok &= good
                print(f"  {'PASS' if good else 'FAIL'} {name} {what} {got:.3g} <= {lim:.3g}")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
