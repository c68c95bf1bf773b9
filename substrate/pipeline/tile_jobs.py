"""Tile jobs: build one tile of a :class:`~substrate.pipeline.tiles.TilePlan` into its own
folder (STEP, STL, dimple centres; written aside, then swapped in), run many in a process
pool, and the tile index (``tiles.json``, ``tiles.csv``, ``jobs.txt``: one plain command
line per tile, which any batch scheduler can run).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import shutil
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError, OutputError, OutputExistsError
from ..export import WRITERS
from ..export.features import Feature, scaled
from ..export.stl_vertices import Placement
from ..io import TEMP_SUFFIX, atomic_write_text, sha256_file
from ..model.constants import TOL
from ..model.design import Design
from ..model.polarity import POLARITIES, Polarity
from .options import FORMATS, LARGE, estimate, over_large
from .outdir import owned_tile_folder, shown_names
from .tiles import Tile, TilePlan, check_tile_lattice, join_rule, tile_datums, tile_design

__all__ = ["TileJob", "tile_job", "run_tiles", "write_index", "claim_tiles_dir", "plan_key",
           "tile_entry", "index_dict", "made_at", "INDEX_JSON", "INDEX_CSV", "JOBS_TXT",
           "SHEET_FILE", "CSV_COLUMNS", "TILES_PDF"]

INDEX_JSON, INDEX_CSV, JOBS_TXT, SHEET_FILE = "tiles.json", "tiles.csv", "jobs.txt", "sheet.toml"
#: the set's spec sheet: seams, join, each tile's datums and marks (A4 PDF)
TILES_PDF = "tiles_spec_sheet.pdf"
CSV_COLUMNS = ("id", "row", "column", "name", "offset_x_mm", "offset_y_mm", "bbox_x0_mm",
               "bbox_y0_mm", "bbox_x1_mm", "bbox_y1_mm", "dimple_count", "files")


@dataclass(frozen=True)
class TileJob:
    """What a tile job writes."""

    polarities: tuple[Polarity, ...] = POLARITIES
    formats: frozenset[str] = frozenset(FORMATS)
    stl_tolerance_mm: float = TOL.stl_chord_mm
    stl_vertices: Placement = "inscribed"
    allow_large: bool = False


def _check_large(d: Design, job: TileJob) -> None:
    """The build-size guards of :data:`LARGE`, per tile."""
    if job.allow_large:
        return
    est = estimate(d, job)
    key = over_large(est, job.formats)
    if key is None:
        return
    what = (f"hold about {est[key]:,.0f} dimples (limit {LARGE[key]:,})" if key == "dimples"
            else f"write a {key[:-6].upper()} of about {est[key] / 1e9:.3g} GB per polarity "
                 f"(limit {LARGE[key] / 1e9:g} GB)")
    raise OptionError(f"a tile would {what}; use a smaller --tile-size or --allow-large")


# -- the files ---------------------------------------------------------------------------------
def _tile_files(name: str, job: TileJob) -> dict[str, str]:
    """Role -> file name of what the job writes for the tile design ``name``."""
    out = {fmt.role(pol): fmt.file_name(name, pol)
           for pol in job.polarities for fmt in WRITERS.values() if fmt.name in job.formats}
    out["dimple_centers_csv"] = f"{name}_dimple_centers.csv"
    return out


def made_at(d: Design, tile: Tile, k: float) -> tuple[Design, list[Feature]]:
    """A tile's design and features as made ``k`` times the design size (the master, for
    the shrinkage of the mouldings to come; see :meth:`Order.scale`), like
    :func:`substrate.export.features.made_at` for a whole design."""
    if k == 1.0:
        return d, list(tile.features)
    base = d.to_dict()
    for key in ("size_mm", "outline", "field_outline", "keep_outs", "lattice_origin_mm"):
        base.pop(key, None)
    for n in ("dimple_diameter_mm", "pitch_mm", "base_thickness_mm", "fiducial_size_mm",
              "fiducial_height_mm", "pin_diameter_mm", "clearance_mm"):
        base[n] = getattr(d, n) * k
    base.update(outline=d.outline.scaled(k), field_outline=d.field_outline.scaled(k),
                keep_outs=tuple(o.scaled(k) for o in d.keep_outs),
                lattice_origin_mm=tuple(v * k for v in d.lattice_origin_mm))
    return (Design.from_dict(base, source=f"tile {tile.id} at scale {k:g}"),
            [scaled(f, k) for f in tile.features])


def _write_tile_files(d: Design, tile: Tile, job: TileJob, folder: Path) -> dict[str, Any]:
    files = _tile_files(d.name, job)
    info: dict[str, Any] = {}
    timings = {}
    for pol in job.polarities:
        k = d.order.scale(0) if pol == Polarity.MASTER else 1.0
        dk, feats = made_at(d, tile, k)
        for fmt in WRITERS.values():
            if fmt.name not in job.formats:
                continue
            role, t0 = fmt.role(pol), time.perf_counter()
            _, meta = fmt.write_for(dk, folder / files[role], pol, feats, job)
            timings[role] = time.perf_counter() - t0
            if meta:
                info[role] = {key: v for key, v in meta.items()
                              if isinstance(v, (int, float, str))}
        if k != 1.0:
            info[f"{pol}_scale"] = k
    c = d.lattice.centers
    sc = c + np.asarray(tile.offset)
    lines = ["x_mm,y_mm,sheet_x_mm,sheet_y_mm"] + [
        f"{x:.9f},{y:.9f},{u:.9f},{v:.9f}" for (x, y), (u, v) in zip(c, sc, strict=True)]
    atomic_write_text(folder / files["dimple_centers_csv"], "\n".join(lines) + "\n")
    return {"files": {role: {"path": name, "sha256": sha256_file(folder / name),
                             "bytes": (folder / name).stat().st_size}
                      for role, name in files.items()},
            "timings_s": timings, "facts": info}


def _swap_in(tmp: Path, final: Path) -> None:
    """Put the finished folder ``tmp`` under its name ``final``, replacing an older one."""
    old = None
    if final.exists():
        if not final.is_dir() or final.is_symlink():
            raise OutputError(f"{final}: is not a tile folder; outputs are never put in the "
                              "place of other files")
        old = final.with_name(f".{final.name}.old{TEMP_SUFFIX}")
        if old.exists():
            shutil.rmtree(old)
        os.rename(final, old)
    os.rename(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def tile_job(plan: TilePlan, k: int, out_dir: str | Path, job: TileJob | None = None
             ) -> dict[str, Any]:
    """Build tile ``k`` into ``out_dir/tile-RRR-CCC/`` (written aside, then swapped in):
    STEP and STL of each polarity and its dimple centres; returns its index entry."""
    job = job or TileJob()
    if not 0 <= k < len(plan.tiles):
        raise OptionError(f"only={k} must be a tile id in 0 .. {len(plan.tiles) - 1}")
    tile = plan.tiles[k]
    t0 = time.perf_counter()
    d = tile_design(plan, tile)
    _check_large(d, job)
    check_tile_lattice(d, tile)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # the name is chosen before the folder is made and the folder made inside the clean-up
    # block: a stop raised just after mkdir returns (a signal delivered to another thread is
    # raised at the main thread's next bytecode) still finds it (mkdtemp left it so)
    tmp, mine = out / f".{tile.name}.{secrets.token_hex(6)}{TEMP_SUFFIX}", True
    try:
        try:
            os.mkdir(tmp, 0o700)
        except FileExistsError:  # another run's: never ours to remove
            mine = False
            raise OutputError(f"{tmp}: a temporary tile folder of that name exists; run "
                              "again") from None
        facts = _write_tile_files(d, tile, job, tmp)
        entry = {**tile_entry(plan, tile, job), **facts,
                 "seconds": time.perf_counter() - t0}
        atomic_write_text(tmp / "tile.json", json.dumps(entry, indent=2) + "\n")
        os.chmod(tmp, 0o755)
        _swap_in(tmp, out / tile.name)
    except BaseException:
        if mine:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    return entry


#: the plan a pool worker was given once (not with every task: a sheet's plan and lattice
#: pickle to tens of MB)
_WORKER: dict[str, Any] = {}


class _Stopped(BaseException):
    """A pool worker was told to stop (SIGTERM, SIGHUP, or its parent is gone)."""


def _stop(signum: int, frame: object) -> None:
    # once: a second SIGTERM (the pool's manager terminates the others once one worker is
    # gone) must not cut short the clean-up of the first
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_IGN)
    if not _WORKER.get("busy"):
        # starting up or between tiles: nothing of ours to remove, and an exception here
        # would surface in the pool's own code as a traceback ("Exception in initializer:",
        # 1 run in 6 of a SIGTERM as the workers started)
        os._exit(128 + signum)
    raise _Stopped(signum)


def _watch_parent(parent: int) -> None:
    """A worker outlives no parent: when the parent is gone (killed outright), stop."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def _init_worker(plan: TilePlan, out_dir: str | Path, job: TileJob) -> None:
    _WORKER.update(plan=plan, out_dir=out_dir, job=job)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which stops us
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _stop)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


