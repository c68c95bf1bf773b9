"""``substrate build``: STEP, STL and the order package of a design."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..export import WRITERS
from ..export.gds_levels import LEVEL_MAPS
from ..export.stl_vertices import PLACEMENTS
from ..pipeline import BuildOptions, build
from ..pipeline.options import large_help
from .common import (
    EXIT_OK,
    POLARITY_CHOICES,
    add_design_args,
    add_mask_args,
    add_reflectance_args,
    design_and_notes,
    mask_options,
    polarities_arg,
    print_artifacts,
    progress,
    reflectance_options,
)


def register(sub: Any) -> None:
    p = sub.add_parser("build", help="build STEP, STL and the order package of a design")
    add_design_args(p)
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (default out/<name>)")
    p.add_argument("--polarity", choices=POLARITY_CHOICES, default="both")
    p.add_argument("--formats", default=",".join(WRITERS),
                   help=f"comma list of {', '.join(WRITERS)}")
    p.add_argument("--stl-tolerance-um", type=float, default=1.0, metavar="UM",
                   help="STL chordal tolerance, a guarantee (default 1 um)")
    p.add_argument("--stl-vertices", choices=PLACEMENTS, default="inscribed",
                   help="cap vertices on the sphere (default), or centring the chordal error on "
                        "it: mean deviation 0, for an inspection reference")
    p.add_argument("--heightmap-pixel-um", type=float, default=None, metavar="UM",
                   help="pixel pitch of the height map and sag tables (default 10 um)")
    p.add_argument("--gds-levels", type=int, default=None, metavar="N",
                   help="height levels of the grayscale GDSII (default: the fewest whose "
                        "quantisation holds the form RMS and PV, at most 255; fewer refused)")
    p.add_argument("--gds-level-map", choices=LEVEL_MAPS, default="datatype",
                   help="a level per datatype of layer 100 (default) or per layer 100 + k")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty output folder")
    p.add_argument("--allow-large", action="store_true", help=large_help())
    add_mask_args(p)
    add_reflectance_args(p)
    p.set_defaults(func=run)


def options_from_args(args: argparse.Namespace, design_notes: tuple[str, ...] = ()
                      ) -> BuildOptions:
    """The build's options the flags give; ``design_notes``: how they derived the design."""
    return BuildOptions(
        polarities=polarities_arg(args.polarity),
        formats=frozenset(f for f in args.formats.split(",") if f.strip()),
        stl_tolerance_mm=args.stl_tolerance_um * 1e-3,
        stl_vertices=args.stl_vertices,
        heightmap_pixel_um=args.heightmap_pixel_um,
        mask=mask_options(args),
        allow_large=args.allow_large,
        reflectance=reflectance_options(args),
        gds_levels=args.gds_levels,
        gds_level_map=args.gds_level_map,
        design_notes=design_notes,
    )


def run(args: argparse.Namespace) -> int:
    design, notes = design_and_notes(args)
    out = args.out or Path("out") / design.name
    options = options_from_args(args, notes)
    options.check(design)  # refuse before the first line of progress
    t0 = time.perf_counter()
    progress(f"design {design.name}: {design.dimple_count} dimples of "
             f"{design.dimple_diameter_mm:g} mm at {design.pitch_mm:g} mm pitch -> {out}")
    ctx = build(design, out, options, force=args.force, progress=progress)
    print(f"{'file':48s} {'size':>10s}  role")
    print_artifacts(ctx.artifacts, 48)
    print(f"{'manifest.json':48s} {'':>10s}  index of the above with sha256")
    print(f"built in {time.perf_counter() - t0:.1f} s -> {out}")
    return EXIT_OK
