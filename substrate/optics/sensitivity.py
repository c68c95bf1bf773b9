"""How errors of the cap's radius and sag turn into lighting-direction errors."""

from __future__ import annotations

import math

import numpy as np

from ..errors import DesignError
from ..model.design import Design
from .constants import RADIAL_SAMPLES
from .lighting import lighting_polar_rad


# -- sensitivity to the cap's shape --------------------------------------------------------
def _measured(name: str, v: float | None) -> float:
    f = float(v)  # type: ignore[arg-type]
    if math.isfinite(f) and f <= 0:
        raise DesignError(f"{name}={v!r} must be > 0 (a measured concave cap)")
    return f


def sensitivity(design: Design, radius_mm: float, sag_mm: float, chord_mm: float | None = None
                ) -> dict[str, float]:
    """Lighting-direction error of a measured dimple against the design (normal view).

    The measured dimple is a spherical cap of ``radius_mm`` whose footprint on the plate top
    has diameter ``chord_mm`` or, if that is not given, the one a sphere of that radius cut
    ``sag_mm`` deep leaves. Each film point over the design's rim (radius ``a``) was meant to
    control the light at ``2 asin(rho / R)`` from the normal; on the measured cap it controls
    ``2 asin(rho / R')`` (Eq. 6). The error is their difference where the measured cap
    reaches. Where the measured footprint is smaller than the design's, the outer ring is flat
    land and its directions are not answered at all; the cone edge error (the outermost
    direction the measured cap answers minus the design's) measures that, and enters
    ``max_deg``.

    Returns
    -------
    dict
        ``max_deg`` (max of the map error and the cone edge error), ``rms_deg`` (area-weighted
        over the part of the design's cap the measured cap covers), ``map_max_deg``,
        ``edge_error_deg`` (signed: + the measured cone is wider), ``measured_angle_deg``
        (subtended angle of the measured cap), ``footprint_radius_mm``, ``lost_area_fraction``
        (design cap area outside the measured footprint) and ``sag_residual_um`` (measured sag
        minus the sag of radius and chord; 0 without a chord). All NaN if an input is NaN.

    Examples
    --------
    >>> from substrate import preset
    >>> d = preset("1.0mm")
    >>> c = d.cap
    >>> sensitivity(d, c.radius_mm, c.sag_mm)["max_deg"] < 1e-9
    True
    >>> round(sensitivity(d, c.radius_mm * 1.01, c.sag_mm, 2 * c.rim_radius_mm)["max_deg"], 3)
    0.793
    """
    r_m = _measured("radius_mm", radius_mm)
    h_m = _measured("sag_mm", sag_mm)
    c_m = None if chord_mm is None else _measured("chord_mm", chord_mm)
    keys = ("max_deg", "rms_deg", "map_max_deg", "edge_error_deg", "measured_angle_deg",
            "footprint_radius_mm", "lost_area_fraction", "sag_residual_um")
    if not all(math.isfinite(v) for v in (r_m, h_m, c_m if c_m is not None else 0.0)):
        return dict.fromkeys(keys, math.nan)
    if h_m >= r_m:
        raise DesignError(f"sag_mm={sag_mm!r} must be < radius_mm={radius_mm!r} "
                          "(a cap smaller than a hemisphere)")
    if c_m is not None:
        a_m = c_m / 2
        if a_m > r_m:
            raise DesignError(f"chord_mm={chord_mm!r} must be <= 2 radius_mm = {2 * r_m:g}")
        sag_residual_um = (h_m - (r_m - math.sqrt(r_m * r_m - a_m * a_m))) * 1e3
    else:
        a_m = math.sqrt(2 * r_m * h_m - h_m * h_m)
        sag_residual_um = 0.0
    cap = design.cap
    a, r = cap.rim_radius_mm, cap.radius_mm
    rho = np.linspace(0.0, a, RADIAL_SAMPLES)
    covered = rho <= a_m
    err = np.degrees(np.abs(lighting_polar_rad(r_m, rho) - lighting_polar_rad(r, rho)))
    w = rho * covered  # area weight 2 pi rho d rho on the covered part
    map_err = err[covered]
    rms = float(np.sqrt(np.sum(w * err**2) / np.sum(w))) if w.sum() > 0 else math.nan
    measured_angle = math.degrees(float(lighting_polar_rad(r_m, a_m)))
    edge = measured_angle - design.subtended_angle_deg
    map_max = float(map_err.max()) if map_err.size else math.nan
    return {
        "max_deg": float(max(map_max, abs(edge))),
        "rms_deg": rms,
        "map_max_deg": map_max,
        "edge_error_deg": float(edge),
        "measured_angle_deg": measured_angle,
        "footprint_radius_mm": a_m,
        "lost_area_fraction": max(0.0, 1 - (a_m / a) ** 2) if a_m < a else 0.0,
        "sag_residual_um": sag_residual_um,
    }


