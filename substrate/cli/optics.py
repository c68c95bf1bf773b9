"""``substrate optics``: lighting coverage, echo and shape sensitivity of a design's dimples."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..optics import PET_INDEX, Film, optics_summary, plot_echo
from .common import EXIT_OK, add_design_args, design_from_args


def register(sub: Any) -> None:
    p = sub.add_parser(
        "optics",
        help="lighting directions of the dimples: coverage, mask echo, sensitivity to shape errors",
        description="Lighting coverage, the largest primary-echo angle of a mask (seed Fig. 6) "
                    "and how radius and sag errors turn into lighting-direction errors.",
    )
    add_design_args(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="write the echo plot (primary, echo and their angle across the cap)")
    p.add_argument("--gap-um", type=float, default=0.0, metavar="UM",
                   help="air gap between the rim plane and the film (default 0)")
    p.add_argument("--film-um", type=float, default=0.0, metavar="UM",
                   help="film thickness under the ink, i.e. ink on the film's top face "
                        "(default 0: ink facing the dimples)")
    p.add_argument("--film-index", type=float, default=None, metavar="N",
                   help="refractive index of the film (default 1.65, PET)")
    p.add_argument("--view-tilt", type=float, default=None, metavar="DEG",
                   help="also report how a view tilted by DEG about x warps the map (seed Eq. 7)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    design = design_from_args(args)
    film = Film(gap_mm=args.gap_um * 1e-3, thickness_mm=args.film_um * 1e-3,
                index=PET_INDEX if args.film_index is None else args.film_index)
    out = optics_summary(design, film, args.view_tilt)
    if args.plot is not None:
        out["plot"] = str(plot_echo(design, args.plot, film))
    if args.json:
        print(json.dumps(out, indent=2))
        return EXIT_OK
    t = out["tolerance"]
    ink = ("at the rim plane" if film.ink_height_mm == 0
           else f"{film.ink_height_mm * 1e3:g} um above the rim")
    rows = [
        ("design", f"{out['design']}: {design.dimple_diameter_mm:g} mm dimples, "
                   f"{out['subtended_angle_deg']:g} deg caps, "
                   f"R = {out['sphere_radius_mm']:.4f} mm, "
                   f"sag {out['sag_um']:.1f} um"),
        ("lighting coverage", f"{out['lighting_coverage_deg']:.2f} deg cone "
                              f"(light up to {out['max_light_angle_deg']:.2f} deg off the normal)"),
        ("max echo deviation", f"{out['max_echo_deviation_deg']:.2f} deg at "
                               f"r = {out['max_echo_at_radius_mm']:.4f} mm (ink {ink})"),
        ("per 1 % radius", f"{out['deg_per_percent_radius']:.3f} deg (rim diameter held)"),
        ("per 1 um sag", f"{out['deg_per_um_sag']:.4f} deg (rim diameter held); "
                         f"{out['deg_per_um_sag_radius_held']:.4f} deg at the cone edge "
                         "(radius held)"),
        ("per 1 um mask offset", f"{out['deg_per_um_lateral_offset']:.4f} deg at the rim"),
        ("mask pixel (32/dimple)", f"{out['mask_pixel_deg_at_centre_32']:.2f} deg at the centre"),
        ("tolerances imply", f"{t['from_radius_deg']:.3f} deg from radius +-{t['radius_pct']:g} %, "
                             f"{t['from_sag_deg']:.3f} deg from sag +-{t['sag_um']:g} um; "
                             f"worst case {t['worst_case_deg']:.3f} deg "
                             f"(tolerance {t['lighting_tolerance_deg']:g} deg)"),
    ]
    if out["cross_dimple_echo"]:
        rows.append(("warning", "incoming rays through one dimple's mask reach its neighbour; "
                                "those echoes are not modelled"))
    if "view_warp" in out:
        w = out["view_warp"]
        rows.append((f"view tilted {w['view_tilt_deg']:g} deg",
                     f"map turns by up to {w['max_change_deg']:.2f} deg; off the x = 0 slice it "
                     f"departs from a pure rotation by up to {w['max_warp_deg']:.2f} deg"))
    if "plot" in out:
        rows.append(("plot", out["plot"]))
    for k, v in rows:
        print(f"{k:24s} {v}")
    return EXIT_OK
