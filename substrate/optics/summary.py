"""The numbers ``substrate optics`` prints."""

from __future__ import annotations

import math
from typing import Any

from ..model.design import Design
from .echo import Film, max_echo_deviation
from .lighting import coverage, lighting_polar_rad, view_warp_deg
from .sensitivity import deg_per_percent_radius, deg_per_um_sag, tolerance_in_degrees


def optics_summary(design: Design, film: Film | None = None, view_tilt_deg: float | None = None
                   ) -> dict[str, Any]:
    """Everything ``substrate optics`` prints (JSON-ready)."""
    film = film or Film()
    cov = coverage(design)
    echo = max_echo_deviation(design, film)
    cap = design.cap
    pixel_deg = math.degrees(float(lighting_polar_rad(cap.radius_mm, cap.rim_radius_mm / 32)))
    out: dict[str, Any] = {
        "design": design.name,
        "subtended_angle_deg": design.subtended_angle_deg,
        "sphere_radius_mm": cap.radius_mm,
        "sag_um": cap.sag_mm * 1e3,
        "lighting_coverage_deg": cov["coverage_deg"],
        "max_light_angle_deg": cov["max_rim_angle_deg"],
        "max_echo_deviation_deg": echo["max_echo_deviation_deg"],
        "max_echo_at_radius_mm": echo["at_radius_mm"],
        "film": film.to_dict(),
        "cross_dimple_echo": echo["cross_dimple_echo"],
        "deg_per_percent_radius": deg_per_percent_radius(design),
        "deg_per_um_sag": deg_per_um_sag(design),
        "deg_per_um_sag_radius_held": math.degrees(2 / cap.rim_radius_mm) * 1e-3,
        "deg_per_um_lateral_offset": math.degrees(2 / cap.center_offset_mm) * 1e-3,
        "mask_pixel_deg_at_centre_32": 2 * pixel_deg,
        "tolerance": tolerance_in_degrees(design),
    }
    if view_tilt_deg is not None:
        out["view_warp"] = view_warp_deg(design, view_tilt_deg)
    return out
