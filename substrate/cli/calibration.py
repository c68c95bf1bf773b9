"""``substrate calibration``: the printer calibration sheet that measures the factor ``F``
of ``substrate mask --scale-x F --scale-y F``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from registration.artwork import write_dxf, write_gds, write_pdf, write_svg
from registration.calibration import calibration_artwork, parse_sheet

from ..pipeline import claim_out_dir
from ..pipeline.context import artifact_entry
from ..pipeline.manifest import tool_header, write_json_manifest
from .common import EXIT_OK, print_artifacts


def register(sub: Any) -> None:
    c = sub.add_parser("calibration", help="printer calibration sheet: scale bars and verniers")
    c.add_argument("--sheet", default="A4", help="A4, A3, letter, legal or WxH in mm (default A4)")
    c.add_argument("--scale-x", type=float, default=1.0, metavar="F",
                   help="draw for this printer x factor (to verify a calibration)")
    c.add_argument("--scale-y", type=float, default=1.0, metavar="F")
    c.add_argument("--gds", action="store_true", help="also write GDSII")
    c.add_argument("--out", type=Path, default=Path("out") / "calibration", metavar="DIR",
                   help="output folder (default out/calibration)")
    c.add_argument("--force", action="store_true", help="overwrite a non-empty output folder")
    c.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    sheet = parse_sheet(args.sheet)
    art, info = calibration_artwork(sheet, scale_x=args.scale_x, scale_y=args.scale_y)
    with claim_out_dir(args.out, force=args.force, stem="calibration") as out:
        what = (f"calibration sheet {sheet[0]:g} x {sheet[1]:g} mm, bars {info['bars_mm']['x']} "
                f"and {info['bars_mm']['y']} mm")
        writers = [("pdf", write_pdf), ("svg", write_svg), ("dxf", write_dxf)]
        if args.gds:
            writers.append(("gds", write_gds))
        artifacts = {}
        for ext, w in writers:
            artifacts[f"calibration_{ext}"] = artifact_entry(
                out, w(art, out / f"calibration.{ext}"), f"{what}; print at 100 % / actual size")
        write_json_manifest(out, {**tool_header(), "calibration": info,
                                  "artifacts": dict(sorted(artifacts.items()))})
    print_artifacts(artifacts, 40)
    print(f"measure the bars, then: substrate mask --design DIR/manifest.json --scale-x F "
          f"--scale-y F --out DIR2 (F = {args.scale_x:g} x measured / drawn)")
    return EXIT_OK
