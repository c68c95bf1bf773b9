"""``substrate tiles``: a sheet larger than one file, cut along its lattice into tiles, each
built by a job of its own (a plain command line in ``jobs.txt``; here a process pool)."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path
from typing import Any

from ..errors import OptionError, OutputError
from ..export import WRITERS
from ..pipeline import BuildOptions
from ..pipeline.options import large_help
from ..pipeline.outdir import lock_folder
from ..pipeline.tile_jobs import (
    INDEX_CSV,
    INDEX_JSON,
    JOBS_TXT,
    SHEET_FILE,
    TILES_PDF,
    TileJob,
    claim_tiles_dir,
    run_tiles,
    write_index,
)
from ..pipeline.tiles import plan_tiles
from .common import (
    EXIT_OK,
    POLARITY_CHOICES,
    add_design_args,
    design_from_args,
    polarities_arg,
    progress,
    size_arg,
)


def register(sub: Any) -> None:
    p = sub.add_parser("tiles", help="cut a sheet larger than one file into tiles along its "
                       "lattice and build each tile as an independent job")
    add_design_args(p)
    p.add_argument("--tile-size", type=size_arg, required=True, metavar="WxH",
                   help="largest tile in mm, e.g. 80x80: every tile's bounding box fits it")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default "
                   "out/<name>-tiles): tiles.json, tiles.csv, jobs.txt, tile-RRR-CCC/")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="tile jobs run at once in a process pool (default: the CPU count)")
    p.add_argument("--plan-only", action="store_true",
                   help="write the tile index and jobs.txt, build no tile")
    p.add_argument("--only", type=int, metavar="K",
                   help="build tile K only (tile ids count from 0, as the lines of jobs.txt)")
    p.add_argument("--polarity", choices=POLARITY_CHOICES, default="both")
    p.add_argument("--formats", default=",".join(WRITERS),
                   help=f"comma list of {', '.join(WRITERS)}")
    p.add_argument("--stl-tolerance-um", type=float, default=1.0, metavar="UM",
                   help="STL chordal tolerance, a guarantee (default 1 um)")
    p.add_argument("--allow-large", action="store_true", help=large_help("build tiles"))
    p.add_argument("--force", action="store_true",
                   help="replace the tiles of another plan in DIR")
    p.set_defaults(func=run)


def job_from_args(args: argparse.Namespace) -> TileJob:
    pols = polarities_arg(args.polarity)
    o = BuildOptions(polarities=pols,
                     formats=frozenset(f for f in args.formats.split(",") if f.strip()),
                     stl_tolerance_mm=args.stl_tolerance_um * 1e-3)  # validates the fields
    if args.jobs is not None and args.jobs < 1:
        raise OptionError(f"jobs={args.jobs} must be a whole number >= 1")
    return TileJob(polarities=o.polarities, formats=o.formats,
                   stl_tolerance_mm=o.stl_tolerance_mm, allow_large=args.allow_large)


def job_lines(args: argparse.Namespace, out: Path, n: int) -> list[str]:
    """One command line per tile: the sheet's design file in DIR, the plan, ``--only K``."""
    out = out.resolve()
    w, h = args.tile_size
    base = ["substrate", "tiles", str(out / SHEET_FILE), "--tile-size", f"{w!r}x{h!r}",
            "--out", str(out)]
    if args.polarity != "both":
        base += ["--polarity", args.polarity]
    if args.formats != ",".join(WRITERS):
        base += ["--formats", args.formats]
    if args.stl_tolerance_um != 1.0:
        base += ["--stl-tolerance-um", repr(args.stl_tolerance_um)]
    if args.allow_large:
        base.append("--allow-large")
    return [shlex.join([*base, "--only", str(k)]) for k in range(n)]


def _same_or_exclusive(out: Path, plan, job: TileJob, fd: int) -> bool:
    """A tile job (--only) under the shared lock: True when the folder must be claimed
    (it holds no index of this plan), having taken the lock exclusively for that."""
    import fcntl

    try:
        if claim_tiles_dir(out, plan, job, force=False):
            return False
    except OutputError:
        pass
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise OutputError(f"output folder {out} is being written by another tiles run; "
                          "wait for it or choose another folder") from None
    return True


def run(args: argparse.Namespace) -> int:
    design = design_from_args(args)
    job = job_from_args(args)
    t0 = time.perf_counter()
    plan = plan_tiles(design, args.tile_size)
    n = len(plan.tiles)
    if args.only is not None and not 0 <= args.only < n:
        raise OptionError(f"only={args.only} must be a tile id in 0 .. {n - 1}")
    out = args.out or Path("out") / f"{design.name}-tiles"
    # locked as a build locks its folder: one plan at a time; the jobs of jobs.txt (--only)
    # share the folder, each writing its own tile
    with lock_folder(out, shared=args.only is not None, what="tiles run") as fd:
        return _run_locked(args, design, job, plan, out, fd, t0)


def _run_locked(args: argparse.Namespace, design, job: TileJob, plan, out: Path, fd: int,
                t0: float) -> int:
    n = len(plan.tiles)
    same = claim_tiles_dir(out, plan, job, force=args.force) if (
        args.only is None or _same_or_exclusive(out, plan, job, fd)) else True
    counts = [len(t.centers) for t in plan.tiles]
    rows, cols = plan.shape
    progress(f"sheet {design.name}: {sum(counts)} dimples in {rows} x {cols} tiles "
             f"({min(counts)} .. {max(counts)} dimples each), planned in "
             f"{time.perf_counter() - t0:.1f} s -> {out}")
    if not (same and args.only is not None):
        write_index(plan, out, job, job_lines(args, out, n))
        print(f"{out / INDEX_JSON}\n{out / INDEX_CSV}\n{out / JOBS_TXT}\n{out / SHEET_FILE}\n"
              f"{out / TILES_PDF}")
    if args.plan_only:
        return EXIT_OK
    only = None if args.only is None else [args.only]
    done = run_tiles(plan, out, job, jobs=args.jobs, only=only, progress=progress)
    for k in done:
        print(out / plan.tiles[k].name)
    print(f"{len(done)} tile(s) built in {time.perf_counter() - t0:.1f} s -> {out}")
    return EXIT_OK