def _worker_job(k: int) -> tuple[int, float]:
    t0 = time.perf_counter()
    try:
        _WORKER["busy"] = True  # a stop now raises _Stopped, for tile_job's clean-up
        tile_job(_WORKER["plan"], k, _WORKER["out_dir"], _WORKER["job"])
    except _Stopped as e:  # the tile's temporary folder is gone (tile_job's clean-up)
        os._exit(128 + int(e.args[0]))
    finally:
        _WORKER["busy"] = False
    return k, time.perf_counter() - t0


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Stop the pool's workers now (each removes the tile it was writing), not after their
    tiles: the parent is being interrupted or terminated."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        p.join(timeout=30)
    # wait for the pool's manager thread to see its workers gone and close its wake-up
    # pipe: left running, it races the interpreter's exit hook, which wakes it through that
    # pipe while it closes it (an ignored "OSError: Bad file descriptor" traceback at exit,
    # a CPython race of concurrent.futures up to 3.11)
    pool.shutdown(wait=True, cancel_futures=True)


def run_tiles(plan: TilePlan, out_dir: str | Path, job: TileJob | None = None, *,
              jobs: int | None = None, only: list[int] | None = None,
              progress=lambda msg: None) -> dict[int, float]:
    """Run tile jobs in a process pool of ``jobs`` workers (default the CPU count); returns
    each tile's seconds."""
    job = job or TileJob()
    ids = list(range(len(plan.tiles))) if only is None else list(only)
    workers = max(1, min(jobs or os.cpu_count() or 1, len(ids)))
    done: dict[int, float] = {}
    if workers == 1:
        for k in ids:
            t0 = time.perf_counter()
            tile_job(plan, k, out_dir, job)
            done[k] = time.perf_counter() - t0
            progress(f"tile {k} ({plan.tiles[k].name}) done in {done[k]:.1f} s")
        return done
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                             initargs=(plan, out_dir, job)) as pool:
        try:  # submit, not map: map cancels its futures when interrupted, and the pool's
            # manager then fails marking them broken once the workers are stopped
            futures = [pool.submit(_worker_job, k) for k in ids]
            for f in futures:
                k, sec = f.result()
                done[k] = sec
                progress(f"tile {k} ({plan.tiles[k].name}) done in {sec:.1f} s")
        except BaseException:
            _stop_workers(pool)
            raise
    return done


