"""Scale benchmark of the STEP and STL exporters against a naive CadQuery route. Not part of pytest.

Run from the repository root::

    .venv/bin/python bench/bench_cad.py                 # full run: series + A4 + naive route
    .venv/bin/python bench/bench_cad.py --quick         # smoke run: small sizes only
    .venv/bin/python bench/bench_cad.py --skip-naive --json bench.json

Every measured export runs in a fresh worker process (this script, re-invoked with
``--worker``), so one export's memory or caches do not leak into the next and its peak
resident memory is that process's own ``ru_maxrss`` (read with ``os.wait4``). Inside the
worker only the exporter call is timed (the design is built before the clock starts).
Each export is repeated ``--repeat`` times (default 3) and the fastest counts; the first
("cold") run is reported too. Before every timed write the page cache is flushed with
``os.sync()`` (not timed) and the previous output deleted, so a write never waits on the
writeback of an earlier one. The exporters themselves do not fsync (they write a temporary
file and rename it); neither does the numpy reference.

The numpy reference for "STL within 3x of numpy": the STL just written is read into memory
(``np.fromfile``, the very same bytes) in another worker, then written with ``ndarray.tofile``
to a temporary file in the same folder and renamed, like the exporter; best of ``--repeat``.

Prints a table, one PASS/FAIL (or SKIP) line per target, and exits 1 if a target fails.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# -- targets ---------------------------------------------------------------------------
A4_SIZE_MM = (210.0, 297.0)
MARGIN_MM = 1.0
STEP_A4_MAX_S = 90.0
STL_A4_MAX_S = 20.0
PEAK_RSS_MAX_BYTES = 8e9  # "8 GB", decimal
STEP_SPEEDUP_MIN = 3.0  # per cap, against the naive CadQuery route at 1,600 caps
STL_SPEEDUP_MIN = 50.0
STL_OVER_NUMPY_MAX = 3.0
#: "per-cap time flat": slowest / fastest ms per cap over the series, 1,600 caps to A4
FLAT_MAX_RATIO = 1.5
STL_TOLERANCE_MM = 1e-3
NAIVE_ROWS = 40  # 40 x 40 = 1,600 caps
#: the naive route as measured before this exporter existed (pitch 1.05), for comparison only
ISSUE_NAIVE_MS_PER_CAP = {"step": 2.8, "stl": 32.0}
#: series of rows = columns (square-ish plates); the full A4 sheet is added at the end
SERIES_ROWS = (40, 80, 160)
QUICK_ROWS = (20, 40)
POLARITY = "master"


def _say(*lines: str) -> None:
    sys.stdout.write("\n".join(lines) + "\n")
    sys.stdout.flush()


def _design(rows: int | None, fiducial_kind: str):
    import substrate

    base = substrate.preset("1.0mm")
    if rows is None:
        return base.replace(size_mm=A4_SIZE_MM, margin_mm=MARGIN_MM, fiducial_kind=fiducial_kind)
    return base.replace(rows=rows, columns=rows, margin_mm=MARGIN_MM, fiducial_kind=fiducial_kind)


# -- worker side ---------------------------------------------------------------------------
def _timed_repeats(fn, path: Path, repeat: int) -> tuple[list[float], list[float], object]:
    """Run ``fn()`` ``repeat`` times; sync and delete ``path`` before each (not timed)."""
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        path.unlink(missing_ok=True)
        os.sync()
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return walls, cpus, out


def _worker(kind: str, spec: dict) -> dict:
    from substrate.model.design import Design

    path = Path(spec["path"])
    repeat = spec["repeat"]
    res: dict = {}
    if kind in ("step", "stl"):
        design = Design.from_dict(spec["design"])
        res["caps"] = design.dimple_count
        if kind == "step":
            from substrate.export.step import write_step

            walls, cpus, _ = _timed_repeats(
                lambda: write_step(design, path, polarity=POLARITY)[0], path, repeat)
        else:
            from substrate.export.stl import write_stl

            walls, cpus, (_, info) = _timed_repeats(
                lambda: write_stl(design, path, polarity=POLARITY, tolerance_mm=STL_TOLERANCE_MM),
                path, repeat)
            res["info"] = info
        res["bytes"] = path.stat().st_size
    elif kind == "numpy":
        import numpy as np

        data = np.fromfile(spec["source"], dtype=np.uint8)  # the same bytes, now in memory
        res["bytes"] = int(data.size)

        def write():
            tmp = path.with_name("." + path.name + ".part")
            with open(tmp, "wb") as fh:
                data.tofile(fh)
            os.replace(tmp, path)

        walls, cpus, _ = _timed_repeats(write, path, repeat)
        path.unlink()
    elif kind == "naive":
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from naive_cadquery import naive_route

        design = Design.from_dict(spec["design"])
        return naive_route(design, path)
    else:
        raise SystemExit(f"unknown worker kind {kind!r}")
    res["wall_s"], res["cpu_s"] = walls, cpus
    return res


# -- parent side ---------------------------------------------------------------------------
def _run_worker(kind: str, spec: dict, workdir: Path) -> dict:
    """Run one worker process; its result plus its own peak RSS (bytes) from ``wait4``."""
    out_path = workdir / f"worker-{kind}.json"
    err_path = workdir / f"worker-{kind}.err"
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", kind,
           "--spec", json.dumps(spec), "--result", str(out_path)]
    os.sync()
    with open(err_path, "wb") as err:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, ru = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        sys.stderr.write(err_path.read_text(errors="replace"))
        raise SystemExit(f"worker {kind} failed (exit {p.returncode})")
    res = json.loads(out_path.read_text())
    out_path.unlink()
    err_path.unlink()
    res["peak_rss_bytes"] = ru.ru_maxrss * 1024  # Linux: kilobytes
    res["process_cpu_s"] = ru.ru_utime + ru.ru_stime
    return res


def _load() -> str:
    try:
        return "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "load average n/a"


def _environment() -> dict:
    import numpy as np

    env = {"python": platform.python_version(), "numpy": np.__version__,
           "machine": platform.machine(), "cpus": os.cpu_count(),
           "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    try:
        from importlib.metadata import version

        env["cadquery"] = version("cadquery")
        env["substrate"] = version("reflectance-substrate")
    except Exception:  # noqa: BLE001 - informative only
        pass
    return env


def _fmt_bytes(n: float) -> str:
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.2f} {unit}"
    return f"{n:.0f} B"


def _slope(caps: list[int], secs: list[float]) -> float:
    """Exponent b of t ~ N^b (least squares in log-log); 1 is linear."""
    if len(caps) < 2:
        return float("nan")
    xs = [math.log(c) for c in caps]
    ys = [math.log(s) for s in secs]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx


def run(args: argparse.Namespace) -> int:
    env = _environment()
    root = Path(args.workdir or tempfile.gettempdir())
    free = shutil.disk_usage(root).free
    _say(f"scale benchmark, {POLARITY} polarity, 1.0 mm caps at 1.05 mm pitch, margin "
         f"{MARGIN_MM} mm,"
         f" fiducials {args.fiducial_kind!r}; STL tolerance {STL_TOLERANCE_MM * 1e3:g} um",
         f"python {env['python']}, numpy {env['numpy']}, cadquery {env.get('cadquery', '?')},"
         f" {env['cpus']} cpus; {_load()} at start; {_fmt_bytes(free)} free in {root}")
    workdir = Path(tempfile.mkdtemp(prefix="bench_cad_", dir=root))
    rows_list: list[int | None] = list(QUICK_ROWS if args.quick else SERIES_ROWS)
    if not args.quick:
        rows_list.append(None)  # the full A4 sheet
    results: list[dict] = []
    t_start = time.perf_counter()
    try:
        for rows in rows_list:
            design = _design(rows, args.fiducial_kind)
            label = "A4" if rows is None else f"{rows}x{rows}"
            spec = {"design": design.to_dict(), "repeat": args.repeat}
            row: dict = {"label": label, "caps": design.dimple_count,
                         "size_mm": list(design.size_mm)}
            step = _run_worker("step", {**spec, "path": str(workdir / "ours.step")}, workdir)
            (workdir / "ours.step").unlink(missing_ok=True)
            stl_path = workdir / "ours.stl"
            stl = _run_worker("stl", {**spec, "path": str(stl_path)}, workdir)
            ref = _run_worker("numpy", {"repeat": args.repeat, "source": str(stl_path),
                                        "path": str(workdir / "numpy.bin")}, workdir)
            stl_path.unlink()
            if ref["bytes"] != stl["bytes"]:
                raise SystemExit(f"numpy reference wrote {ref['bytes']} bytes, STL {stl['bytes']}")
            row.update(step=step, stl=stl, numpy=ref)
            results.append(row)
            _say(f"  {label:>7} {row['caps']:>7,} caps: STEP {min(step['wall_s']):7.2f} s,"
                 f" STL {min(stl['wall_s']):7.2f} s,"
                 f" numpy {min(ref['wall_s']):6.3f} s  ({_load()})")
        naive = None
        if not args.skip_naive:
            design = _design(NAIVE_ROWS, args.fiducial_kind)
            _say(f"  naive CadQuery route at {design.dimple_count:,} caps ...")
            naive = _run_worker("naive", {"design": design.to_dict(), "path": str(workdir),
                                          "repeat": 1}, workdir)
            _say(f"  naive: STEP route {naive['step_route_s']:.1f} s,"
                 f" STL route {naive['stl_route_s']:.1f} s  ({_load()})")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    total_s = time.perf_counter() - t_start
    summary = _report(results, naive, args, env, total_s)
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=2) + "\n")
        _say(f"wrote {args.json}")
    return 1 if any(t["status"] == "FAIL" for t in summary["targets"]) else 0


def _report(results: list[dict], naive: dict | None, args, env: dict, total_s: float) -> dict:
    hdr = (f"{'plate':>7} {'caps':>7} | {'STEP s':>7} {'cold':>6} {'ms/cap':>7} {'size':>9} "
           f"{'RSS':>8}"
           f" | {'STL s':>6} {'cold':>6} {'ms/cap':>7} {'size':>9} {'RSS':>8} {'triangles':>11}"
           f" | {'numpy s':>7} {'STL/np':>6}")
    lines = ["", hdr, "-" * len(hdr)]
    for r in results:
        s, t, n = r["step"], r["stl"], r["numpy"]
        r["step_best_s"], r["stl_best_s"], r["numpy_best_s"] = (
            min(s["wall_s"]), min(t["wall_s"]), min(n["wall_s"]))
        r["step_ms_per_cap"] = r["step_best_s"] / r["caps"] * 1e3
        r["stl_ms_per_cap"] = r["stl_best_s"] / r["caps"] * 1e3
        r["stl_over_numpy"] = r["stl_best_s"] / r["numpy_best_s"]
        lines.append(
            f"{r['label']:>7} {r['caps']:>7} | {r['step_best_s']:7.2f} {s['wall_s'][0]:6.2f}"
            f" {r['step_ms_per_cap']:7.4f} {_fmt_bytes(s['bytes']):>9}"
            f" {_fmt_bytes(s['peak_rss_bytes']):>8} | {r['stl_best_s']:6.2f} {t['wall_s'][0]:6.2f}"
            f" {r['stl_ms_per_cap']:7.4f} {_fmt_bytes(t['bytes']):>9}"
            f" {_fmt_bytes(t['peak_rss_bytes']):>8} {t['info']['triangles']:>11,}"
            f" | {r['numpy_best_s']:7.3f} {r['stl_over_numpy']:6.2f}")
    lines.append(f"(best of {args.repeat} wall-clock runs; 'cold' = first run in a fresh process;"
                 " RSS = the worker's peak resident memory)")
    cpu = ", ".join(f"{r['label']} STEP {min(r['step']['cpu_s']):.2f}"
                    f" / STL {min(r['stl']['cpu_s']):.2f}"
                    for r in results)
    lines.append(f"CPU seconds of the export call: {cpu}")
    tol = [r["stl"]["info"].get("deviation_bound_um") for r in results]
    lines.append(f"STL deviation bound (um): {', '.join(f'{x:.3f}' for x in tol if x is not None)}")
    if naive:
        w = naive["wall_s"]
        lines += [
            "",
            f"naive CadQuery route, {naive['caps']:,} caps (one run): boolean {w['boolean']:.2f} s,"
            f" clean {w['clean']:.2f} s, STEP write {w['step_write']:.2f} s,"
            f" mesh {w['mesh']:.2f} s,"
            f" STL write {w['stl_write']:.2f} s; peak RSS {_fmt_bytes(naive['peak_rss_bytes'])}",
            f"  STEP route (boolean + clean + write) {naive['step_route_s']:.2f} s ="
            f" {naive['step_route_s'] / naive['caps'] * 1e3:.2f} ms/cap,"
            f" {_fmt_bytes(naive['step_bytes'])}; {naive['solids']} solid, {naive['faces']} faces",
            f"  STL route (boolean + clean + mesh + write) {naive['stl_route_s']:.2f} s ="
            f" {naive['stl_route_s'] / naive['caps'] * 1e3:.2f} ms/cap,"
            f" {_fmt_bytes(naive['stl_bytes'])}, {naive['triangles']:,} triangles",
        ]
    targets: list[dict] = []

    def target(name: str, value: float | None, limit: float, op: str, unit: str = "") -> None:
        if value is None:
            targets.append({"target": name, "status": "SKIP", "value": None, "limit": limit})
            return
        ok = value <= limit if op == "<=" else value >= limit
        targets.append({"target": name, "status": "PASS" if ok else "FAIL",
                        "value": value, "limit": limit, "op": op, "unit": unit})

    a4 = next((r for r in results if r["label"] == "A4"), None)
    at1600 = next((r for r in results if r["caps"] == NAIVE_ROWS * NAIVE_ROWS), None)
    series = [r for r in results if r["caps"] >= NAIVE_ROWS * NAIVE_ROWS]
    full_series = a4 is not None and at1600 is not None
    target("STEP of A4, s", a4 and a4["step_best_s"], STEP_A4_MAX_S, "<=", " s")
    target("STL of A4 at 1 um, s", a4 and a4["stl_best_s"], STL_A4_MAX_S, "<=", " s")
    target("STL deviation bound of A4, um", a4 and a4["stl"]["info"].get("deviation_bound_um"),
           STL_TOLERANCE_MM * 1e3, "<=", " um")
    target("peak RSS of A4 (STEP or STL worker), GB",
           a4 and max(a4["step"]["peak_rss_bytes"], a4["stl"]["peak_rss_bytes"]) / 1e9,
           PEAK_RSS_MAX_BYTES / 1e9, "<=", " GB")
    for fmt in ("step", "stl"):
        per = [r[f"{fmt}_ms_per_cap"] for r in series]
        target(f"{fmt.upper()} per-cap flatness 1,600..A4 (slowest/fastest ms per cap)",
               max(per) / min(per) if full_series else None, FLAT_MAX_RATIO, "<=")
    speedup = {"step": None, "stl": None}
    if naive is not None and at1600 is not None:
        for fmt in speedup:
            naive_s_per_cap = naive[f"{fmt}_route_s"] / naive["caps"]
            speedup[fmt] = naive_s_per_cap / (at1600[f"{fmt}_ms_per_cap"] / 1e3)
    target("STEP per-cap speedup over naive CadQuery at 1,600 caps", speedup["step"],
           STEP_SPEEDUP_MIN, ">=", "x")
    target("STL per-cap speedup over naive CadQuery at 1,600 caps", speedup["stl"],
           STL_SPEEDUP_MIN, ">=", "x")
    target("STL of A4 / numpy writing the same bytes", a4 and a4["stl_over_numpy"],
           STL_OVER_NUMPY_MAX, "<=", "x")

    if len(series) >= 2:
        caps = [r["caps"] for r in series]
        lines.append("")
        flat_cpu = []
        for fmt in ("step", "stl"):
            per = [min(r[fmt]["cpu_s"]) / r["caps"] for r in series]
            flat_cpu.append(max(per) / min(per))
        lines.append("per-cap flatness on CPU seconds (less sensitive to other load):"
                     " STEP %.3f, STL %.3f" % tuple(flat_cpu))
        lines.append("time ~ caps^b over 1,600..A4: STEP b = %.3f, STL b = %.3f (1 = linear)" % (
            _slope(caps, [r["step_best_s"] for r in series]),
            _slope(caps, [r["stl_best_s"] for r in series])))
    if at1600 is not None:
        lines.append("per-cap speedup at 1,600 over the earlier measured naive numbers"
                     " (STEP %.1f, STL %.0f ms/cap): STEP %.1fx, STL %.1fx" % (
                         ISSUE_NAIVE_MS_PER_CAP["step"], ISSUE_NAIVE_MS_PER_CAP["stl"],
                         ISSUE_NAIVE_MS_PER_CAP["step"] / at1600["step_ms_per_cap"],
                         ISSUE_NAIVE_MS_PER_CAP["stl"] / at1600["stl_ms_per_cap"]))
    if a4 is not None:
        cold = a4["stl"]["wall_s"][0] / a4["numpy"]["wall_s"][0]
        lines.append(f"STL / numpy on the A4 sheet, first (cold) run of each: {cold:.2f}x"
                     " (the first GBs written in a fresh process are slow on this VM)")
    if naive and a4:
        lines.append("per-cap speedup of the A4 run over naive at 1,600: STEP %.1fx, STL %.1fx" % (
            naive["step_route_s"] / naive["caps"] / (a4["step_ms_per_cap"] / 1e3),
            naive["stl_route_s"] / naive["caps"] / (a4["stl_ms_per_cap"] / 1e3)))
    lines.append("")
    for t in targets:
        if t["status"] == "SKIP":
            lines.append(f"SKIP  {t['target']}: not measured in this run")
        else:
            lines.append(f"{t['status']}  {t['target']}: {t['value']:.4g}{t['unit']}"
                         f" (target {t['op']} {t['limit']:g}{t['unit']})")
    lines.append(f"total benchmark time {total_s:.0f} s; {_load()} at end")
    _say(*lines)
    return {"environment": env, "fiducial_kind": args.fiducial_kind, "repeat": args.repeat,
            "polarity": POLARITY, "results": results, "naive": naive, "targets": targets,
            "total_s": total_s}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (smoke run, no A4)")
    ap.add_argument("--skip-naive", action="store_true",
                    help="do not time the naive CadQuery route")
    ap.add_argument("--json", metavar="FILE", help="also write all numbers as JSON")
    ap.add_argument("--repeat", type=int, default=3, help="runs per export; the fastest counts")
    ap.add_argument("--workdir",
                    help="folder for the (large, deleted) outputs; default: system temp")
    ap.add_argument("--fiducial-kind", default="none", choices=("none", "cross", "dot"),
                    help="fiducial marks in the 1 mm margin (default none, like the naive route)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--spec", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        res = _worker(args.worker, json.loads(args.spec))
        Path(args.result).write_text(json.dumps(res))
        return 0
    if args.repeat < 1:
        ap.error(f"--repeat={args.repeat} must be >= 1")
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
