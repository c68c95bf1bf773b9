"""``substrate check``: a measured scan against its design, dimple by dimple.

Exit codes: 0 every dimple checked passes, 1 any fails, 2 the scan or design cannot be read
or the scan crosses no whole dimple (nothing to check).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

from ..metrology.check import CheckResult, check_scan, write_report
from ..metrology.scan import read_scan
from ..model.design import Design, Tolerances, load_design
from .common import manifest_path

#: command-line tolerance overrides -> Tolerances fields
TOL_OPTIONS = {
    "tol_radius_pct": ("radius_pct", "PCT", "sphere radius, +/- percent"),
    "tol_sag_um": ("sag_um", "UM", "sag, +/- um"),
    "tol_pitch_um": ("pitch_um", "UM", "pitch between neighbours, +/- um"),
    "tol_form_rms_um": ("form_rms_um", "UM", "form residual RMS, at most (um)"),
    "tol_lighting_deg": ("lighting_deg", "DEG", "lighting-direction error, at most (deg)"),
}


def register(sub: Any) -> None:
    p = sub.add_parser(
        "check", help="check a profilometer scan against the design, dimple by dimple"
    )
    p.add_argument("scan", type=Path, metavar="SCAN", help="the instrument's file, as exported")
    p.add_argument(
        "--design",
        type=Path,
        required=True,
        metavar="PATH",
        help="a build's manifest.json (or its folder), or a design file",
    )
    p.add_argument(
        "--polarity",
        choices=("auto", "master", "substrate"),
        default="auto",
        help="caps standing up (master) or dimples cut in (substrate); default: from the scan",
    )
    p.add_argument(
        "--tip-radius-um",
        type=float,
        metavar="UM",
        help="stylus tip radius (default: the file's, if it gives one)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--report", type=Path, metavar="FILE.png", help="write a PNG report")
    p.add_argument(
        "--x-unit", metavar="UNIT", help="unit of a text file's x column (m, mm, um, nm)"
    )
    p.add_argument("--z-unit", metavar="UNIT", help="unit of a text file's z column")
    p.add_argument(
        "--row", type=int, metavar="N", help="row of an areal map to check (default middle)"
    )
    p.add_argument(
        "--z-column",
        type=int,
        default=1,
        metavar="K",
        help="column of a text file holding z (default 1, the second)",
    )
    for dest, (_, meta, text) in TOL_OPTIONS.items():
        p.add_argument(
            "--" + dest.replace("_", "-"),
            dest=dest,
            type=float,
            metavar=meta,
            help=f"tolerance: {text} (default: the design's)",
        )
    p.set_defaults(func=run)


def _tolerances(design: Design, args: argparse.Namespace) -> Tolerances:
    changes = {
        f: getattr(args, dest)
        for dest, (f, _, _) in TOL_OPTIONS.items()
        if getattr(args, dest) is not None
    }
    return dataclasses.replace(design.tolerances, **changes) if changes else design.tolerances


def run(args: argparse.Namespace) -> int:
    design = load_design(manifest_path(args.design))
    tol = _tolerances(design, args)
    scan = read_scan(
        args.scan, x_unit=args.x_unit, z_unit=args.z_unit, row=args.row, z_column=args.z_column
    )
    result = check_scan(
        scan, design, polarity=args.polarity, tip_radius_um=args.tip_radius_um, tolerances=tol
    )
    if args.report:
        write_report(result, args.report)
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        _print_table(result)
    if args.report:
        print(f"report: {args.report}", file=sys.stderr)
    if result.checked_nothing:
        print(
            f"substrate: error: {args.scan}: {result.reasons[0]}; nothing to check",
            file=sys.stderr,
        )
    return result.exit_code


def _f(v: Any, fmt: str) -> str:
    if v is None:
        width = "".join(ch for ch in fmt.split(".")[0] if ch.isdigit())
        return "-".rjust(int(width) if width else 1)
    return format(v, fmt)


def _print_table(result: CheckResult) -> None:
    s, lev = result.scan, result.leveling
    d0 = result.design
    print(
        f"scan    {s['source']}: {s['format']}, {s['points']} points over {s['length_mm']:.4f} mm, "
        f"tip {_f(s['tip_radius_um'], 'g')} um ({s['tip_radius_source']})"
    )
    print(
        f"design  {d0.name}: R {d0.cap.radius_mm:.4f} mm, sag {d0.cap.sag_mm * 1e3:.2f} um, "
        f"pitch {d0.pitch_mm:g} mm; polarity {result.polarity} ({result.polarity_source})"
    )
    print(
        f"level   {lev['method']}: tilt {lev['tilt_um_per_mm']:.4g} um/mm removed, offset "
        f"{lev['offset_um']:.4g} um, land RMS {_f(lev['land_rms_um'], '.3f')} um"
    )
    print(
        f"{'#':>3} {'x_mm':>10} {'R_mm':>8} {'dR_%':>6} {'sag_um':>8} {'dsag':>6} {'width':>7} "
        f"{'rms_um':>6} {'pv_um':>6} {'apex_off':>8}  verdict"
    )
    for d in result.dimples:
        print(
            f"{d.index:>3} {d.x_mm:>10.4f} {_f(d.radius_mm, '8.4f')} "
            f"{_f(d.radius_dev_pct, '+6.2f')} "
            f"{_f(d.sag_um, '8.2f')} {_f(d.sag_dev_um, '+6.2f')} {_f(d.width_mm, '7.4f')} "
            f"{_f(d.form_rms_um, '6.3f')} {_f(d.form_pv_um, '6.3f')} "
            f"{d.apex_offset_mm * 1e3:8.1f}  "
            f"{d.verdict.upper()}"
        )
        for r in d.reasons:
            print(f"      - {r}")
    pairs = result.pitch.get("pairs", [])
    if pairs:
        print(
            "pitch   "
            + ", ".join(f"{p['pitch_mm']:.5f} ({p['deviation_um']:+.2f} um)" for p in pairs)
        )
    elif result.pitch.get("note"):
        print(f"pitch   {result.pitch['note']}")
    for n in result.notes:
        print(f"note    {n}")
    for r in result.reasons:
        print(f"reason  {r}")
    print(f"verdict {result.verdict.upper()}")
