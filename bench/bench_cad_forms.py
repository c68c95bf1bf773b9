"""How long the vendor's CAD takes to open each form of the master, and the grayscale GDSII
of an A4 sheet against the flat raster it replaces.

For each plate (1.0 mm preset caps, fiducials on): the single solid (``write_step``), the
instanced master (``write_instanced_step``) and the unit cell (``write_cell_step``) are
written, then read in a fresh process with OpenCASCADE's ``STEPControl_Reader`` (``ReadFile`` and
``TransferRoots`` timed apart; FreeCAD is not installable here and was not measured: its STEP
import is OCC's reader plus its own document building, so OCC's time is a lower bound for
it). The single solid is the baseline; the ratios are printed.

GDSII: the A4 sheet's grayscale GDS (``write_grayscale_gds``) is written and read back with
gdstk and KLayout; the per-level area is checked against the sphere formula through the
hierarchy (the cell's area times its instances); the baseline is the 16-bit height map PNG
of the same sheet at the finest pixel the build allows (``write_heightmap_png``).

    .venv/bin/python bench/bench_cad_forms.py            # about 5 minutes (A4 single solid)
    .venv/bin/python bench/bench_cad_forms.py --quick    # 1,600 and 6,400 caps only
    .venv/bin/python bench/bench_cad_forms.py --gds-only # the A4 grayscale GDS only
    .venv/bin/python bench/bench_cad_forms.py --json out.json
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _read_worker(path: str) -> None:
    """Print ReadFile and TransferRoots wall times (s) and the solid count, as JSON."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    r = STEPControl_Reader()
    t0 = time.perf_counter()
    ok = r.ReadFile(path) == IFSelect_RetDone
    t1 = time.perf_counter()
    r.TransferRoots()
    t2 = time.perf_counter()
    ex, n = TopExp_Explorer(r.OneShape(), TopAbs_SOLID), 0
    while ex.More():
        n += 1
        ex.Next()
    print(json.dumps({"ok": ok, "read_s": t1 - t0, "transfer_s": t2 - t1, "solids": n}))


def occ_open(path: Path, timeout: float) -> dict:
    """Open ``path`` with OCC in a fresh process; ``timed_out`` if it takes too long."""
    try:
        out = subprocess.run([sys.executable, __file__, "--worker", str(path)], check=True,
                             capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"timed_out": timeout}
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_step(design, label: str, work: Path, timeout: float) -> dict:
    from substrate.export.step import write_step
    from substrate.export.step_cell import write_cell_step, write_instanced_step

    row: dict = {"plate": label, "caps": design.dimple_count}
    for form, fn in (("single", lambda p: write_step(design, p, polarity="master")),
                     ("instanced", lambda p: write_instanced_step(design, p)),
                     ("cell", lambda p: write_cell_step(design, p))):
        p = work / f"{label}_{form}.step"
        t = time.perf_counter()
        fn(p)
        row[f"{form}_write_s"] = time.perf_counter() - t
        row[f"{form}_bytes"] = p.stat().st_size
        row[f"{form}_open"] = occ_open(p, timeout)
        p.unlink()
        o = row[f"{form}_open"]
        shown = (f"{o['read_s'] + o['transfer_s']:.2f} s (read {o['read_s']:.2f}, transfer "
                 f"{o['transfer_s']:.2f}), {o['solids']} solids" if "read_s" in o
                 else f"not done after {o['timed_out']:.0f} s")
        print(f"  {label:>6s} {design.dimple_count:6d} caps {form:9s}: "
              f"{row[f'{form}_bytes'] / 1e6:8.2f} MB, written in {row[f'{form}_write_s']:.2f} s,"
              f" OCC opens in {shown}", flush=True)
    return row


def _open_s(o: dict) -> float:
    return o["read_s"] + o["transfer_s"] if "read_s" in o else math.inf


