"""``substrate profile``: a reference cross-section of the design (CSV: x_mm, z_um)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import DesignError
from ..export.profiles import (
    fiducial_line,
    lattice_line,
    point_line,
    reference_profile,
    write_reference_csv,
)
from ..model.polarity import Polarity
from .common import EXIT_OK, POLARITY_NAMES, add_design_args, design_from_args, manifest_path


def register(sub: Any) -> None:
    p = sub.add_parser("profile", help="a reference cross-section of the design (CSV: x_mm, z_um)")
    add_design_args(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--line",
        choices=("row_x", "row_60", "row_120"),
        default=None,
        help="a lattice row through dimple centres (default row_x)",
    )
    g.add_argument(
        "--fiducials",
        nargs=2,
        metavar=("ID_A", "ID_B"),
        help="from one fiducial to another (DESIGN_FILE must be a build manifest)",
    )
    g.add_argument(
        "--points",
        nargs=4,
        type=float,
        metavar=("X0", "Y0", "X1", "Y1"),
        help="between two plan points (mm)",
    )
    p.add_argument("--through", type=int, metavar="INDEX", help="dimple the row passes through")
    p.add_argument(
        "--step-um", type=float, default=1.0, metavar="UM", help="sampling step (default 1)"
    )
    p.add_argument("--polarity", choices=POLARITY_NAMES, help="default: the design's")
    p.add_argument("--tip-radius-um", type=float, metavar="UM", help="add the trace of this stylus")
    p.add_argument("--out", type=Path, metavar="FILE.csv", help="output file (default: stdout)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    design_file = args.design_file and str(manifest_path(Path(args.design_file)))
    design = design_from_args(args, design_file)
    if args.fiducials:
        if not design_file:
            raise DesignError("--fiducials needs DESIGN_FILE to be a build's manifest.json")
        line = fiducial_line(design, design_file, *args.fiducials)
    elif args.points:
        x0, y0, x1, y1 = args.points
        line = point_line(design, (x0, y0), (x1, y1))
    else:
        line = lattice_line(design, args.line or "row_x", through=args.through)
    prof = reference_profile(
        design,
        line,
        polarity=args.polarity and Polarity(args.polarity),
        step_mm=args.step_um * 1e-3,
        tip_radius_um=args.tip_radius_um,
    )
    if args.out:
        write_reference_csv(args.out, prof)
        print(
            f"{args.out}: {len(prof.x_mm)} points along {line.name} ({line.length_mm:.3f} mm), "
            f"{prof.polarity}, {len(prof.crossings)} dimples crossed",
            file=sys.stderr,
        )
    else:
        sys.stdout.write(prof.to_csv_text())
    return EXIT_OK
