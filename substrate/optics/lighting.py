"""The lighting map: which light direction each cap point answers (Eq. 4-7)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import OptionError
from ..model.constants import TOL
from ..model.design import Design
from .constants import GRAZING_COS, NORMAL_VIEW


# -- vectors -------------------------------------------------------------------------------
def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0) or not np.all(np.isfinite(v)):
        raise OptionError(f"view={v.tolist()} must be a finite, non-zero vector")
    return v / n


def angle_between_rad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors along the last axis; accurate near 0 and pi."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


def reflect(v, n) -> np.ndarray:
    """Mirror direction ``v`` about the unit normal ``n``: ``2 n (n . v) - v`` (seed Eq. 4).

    Examples
    --------
    >>> reflect([0, 0, 1], [0, 0, 1]).tolist()
    [0.0, 0.0, 1.0]
    >>> np.round(reflect([0, 0, 1], [0, np.sin(0.1), np.cos(0.1)]), 6).tolist() == \
        np.round([0, np.sin(0.2), np.cos(0.2)], 6).tolist()
    True
    """
    v, n = np.asarray(v, float), np.asarray(n, float)
    return 2 * n * np.sum(n * v, axis=-1, keepdims=True) - v


def view_rotation(theta_rad: float) -> np.ndarray:
    """The seed's R(theta) about x (Sec. 7): it turns the normal view to (0, sin t, cos t)."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


# -- lighting map (Eq. 4-7) ----------------------------------------------------------------
class LightingMap(NamedTuple):
    """Lighting directions answered at cap points (arrays broadcast over the inputs)."""

    #: (..., 3) unit vector towards the light, part axes (z up); NaN outside the cap
    direction: np.ndarray
    #: (..., 3) the cap point, local mm (z < 0 below the rim plane); NaN outside the cap
    point_mm: np.ndarray
    #: (...,) the plan position lies on the cap (within the rim)
    inside: np.ndarray
    #: (...,) the viewer sees the point and the light reaches it from above the plate,
    #: neither ray blocked by the dimple's own wall
    visible: np.ndarray