# -- the index -------------------------------------------------------------------------------
def tile_entry(plan: TilePlan, tile: Tile, job: TileJob) -> dict[str, Any]:
    """A tile's row in the index (JSON-ready)."""
    w, h = tile.size
    W = plan.sheet.size_mm[0]
    name = f"{plan.sheet.name}-t{tile.row:03d}-{tile.column:03d}"
    files = {k: f"{tile.name}/{v}" for k, v in _tile_files(name, job).items()}
    return {
        "id": tile.id, "row": tile.row, "column": tile.column, "name": tile.name,
        "design_name": name,
        "offset_mm": list(tile.offset),
        "master_offset_mm": [W - tile.offset[0] - w, tile.offset[1]],
        "bbox_mm": [tile.offset[0], tile.offset[1], tile.offset[0] + w, tile.offset[1] + h],
        "size_mm": [w, h],
        "area_mm2": tile.outline.area,
        "dimple_count": len(tile.centers),
        "outline_points": len(tile.outline.pieces),
        "features": [f.id for f in tile.features],
        "datums": tile_datums(tile),
        "files": files,
    }


def index_dict(plan: TilePlan, job: TileJob, jobs_lines: list[str]) -> dict[str, Any]:
    sheet = plan.sheet
    lat = sheet.lattice
    return {
        "sheet": sheet.name,
        "design_file": SHEET_FILE,
        "sheet_size_mm": list(sheet.size_mm),
        "tile_size_mm": list(plan.tile_size),
        "shape": {"rows": plan.shape[0], "columns": plan.shape[1]},
        "dimple_count": len(lat),
        "lattice": {"origin_mm": lat.origin.tolist(), "pitch_mm": sheet.pitch_mm,
                    "row_spacing_mm": sheet.pitch_mm * math.sqrt(3) / 2},
        "seams_mm": {"x": list(plan.seams_x), "y": list(plan.seams_y)},
        "seam_rule": ("a dimple belongs to the tile whose window holds its centre; seams on "
                      "x = o_x + (j + 1/4) pitch and y = o_y + (2 j + 1/2) row spacing; a "
                      "tile's plate is the union of its sites' Voronoi cells cut by the sheet"),
        "frames": ("offset_mm: sheet position of the tile frame's origin; substrate files are "
                   "in the tile frame, master files mirrored in it (x -> w - x): a master "
                   "tile sits at master_offset_mm on the mirrored sheet"),
        "join": join_rule(sheet),
        "spec_sheet": TILES_PDF,
        "polarities": list(job.polarities),
        "formats": sorted(job.formats),
        "jobs": jobs_lines,
        "plan": plan_key(plan, job),
        "tiles": [tile_entry(plan, t, job) for t in plan.tiles],
    }


