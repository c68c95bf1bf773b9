"""``substrate check``: measured scans against their design, dimple by dimple.

Exit codes: 0 every dimple checked is proven in tolerance, 1 any is proven out, 3 none is
proven out but some are not proven in (inconclusive), 2 a scan or the design cannot be read,
or nothing could be checked.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import OptionError, OutputError
from ..metrology.check import CheckOptions, CheckResult
from ..metrology.check.areal import MAP_FRAMES
from ..metrology.check.params import DEFAULTS
from ..metrology.check.result import PolarityChoice, overall_exit, overall_verdict
from ..metrology.check.run import check_files, report_paths, write_csv, write_reports
from ..model.design import Design, Tolerances, load_design
from ..model.panel import choose_part
from ..model.polarity import Polarity
from .common import (
    EXIT_INVALID,
    POLARITY_NAMES,
    add_scan_memory_arg,
    check_outputs,
    coordinate_mm,
    manifest_path,
    progress,
)

#: command-line tolerance overrides -> Tolerances fields
TOL_OPTIONS = {
    "tol_radius_pct": ("radius_pct", "PCT", "sphere radius, +/- percent"),
    "tol_sag_um": ("sag_um", "UM", "sag, +/- um"),
    "tol_pitch_um": ("pitch_um", "UM", "pitch and position on the lattice, +/- um"),
    "tol_form_rms_um": ("form_rms_um", "UM", "form residual RMS, at most (um)"),
    "tol_lighting_deg": ("lighting_deg", "DEG", "lighting-direction error, at most (deg)"),
}

#: the operator's and the instrument's inputs to the uncertainty -> CheckOptions fields
U_OPTIONS = {
    "apex_tol_um": ("UM", "how far a line scan may lie from the apexes it crosses (or from "
                    f"where --line states it), default {DEFAULTS.apex_tol_um:g}"),
    "tip_u_um": ("UM", "standard uncertainty of the tip radius (default 10 %% of it)"),
    "lateral_u_pct": ("PCT", "standard uncertainty of the lateral scale, default "
                      f"{DEFAULTS.lateral_u_pct:g} %%"),
    "z_u_pct": ("PCT", "standard uncertainty of the height scale (default 0: exact)"),
    "stage_u_um": ("UM", "standard uncertainty of stated line positions (stage), default "
                   f"{DEFAULTS.stage_u_um:g}"),
}


def register(sub: Any) -> None:
    p = sub.add_parser(
        "check", help="check profilometer scans or areal maps against the design, dimple by dimple"
    )
    p.add_argument("scan", type=Path, nargs="+", metavar="SCAN",
                   help="the instrument's files, as exported (several scans of one part)")
    p.add_argument("--design", type=Path, required=True, metavar="PATH",
                   help="a build's manifest.json (or its folder), or a design file")
    p.add_argument("--polarity", choices=("auto", *POLARITY_NAMES), default="auto",
                   help="caps standing up (master) or dimples cut in (substrate); "
                        "default: from the scan")
    p.add_argument("--tip-radius-um", type=float, metavar="UM",
                   help="stylus tip radius (default: the file's, if it gives one)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--report", type=Path, metavar="FILE.png", help="write a PNG report")
    p.add_argument("--csv", type=Path, metavar="FILE.csv", help="write a per-dimple CSV")
    p.add_argument("--x-unit", metavar="UNIT",
                   help="unit of a text file's x column (m, mm, um, nm)")
    p.add_argument("--z-unit", metavar="UNIT", help="unit of a text file's z column")
    p.add_argument("--pixel-um", type=float, metavar="UM",
                   help="pixel size of a bare height matrix (text rows of heights, no header)")
    p.add_argument("--row", type=int, metavar="N",
                   help="check only this row of an areal map, as a line")
    p.add_argument("--z-column", type=int, default=1, metavar="K",
                   help="column of a text file holding z (default 1, the second)")
    p.add_argument("--line", type=coordinate_mm, nargs=4, action="append",
                   metavar=("X0", "Y0", "X1", "Y1"),
                   help="where a line scan ran, in part coordinates (mm): its first point at "
                        "(X0, Y0), towards (X1, Y1); once per SCAN, in order")
    p.add_argument("--origin", type=coordinate_mm, nargs=2, metavar=("X0", "Y0"),
                   help="part position (mm) of an areal map's first point")
    p.add_argument("--map-frame", choices=MAP_FRAMES, default="part",
                   help="an areal map's x, y: part coordinates (default), or the master's "
                        "mirrored file frame")
    p.add_argument("--part", metavar="K",
                   help="a panel's part the scan is of: its number (1, 2, ...) or id (P03); "
                        "--line and --origin are then that part's own part coordinates (a "
                        "diced part on the stage), or the panel's with --panel-frame")
    p.add_argument("--panel-frame", action="store_true",
                   help="--line and --origin are in panel coordinates (the undiced panel)")
    for dest, (meta, text) in U_OPTIONS.items():
        p.add_argument("--" + dest.replace("_", "-"), dest=dest, type=float, metavar=meta,
                       help=text)
    for dest, (_, meta, text) in TOL_OPTIONS.items():
        p.add_argument("--" + dest.replace("_", "-"), dest=dest, type=float, metavar=meta,
                       help=f"tolerance: {text} (default: the design's)")
    add_scan_memory_arg(p)
    p.set_defaults(func=run)


def _tolerances(design: Design, args: argparse.Namespace) -> Tolerances:
    changes = {f: getattr(args, dest) for dest, (f, _, _) in TOL_OPTIONS.items()
               if getattr(args, dest) is not None}
    return dataclasses.replace(design.tolerances, **changes) if changes else design.tolerances


def _options(args: argparse.Namespace) -> CheckOptions:
    given = {k: getattr(args, k) for k in U_OPTIONS if getattr(args, k) is not None}
    return dataclasses.replace(DEFAULTS, **given)


def _outputs(args: argparse.Namespace) -> None:
    """Refuse output places before any work (:func:`.common.check_outputs`)."""
    outs = {"report": args.report, "csv": args.csv}
    if args.report is not None:  # one report per result: at most one per scan
        outs.update({f"report (its file {k})": q for k, q in
                     enumerate(report_paths(args.report, len(args.scan))[1:], start=2)})
    check_outputs(args.scan, outs)
    if args.line is not None and len(args.line) != len(args.scan):
        raise OptionError(f"--line is given {len(args.line)} times for {len(args.scan)} "
                          "scans: once per SCAN, in order")


class _Part(NamedTuple):
    """What ``--part`` and ``--panel-frame`` give: the design checked, its manifest entry
    (None: not a panel's part), the ``--line`` and ``--origin`` positions in its coordinates."""

    design: Design
    entry: dict | None
    lines: list | None
    origin: list | None


def _part(args: argparse.Namespace, design: Design) -> _Part:
    """A panel's part ``--part K``: its design, its manifest entry; positions moved from
    panel to part coordinates with ``--panel-frame``."""
    design, p = choose_part(design, args.part)
    if p is None:
        if args.panel_frame:
            raise OptionError("--panel-frame needs a panel design and --part K")
        return _Part(design, None, args.line, args.origin)
    ox, oy = p.offset if args.panel_frame else (0.0, 0.0)
    lines = args.line and [[x0 - ox, y0 - oy, x1 - ox, y1 - oy] for x0, y0, x1, y1 in args.line]
    origin = args.origin and [args.origin[0] - ox, args.origin[1] - oy]
    w, h = design.size_mm
    for x, y in [xy for ln in lines or [] for xy in (ln[:2], ln[2:])] + (
            [origin] if origin else []):
        if not (-1e-9 <= x <= w + 1e-9 and -1e-9 <= y <= h + 1e-9):
            where = "panel" if args.panel_frame else "part"
            raise OptionError(f"--line/--origin point ({x + ox:g}, {y + oy:g}) in {where} "
                              f"coordinates lies outside part {p.id} ({w:g} x {h:g} mm at "
                              f"{p.offset[0]:g}, {p.offset[1]:g} on the panel)")
    return _Part(design, {**p.to_dict(), "frame": "panel" if args.panel_frame else "part"},
                 lines, origin)


def _polarity(name: str) -> PolarityChoice:
    return "auto" if name == "auto" else Polarity(name)


def run(args: argparse.Namespace) -> int:
    design, part, lines, origin = _part(args, load_design(manifest_path(args.design)))
    tol = _tolerances(design, args)
    opts = _options(args)
    _outputs(args)
    results = check_files(
        args.scan, design, tol=tol, opts=opts, polarity=_polarity(args.polarity),
        tip_radius_um=args.tip_radius_um, lines=lines, origin=origin,
        map_frame=args.map_frame, progress=progress,
        read_options={"x_unit": args.x_unit, "z_unit": args.z_unit, "row": args.row,
                      "z_column": args.z_column, "pixel_um": args.pixel_um},
    )
    if args.json:
        out = results[0].to_json() if len(results) == 1 else {
            "verdict": overall_verdict(results), "results": [r.to_json() for r in results]}
        print(json.dumps(out if part is None else {"part": part, **out}, indent=2))
    else:
        for r in results:
            if part is not None:
                print(f"part    {part['id']} (serial {part['serial']}) of the panel, offset "
                      f"{part['offset_mm'][0]:g}, {part['offset_mm'][1]:g} mm; positions in "
                      f"{part['frame']} coordinates")
            _print_table(r)
    code = overall_exit(results)
    asked = [f"--{f}" for f in ("report", "csv") if getattr(args, f)]
    for r in results:
        if r.checked_nothing:
            print(f"substrate: error: {r.scan.get('source') or r.scan.get('files')}: "
                  f"{r.reasons[0] if r.reasons else 'nothing checked'}; nothing to check"
                  + (f" (no {' or '.join(asked)} written for it)" if asked else ""),
                  file=sys.stderr)
    return _write_outputs(args, [r for r in results if not r.checked_nothing], code)


def _write_outputs(args: argparse.Namespace, results: list[CheckResult], code: int) -> int:
    """The report and CSV asked for, of the results that checked something (none: nothing
    written); a failure to write them is one line and exit 2 (the verdict has been printed)."""
    if not results:
        return code
    try:
        if args.report:
            for p in write_reports(results, args.report):
                print(f"report: {p}", file=sys.stderr)
        if args.csv:
            write_csv(results, args.csv)
            print(f"csv: {args.csv}", file=sys.stderr)
    except (OutputError, OSError) as e:
        print(f"substrate: error: {e}; the verdict above stands", file=sys.stderr)
        return EXIT_INVALID
    return code


def _f(v: Any, fmt: str) -> str:
    if v is None:
        width = "".join(ch for ch in fmt.split(".")[0] if ch.isdigit())
        return "-".rjust(int(width) if width else 1)
    return format(v, fmt)


def _q(d: Any, name: str, fmt: str, ufmt: str) -> str:
    m = d.quantities.get(name)
    if m is None:
        return "-".rjust(len(format(0.0, fmt)) + len(format(0.0, ufmt)) + 1)
    return f"{format(m.value, fmt)}±{format(m.U, ufmt)}"


def _print_head(result: CheckResult) -> None:
    s, d0 = result.scan, result.design
    for one in s.get("scans", [s]):
        line = f"scan    {one['source']}: {one['format']}, {one['points']} points"
        if "length_mm" in one:
            line += (f" over {one['length_mm']:.4f} mm, tip {_f(one.get('tip_radius_um'), 'g')}"
                     f" um ({one.get('tip_radius_source')})")
        print(line)
    print(f"design  {d0.name}: R {d0.cap.radius_mm:.4f} mm, sag {d0.cap.sag_mm * 1e3:.2f} um, "
          f"pitch {d0.pitch_mm:g} mm; polarity {result.polarity} ({result.polarity_source})")
    lev = result.leveling
    if lev.get("method") not in (None, "none"):
        tilt = lev.get("tilt_um_per_mm")
        tilt_s = (", ".join(format(t, ".4g") for t in tilt) if isinstance(tilt, list)
                  else _f(tilt, ".4g"))
        print(f"level   {lev['method']}: tilt {tilt_s} um/mm, "
              f"land RMS {_f(lev.get('land_rms_um'), '.3f')} um")
    u = result.uncertainty
    apex = (f"; apex tolerance {_f(u.get('apex_tol_um'), 'g')} um" if result.kind != "areal"
            else "")
    print(f"rule    pass: value +- U inside the tolerance, fail: value -+ U outside (k = "
          f"{u.get('k', 2):g}){apex}")


def _print_table(result: CheckResult) -> None:
    _print_head(result)
    xy = any(d.y_mm is not None for d in result.dimples)
    print(f"{'#':>3} {'x_mm':>9} " + (f"{'y_mm':>9} " if xy else "")
          + f"{'R_mm':>15} {'dR_%':>6} {'sag_um':>13} {'dsag':>6} {'pos_um':>11} "
          f"{'rms_um':>6} {'e_um':>9}  verdict")
    for d in result.dimples:
        e = d.apex_offset_range_um
        print(f"{d.index:>3} {d.x_mm:>9.4f} " + (f"{_f(d.y_mm, '9.4f')} " if xy else "")
              + f"{_q(d, 'radius_mm', '8.5f', '.4f')} {_f(d.radius_dev_pct, '+6.2f')} "
              f"{_q(d, 'sag_um', '7.2f', '.2f')} {_f(d.sag_dev_um, '+6.2f')} "
              f"{_q(d, 'position_um', '+6.2f', '.1f')} {_f(d.form_rms_um, '6.3f')} "
              f"{(f'{e[0]:.0f}..{e[1]:.0f}' if e else '-'):>9}  {d.verdict.upper()}")
        for r in d.reasons:
            print(f"      - {r}")
        if d.settle:
            print(f"      settle: {d.settle}")
    pm = result.pitch.get("pitch_mm") if result.pitch else None
    if pm is not None:
        print(f"pitch   {pm.value:.5f} +- {pm.U:.5f} mm: {pm.verdict}"
              + (f" ({result.pitch['note']})" if result.pitch.get("note") else ""))
    rot = result.pitch.get("rotation_deg") if result.pitch else None
    if rot is not None:
        t = result.pitch.get("translation_um", [0.0, 0.0])
        print(f"lattice rotation {rot.value:.4f} +- {rot.U:.4f} deg, translation "
              f"{t[0]:+.1f}, {t[1]:+.1f} um")
    if result.partial:
        print(f"partial {len(result.partial)} dimples cut by the map edge (not judged)")
    elif result.pitch.get("note"):
        print(f"pitch   {result.pitch['note']}")
    for n in result.notes:
        print(f"note    {n}")
    for r in result.reasons:
        print(f"reason  {r}")
    print(f"verdict {result.verdict.upper()}")