def _cap_points(design: Design, x_mm, y_mm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cap points (local mm), unit normals towards the sphere centre, and an inside flag."""
    cap = design.cap
    x, y = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
    rho = np.hypot(x, y)
    inside = rho <= cap.rim_radius_mm + TOL.length_mm
    z = -cap.height(np.minimum(rho, cap.rim_radius_mm))  # the analytic model's surface
    s = np.stack([x, y, z], axis=-1)
    centre = np.array([0.0, 0.0, cap.center_offset_mm])
    n = (centre - s) / cap.radius_mm
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)  # rounding only: |o - s| = R on the cap
    s = np.where(inside[..., None], s, np.nan)
    n = np.where(inside[..., None], n, np.nan)
    return s, n, inside


def _unblocked(design: Design, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The ray from cap point ``s`` along unit ``d`` leaves through the rim plane.

    Inside the sphere the ray meets the sphere again after ``k = -2 (s - o) . d``; it must
    reach the rim plane (z = 0) before that, travelling upwards.
    """
    cap = design.cap
    o = np.array([0.0, 0.0, cap.center_offset_mm])
    with np.errstate(invalid="ignore", divide="ignore"):
        k_exit = -2 * np.sum((s - o) * d, axis=-1)
        k_rim = -s[..., 2] / d[..., 2]
        return (d[..., 2] > GRAZING_COS) & (k_rim <= k_exit + TOL.length_mm)


def lighting_map(design: Design, x_mm, y_mm, view=None) -> LightingMap:
    """The lighting direction each cap point reflects to the viewer (seed Eq. 4-7).

    Parameters
    ----------
    design : Design
    x_mm, y_mm : array_like
        Plan position of cap points relative to the dimple centre (mm, part axes).
    view : array_like of 3, optional
        Direction towards the viewer (part axes, z up); default the plate normal. A view
        turned by ``theta`` about x, ``view_rotation(theta) @ (0, 0, 1)``, gives Eq. 7.

    Returns
    -------
    LightingMap

    Examples
    --------
    >>> from substrate import preset
    >>> d = preset("1.0mm")
    >>> m = lighting_map(d, [0.0, d.cap.rim_radius_mm], [0.0, 0.0])
    >>> np.degrees(np.arccos(m.direction[:, 2])).round(6).tolist()
    [0.0, 70.0]
    >>> float(m.direction[1, 0]) < 0   # light from the far side of the axis
    True
    """
    v = _unit(NORMAL_VIEW if view is None else view)
    s, n, inside = _cap_points(design, x_mm, y_mm)
    l = reflect(v, n)
    visible = inside & _unblocked(design, s, np.broadcast_to(v, s.shape)) & _unblocked(design, s, l)
    return LightingMap(direction=l, point_mm=s, inside=inside, visible=visible)


def lighting_polar_rad(radius_mm, rho_mm) -> np.ndarray:
    """Angle of the answered light from the plate normal, normal view: ``2 asin(rho / R)``.

    Eq. 6 with ``z = -cos(phi)``: ``l_z = 2 z^2 - 1 = cos(2 phi)``, ``sin(phi) = rho / R``.
    """
    r = np.asarray(radius_mm, float)
    return 2 * np.arcsin(np.clip(np.asarray(rho_mm, float) / r, -1.0, 1.0))


def _rim_points(design: Design, samples: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0, 2 * math.pi, samples, endpoint=False)
    a = design.cap.rim_radius_mm
    return a * np.cos(t), a * np.sin(t)


def coverage(design: Design, view=None, samples: int = 720) -> dict[str, float]:
    """The cone of lighting directions one dimple answers, evaluated on its rim.

    Returns ``coverage_deg`` (the full apex angle of the cone in the plane of the plate
    normal and the view; for the normal view twice the largest angle of a rim direction from
    the normal: 140 deg for 70 deg caps), the smallest and largest angle of the rim directions
    from the plate normal, and the fraction of rim points that stay visible (the rest answer
    light from below the plate or are hidden by the dimple wall from an oblique view).

    Examples
    --------
    >>> from substrate import preset
    >>> round(coverage(preset("1.0mm"))["coverage_deg"], 6)
    140.0
    """
    v = _unit(NORMAL_VIEW if view is None else view)
    x, y = _rim_points(design, samples)
    m = lighting_map(design, x, y, v)
    polar = np.degrees(np.arccos(np.clip(m.direction[:, 2], -1, 1)))
    # the plane of incidence: plate normal and view (any plane for the normal view)
    h = np.array([v[0], v[1]])
    h = h / np.linalg.norm(h) if np.linalg.norm(h) > GRAZING_COS else np.array([0.0, 1.0])
    a = design.cap.rim_radius_mm
    pair = lighting_map(design, [a * h[0], -a * h[0]], [a * h[1], -a * h[1]], v)
    width = float(np.degrees(angle_between_rad(pair.direction[0], pair.direction[1])))
    return {
        "coverage_deg": width,
        "min_rim_angle_deg": float(np.nanmin(polar)),
        "max_rim_angle_deg": float(np.nanmax(polar)),
        "visible_rim_fraction": float(np.mean(m.visible)),
    }


def lighting_coverage_deg(design: Design) -> float:
    """Full apex angle of the lighting cone answered for the normal view (deg)."""
    return coverage(design)["coverage_deg"]


def view_warp_deg(design: Design, theta_deg: float, samples: int = 201) -> dict[str, float]:
    """How a view turned by ``theta`` about x warps the lighting map (seed Sec. 7).

    Compares ``l_R = M R(theta) v`` (Eq. 7) with the pure counter-rotation ``R(-theta) l``
    that it equals on the ``x = 0`` slice. Returns the largest difference over the cap and on
    that slice (deg), and the largest change of any direction from the normal-view map.
    """
    if not (math.isfinite(theta_deg) and abs(theta_deg) < 90):
        raise OptionError(f"view-tilt={theta_deg!r} must be between -90 and 90 deg "
                          "(a view from above the plate)")
    a = design.cap.rim_radius_mm
    g = np.linspace(-a, a, samples)
    x, y = np.meshgrid(g, g)
    th = math.radians(theta_deg)
    rot = view_rotation(th)
    base = lighting_map(design, x, y)
    turned = lighting_map(design, x, y, rot @ np.array(NORMAL_VIEW))
    counter = base.direction @ view_rotation(-th).T
    warp = np.degrees(angle_between_rad(turned.direction, counter))
    change = np.degrees(angle_between_rad(turned.direction, base.direction))
    slice_ = lighting_map(design, np.zeros_like(g), g, rot @ np.array(NORMAL_VIEW))
    slice_warp = np.degrees(angle_between_rad(slice_.direction,
                                       lighting_map(design, np.zeros_like(g), g).direction
                                       @ view_rotation(-th).T))
    return {
        "view_tilt_deg": float(theta_deg),
        "max_warp_deg": float(np.nanmax(warp)),
        "max_warp_on_x0_deg": float(np.nanmax(slice_warp)),
        "max_change_deg": float(np.nanmax(change)),
        "visible_fraction": float(turned.visible[base.inside].mean()),
    }