def _sag_for(radius_mm: float, rim_mm: float) -> float:
    return radius_mm - math.sqrt(radius_mm * radius_mm - rim_mm * rim_mm)


def _radius_for(sag_mm: float, rim_mm: float) -> float:
    return (rim_mm * rim_mm + sag_mm * sag_mm) / (2 * sag_mm)


def _radius_error(design: Design, pct: float) -> dict[str, float]:
    """Radius off by ``pct`` percent at the design's rim diameter (the worse sign)."""
    cap = design.cap
    a = cap.rim_radius_mm
    out = [sensitivity(design, cap.radius_mm * (1 + s * pct / 100),
                       _sag_for(cap.radius_mm * (1 + s * pct / 100), a), 2 * a) for s in (1, -1)]
    return max(out, key=lambda d: d["max_deg"])


def _sag_error(design: Design, um: float) -> dict[str, float]:
    """Sag off by ``um`` micrometres at the design's rim diameter (the worse sign)."""
    cap = design.cap
    a = cap.rim_radius_mm
    out = []
    for s in (1, -1):
        h = cap.sag_mm + s * um * 1e-3
        if h <= 0:
            raise DesignError(f"sag error {um:g} um must be < the sag {cap.sag_mm * 1e3:.1f} um")
        out.append(sensitivity(design, _radius_for(h, a), h, 2 * a))
    return max(out, key=lambda d: d["max_deg"])


def deg_per_percent_radius(design: Design) -> float:
    """Largest lighting-direction error per 1 % radius error, at the design rim (deg/%).

    Examples
    --------
    >>> from substrate import preset
    >>> round(deg_per_percent_radius(preset("1.0mm")), 2)
    0.81
    """
    return _radius_error(design, 1.0)["max_deg"]


def deg_per_um_sag(design: Design) -> float:
    """Largest lighting-direction error per 1 um sag error, at the design rim (deg/um).

    With the rim diameter held, a deeper cap has a smaller radius and tilts every normal.
    (With the radius held instead, only the cone edge moves, by ``2 / a`` rad per mm.)

    Examples
    --------
    >>> from substrate import preset
    >>> round(deg_per_um_sag(preset("1.0mm")), 3)
    0.417
    """
    return _sag_error(design, 1.0)["max_deg"]


def tolerance_in_degrees(design: Design) -> dict[str, float]:
    """The lighting-direction error that the design's micrometre tolerances allow.

    ``from_radius_deg`` and ``from_sag_deg``: each tolerance alone, at the design rim
    diameter. ``worst_case_deg`` (and its ``worst_case_rms_deg``): the worst measured cap
    with radius and sag both at their limits and the footprint they imply, as the scan check
    would see it. ``lighting_tolerance_deg`` is the design's own angular tolerance.
    """
    tol = design.tolerances
    cap = design.cap
    worst: dict[str, float] | None = None
    for sr in (-1, 0, 1):
        for sh in (-1, 0, 1):
            r = cap.radius_mm * (1 + sr * tol.radius_pct / 100)
            h = cap.sag_mm + sh * tol.sag_um * 1e-3
            if h <= 0 or h >= r:
                continue
            s = sensitivity(design, r, h)
            if worst is None or s["max_deg"] > worst["max_deg"]:
                worst = s | {"radius_mm": r, "sag_mm": h}
    assert worst is not None
    return {
        "radius_pct": tol.radius_pct,
        "sag_um": tol.sag_um,
        "from_radius_deg": _radius_error(design, tol.radius_pct)["max_deg"],
        "from_sag_deg": _sag_error(design, tol.sag_um)["max_deg"],
        "worst_case_deg": worst["max_deg"],
        "worst_case_rms_deg": worst["rms_deg"],
        "worst_case_radius_mm": worst["radius_mm"],
        "worst_case_sag_mm": worst["sag_mm"],
        "lighting_tolerance_deg": tol.lighting_deg,
    }


