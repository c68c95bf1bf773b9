"""``substrate mask``: the registration artwork of a built design for another mirror mode or
printer scale, and the reflectance film.

``substrate mask --design DIR/manifest.json [--toner-side down|up] [--scale-x F]
[--scale-y F] [--reflectance FILE.ptm ...] --out DIR2`` writes it with its own
``manifest.json`` (the build's roles ``mask_pdf``, ``mask_svg``, ``mask_dxf``, ``mask_gds``,
``fiducials_csv``, and ``reflectance_film_pdf``, ``reflectance_film_tiff`` with a function).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..io import sha256_file
from ..model.design import load_design
from ..model.polarity import Polarity
from ..pipeline import BuildContext, BuildOptions, claim_out_dir, write_manifest
from ..pipeline.stages import stage_mask, stage_reflectance
from .common import (
    EXIT_OK,
    POLARITY_NAMES,
    add_mask_args,
    add_reflectance_args,
    mask_options,
    print_artifacts,
    progress,
    reflectance_options,
)


def register(sub: Any) -> None:
    p = sub.add_parser("mask", help="mask registration artwork of a design, for a mirror mode "
                                    "and printer scale",
                       description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("--design", type=Path, required=True, metavar="FILE",
                   help="a build's manifest.json (or a design file)")
    p.add_argument("--polarity", choices=POLARITY_NAMES[::-1], default="substrate",
                   help="the part the mask is laid on (default: the substrate)")
    add_mask_args(p)
    add_reflectance_args(p)
    p.add_argument("--out", type=Path, required=True, metavar="DIR2", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty output folder")
    p.add_argument("--allow-large", action="store_true",
                   help="read a reflectance capture whose memory estimate is above the budget "
                        "(40 %% of this machine's memory)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    design = load_design(args.design)
    mask = mask_options(args, polarity=Polarity(args.polarity))
    options = BuildOptions(polarities=(mask.polarity,), mask=mask,
                           reflectance=reflectance_options(args))
    if options.reflectance is not None:  # refuse before the output folder is touched
        options.reflectance.check(design, mask.polarity, mask.lattice)
    with claim_out_dir(args.out, force=args.force, stem=design.name) as out:
        ctx = BuildContext(design=design, out_dir=out, options=options, progress=progress)
        stage_mask(ctx)
        stage_reflectance(ctx)
        ctx.extra["source"] = {"design_file": str(args.design),
                               "sha256": sha256_file(args.design)}
        write_manifest(ctx)
    print_artifacts(ctx.artifacts, 40)
    print(f"{'manifest.json':40s} {'':>10s}  index of the above with sha256")
    return EXIT_OK
