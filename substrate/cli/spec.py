"""``substrate spec``: the derived numbers of a design, or of a cap given by two quantities."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ..errors import DesignError
from ..model.design import DEFAULT_PRESET, PRESETS, Design, preset
from ..model.geometry import Cap, solve_cap
from ..model.limits import check_number
from .common import EXIT_OK, size_arg

_UNITS = {"_mm": "mm", "_um": "um", "_deg": "deg", "_mm3": "mm^3"}


def register(sub: Any) -> None:
    p = sub.add_parser("spec",
                       help="derived numbers of a design or of a cap given by two quantities")
    p.add_argument("--preset", choices=sorted(PRESETS))
    p.add_argument("--diameter", type=float, metavar="MM", help="dimple (rim) diameter")
    p.add_argument("--angle", type=float, metavar="DEG",
                   help="subtended angle at the sphere centre")
    p.add_argument("--radius", type=float, metavar="MM", help="sphere radius (radius of curvature)")
    p.add_argument("--sag", type=float, metavar="MM", help="sag (depth) of the cap")
    p.add_argument("--pitch", type=float, metavar="MM")
    p.add_argument("--size", type=size_arg, metavar="WxH", help="plate size (gives dimple_count)")
    p.add_argument("--margin", type=float, metavar="MM")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _given(args: argparse.Namespace, base: Design | None) -> dict[str, float]:
    """The cap quantities to solve from: the flags, completed from the preset or defaults."""
    given = {k: v for k, v in (("diameter_mm", args.diameter), ("angle_deg", args.angle),
                               ("radius_mm", args.radius), ("sag_mm", args.sag)) if v is not None}
    if base is not None and given:
        # cap quantities on the command line override the preset's: diameter and angle
        if "diameter_mm" not in given and len(given) < 2:
            given["diameter_mm"] = base.dimple_diameter_mm
        if "angle_deg" not in given and len(given) < 2:
            given["angle_deg"] = base.subtended_angle_deg
    if not given:
        d = base or preset(DEFAULT_PRESET)
        given = {"diameter_mm": d.dimple_diameter_mm, "angle_deg": d.subtended_angle_deg}
    if len(given) == 1:
        if "angle_deg" not in given:
            given["angle_deg"] = 70.0  # the seed's caps, the design default
        else:
            raise DesignError("give --diameter, --radius or --sag with --angle")
    return given


def _cap_numbers(cap: Cap, pitch: float) -> dict[str, Any]:
    return {
        "dimple_diameter_mm": cap.diameter_mm,
        "subtended_angle_deg": cap.angle_deg,
        "pitch_mm": pitch,
        "land_mm": pitch - cap.diameter_mm,
        "sphere_radius_mm": cap.radius_mm,
        "sag_mm": cap.sag_mm,
        "sag_um": cap.sag_mm * 1e3,
        "rim_radius_mm": cap.rim_radius_mm,
        "max_normal_tilt_deg": cap.max_normal_tilt_deg,
        "max_light_angle_deg": cap.max_light_angle_deg,
        "lighting_coverage_deg": cap.lighting_coverage_deg,
        "cap_volume_mm3": cap.volume_mm3,
    }


def _field_numbers(args: argparse.Namespace, base: Design | None, cap: Cap,
                   pitch: float) -> dict[str, Any]:
    """Fill factor, and with a plate size the dimple count."""
    if args.size is None and base is None:
        if pitch < cap.diameter_mm:
            raise DesignError(
                f"pitch_mm={pitch:g} must be >= dimple_diameter_mm={cap.diameter_mm:g}")
        return {"fill_factor": math.pi * cap.diameter_mm**2 / (2 * math.sqrt(3) * pitch**2)}
    d = Design(
        name=base.name if base else "spec", dimple_diameter_mm=cap.diameter_mm,
        subtended_angle_deg=cap.angle_deg, pitch_mm=pitch,
        base_thickness_mm=max(base.base_thickness_mm if base else 2.0, 2 * cap.sag_mm),
        size_mm=args.size if args.size is not None else base.size_mm,  # type: ignore[union-attr]
        margin_mm=args.margin if args.margin is not None else (base.margin_mm if base else 4.0),
    )
    return {"fill_factor": d.fill_factor, "size_mm": list(d.size_mm), "margin_mm": d.margin_mm,
            "dimple_count": d.dimple_count}


def run(args: argparse.Namespace) -> int:
    base = preset(args.preset) if args.preset else None
    cap = solve_cap(**_given(args, base))
    pitch = args.pitch
    if pitch is None and base is not None and abs(base.dimple_diameter_mm - cap.diameter_mm) < 1e-9:
        pitch = base.pitch_mm
    if pitch is None:
        pitch = cap.diameter_mm * 1.05
    pitch = check_number("pitch_mm", pitch)
    out = {**_cap_numbers(cap, pitch), **_field_numbers(args, base, cap, pitch)}
    # 12 significant digits: 1.05 - 1.0 prints as 0.05, not 0.050000000000000044
    out = {k: float(f"{v:.12g}") if isinstance(v, float) else v for k, v in out.items()}
    if args.json:
        print(json.dumps(out, indent=2))
        return EXIT_OK
    for k, v in out.items():
        unit = next((u for s, u in _UNITS.items() if k.endswith(s)), "")
        if isinstance(v, float):
            v = f"{v:.6g}"
        print(f"{k:24s} {v} {unit}".rstrip())
    return EXIT_OK
