"""Benchmark: planning a 999-part panel (issue 19: it spent minutes before stage 1 and timed
out). Times, for a panel of 27 x 37 parts of 32 x 32 mm (2.3 mm preset, margin 5 mm):

* the build's checks before stage 1 (``BuildOptions.check``: every check a stage makes,
  the mask artwork's included), the time to the first progress line;
* the panel's mask artwork (``panel_mask_artwork``) and each part's own
  (``part_artworks``, the per-part PDFs' drawings);

against the baseline, each part's artwork drawn whole (``part_artwork``, what both did for
every part before), timed over ``--sample`` parts and scaled to the panel's count (stated
as such). Not part of pytest.

    .venv/bin/python bench/bench_panel_plan.py [--rows 27 --columns 37 --sample 20]
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=27)
    ap.add_argument("--columns", type=int, default=37)
    ap.add_argument("--sample", type=int, default=20)
    a = ap.parse_args()
    from registration.panel_mask import panel_mask_artwork, part_artwork, part_artworks
    from substrate import preset
    from substrate.pipeline import BuildOptions

    warned: list[str] = []
    logging.getLogger().addHandler(type("H", (logging.Handler,), {
        "emit": lambda self, r: warned.append(r.getMessage())})())
    part = preset("2.3mm").replace(name="cp", size_mm=(32.0, 32.0), margin_mm=5.0)
    d = part.replace(panel={"rows": a.rows, "columns": a.columns, "street_mm": 1.0,
                            "border_mm": 6.0})
    n = len(d.panel.parts)
    t0 = time.perf_counter()
    BuildOptions(polarities=("master",), allow_large=True).check(d)
    t_check = time.perf_counter() - t0
    t0 = time.perf_counter()
    art, _, _ = panel_mask_artwork(d)
    t_panel = time.perf_counter() - t0
    t0 = time.perf_counter()
    k = sum(1 for _ in part_artworks(d))
    t_parts = time.perf_counter() - t0
    parts = d.panel.parts[: a.sample]
    t0 = time.perf_counter()
    for p in parts:
        part_artwork(d, p)
    t_one = (time.perf_counter() - t0) / len(parts)
    base = t_one * n
    pieces = sum(len(lay.pieces) for lay in art.layers)
    print(f"panel {a.rows} x {a.columns} = {n} parts, {d.dimple_count} dimples; "
          f"panel artwork {pieces} pieces; {k} part artworks")
    print(f"checks before stage 1: {t_check:.1f} s; baseline (every part drawn whole) "
          f"{base:.0f} s (scaled from {len(parts)} parts at {t_one:.3f} s): "
          f"{base / t_check:.0f}x")
    print(f"panel artwork {t_panel:.1f} s, the parts' own {t_parts:.1f} s; baseline "
          f"{base:.0f} s each: {base / t_panel:.1f}x and {base / t_parts:.1f}x")
    kinds = sorted(set(warned))
    print(f"warnings: {len(warned)} logged, {len(kinds)} kinds (the CLI shows each kind once)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