def write_index(plan: TilePlan, out_dir: str | Path, job: TileJob,
                jobs_lines: list[str]) -> list[Path]:
    """``tiles.json``, ``tiles.csv``, ``jobs.txt`` and the sheet's design file."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = index_dict(plan, job, jobs_lines)
    rows = [",".join(CSV_COLUMNS)]
    for t in data["tiles"]:
        b = t["bbox_mm"]
        rows.append(",".join([str(t["id"]), str(t["row"]), str(t["column"]), t["name"],
                              f"{t['offset_mm'][0]:.9f}", f"{t['offset_mm'][1]:.9f}",
                              *(f"{v:.9f}" for v in b), str(t["dimple_count"]),
                              ";".join(t["files"].values())]))
    from ..export.spec_tiles import write_tiles_sheet

    polys = [np.asarray([pc.p0 for pc in t.outline.pieces]) + np.asarray(t.offset)
             for t in plan.tiles]
    return [plan.sheet.save(out / SHEET_FILE),
            atomic_write_text(out / INDEX_JSON, json.dumps(data, indent=2) + "\n"),
            atomic_write_text(out / INDEX_CSV, "\n".join(rows) + "\n"),
            atomic_write_text(out / JOBS_TXT, "\n".join(jobs_lines) + "\n"),
            write_tiles_sheet(plan.sheet, data, polys, out / TILES_PDF)]



# -- the output folder ---------------------------------------------------------------------
def plan_key(plan: TilePlan, job: TileJob) -> dict[str, Any]:
    """What makes two plans the same: the sheet, the tile size and what each job writes."""
    return {"design": json.loads(json.dumps(plan.sheet.to_dict())),
            "tile_size_mm": list(plan.tile_size), "polarities": list(job.polarities),
            "formats": sorted(job.formats), "stl_tolerance_mm": job.stl_tolerance_mm,
            "stl_vertices": job.stl_vertices}


def claim_tiles_dir(out_dir: str | Path, plan: TilePlan, job: TileJob, *,
                    force: bool = False) -> bool:
    """Check that ``out_dir`` may take this plan's files; True when it already holds the
    same plan's index. A folder holding another plan is refused, or with ``force`` its
    index and tile folders are removed; a folder holding anything else is always refused
    (files this tool did not write are never removed)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is not a folder; tiles go into a folder")
    if not out.exists():
        return False
    index = out / INDEX_JSON
    if not index.exists():
        if any(out.iterdir()):
            raise OutputError(f"{out}: holds files but no {INDEX_JSON}; tiles go into an "
                              "empty folder or one holding a tile plan")
        return False
    try:
        old = json.loads(index.read_text(encoding="utf-8"))
        same = old.get("plan") == plan_key(plan, job)
    except (OSError, ValueError, AttributeError, RecursionError):
        old, same = {}, False
    if same:
        return True
    if not force:
        raise OutputExistsError(f"{out}: holds the tiles of another plan (sheet "
                                f"{old.get('sheet', '?')!s:.40}, tile size "
                                f"{old.get('tile_size_mm', '?')}); use another --out or --force")
    _remove_tiles(out, old)
    for name in (INDEX_JSON, INDEX_CSV, JOBS_TXT, SHEET_FILE, TILES_PDF):
        (out / name).unlink(missing_ok=True)
    return False


def _remove_tiles(out: Path, old: dict[str, Any]) -> None:
    """Remove the tile folders the old index lists, each only when a tile job provably
    wrote everything in it (:func:`~.outdir.owned_tile_folder`); otherwise refuse, naming
    them, before anything is removed."""
    tiles = old.get("tiles") if isinstance(old.get("tiles"), list) else []
    names = [t.get("name") for t in tiles if isinstance(t, dict)]
    names = [n for n in names if isinstance(n, str) and n.startswith("tile-") and "/" not in n
             and os.path.lexists(out / n)]
    owned = {n: owned_tile_folder(out / n) for n in names}
    foreign = [n for n, files in owned.items() if files is None]
    if foreign:
        raise OutputExistsError(f"{out}: --force replaces only tiles this tool wrote; "
                                f"{shown_names(foreign)} hold(s) other files: move them or "
                                "choose another --out")
    for n, files in owned.items():
        for f in files or []:
            (out / n / f).unlink(missing_ok=True)
        (out / n).rmdir()