def bench_gds(work: Path) -> dict:
    import gdstk
    import klayout.db as kdb

    from substrate import preset
    from substrate.export.gds_levels import level_radii, write_grayscale_gds
    from substrate.export.heightmap import plate_pixel_um, write_heightmap_png

    d = preset("1.0mm").replace(size_mm=(210.0, 297.0))
    out: dict = {"caps": d.dimple_count}
    p = work / "a4_master_grayscale.gds"
    t = time.perf_counter()
    _, meta = write_grayscale_gds(d, p, polarity="master")
    out.update(gds_write_s=time.perf_counter() - t, gds_bytes=p.stat().st_size,
               levels=meta["levels"], arrays=meta["arrays"])
    t = time.perf_counter()
    lib = gdstk.read_gds(str(p))
    out["gdstk_read_s"] = time.perf_counter() - t
    (top,) = lib.top_level()
    refs = [r for r in top.references if r.cell.name == "CAP"]
    out["gdstk_instances"] = sum(r.repetition.size for r in refs)
    cell = next(c for c in lib.cells if c.name == "CAP")
    rho = list(level_radii(d, meta["levels"])) + [0.0]
    worst = 0.0
    for k in range(1, meta["levels"] + 1):
        got = sum(q.area() for q in cell.polygons if q.datatype == k) * 1e-6
        want = math.pi * (rho[k - 1] ** 2 - rho[k] ** 2)
        worst = max(worst, abs(got - want) / want if want else 0.0)
    out["gdstk_worst_level_area_rel_error"] = worst
    ly = kdb.Layout()
    t = time.perf_counter()
    ly.read(str(p))
    out["klayout_read_s"] = time.perf_counter() - t
    insts = [i for i in ly.top_cell().each_inst() if i.is_regular_array()]
    out["klayout_instances"] = sum(i.na * i.nb for i in insts)
    out["klayout_arrays"] = len(insts)
    um, _ = plate_pixel_um(d, None)
    hp = work / "a4_heightmap.png"
    t = time.perf_counter()
    write_heightmap_png(d, hp, pixel_um=um, polarity="master")
    out.update(png_pixel_um=um, png_write_s=time.perf_counter() - t, png_bytes=hp.stat().st_size,
               raw_1um_bytes=2 * 210_000 * 297_000)
    hp.unlink()
    p.unlink()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1,600 and 6,400 caps, no A4 STEP")
    ap.add_argument("--gds-only", action="store_true",
                    help="only the A4 grayscale GDS and its height-map baseline (no STEP)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per OCC open")
    ap.add_argument("--json", type=Path, help="write the numbers as JSON")
    args = ap.parse_args()
    from substrate import preset

    base = preset("1.0mm")
    plates = [("40x40", base.replace(rows=40, columns=40)),
              ("80x80", base.replace(rows=80, columns=80))]
    if not args.quick:
        plates.append(("A4", base.replace(size_mm=(210.0, 297.0))))
    if args.gds_only:
        plates = []
    print(f"CAD forms of the master, python {sys.version.split()[0]}, {os.cpu_count()} cpus, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for label, d in plates:
            rows.append(bench_step(d, label, work, args.timeout))
        if rows:
            print("\n  plate    caps | OCC open: single solid  instanced (ratio)  unit cell "
                  "(ratio)")
        for r in rows:
            s, a, c = (_open_s(r[f"{f}_open"]) for f in ("single", "instanced", "cell"))
            print(f"  {r['plate']:>6s} {r['caps']:6d} | {s:14.2f} s {a:9.2f} s ({s / a:6.1f}x) "
                  f"{c:9.3f} s ({s / c:7.0f}x)   ms/cap single {1e3 * s / r['caps']:.2f}, "
                  f"instanced {1e3 * a / r['caps']:.3f}")
        g = bench_gds(work)
    print(f"\n  A4 grayscale GDS: {g['caps']} caps, {g['levels']} levels, {g['arrays']} AREFs, "
          f"{g['gds_bytes'] / 1e6:.2f} MB written in {g['gds_write_s']:.2f} s; gdstk reads it "
          f"in {g['gdstk_read_s']:.3f} s ({g['gdstk_instances']} instances, worst level area "
          f"{g['gdstk_worst_level_area_rel_error']:.1e} from the sphere), KLayout in "
          f"{g['klayout_read_s']:.3f} s ({g['klayout_instances']} instances in "
          f"{g['klayout_arrays']} arrays)")
    print(f"  baseline: height map PNG at {g['png_pixel_um']:g} um, {g['png_bytes'] / 1e6:.1f} MB "
          f"in {g['png_write_s']:.1f} s ({g['png_bytes'] / g['gds_bytes']:.0f}x the GDS bytes, "
          f"{g['png_write_s'] / g['gds_write_s']:.0f}x its time); a flat 16-bit raster at 1 um "
          f"is {g['raw_1um_bytes'] / 1e9:.0f} GB")
    print("  FreeCAD: measured by bench/bench_freecad.py")
    if args.json:
        args.json.write_text(json.dumps({"step": rows, "gds": g}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--worker":
        _read_worker(sys.argv[2])
    else:
        sys.exit(main())
