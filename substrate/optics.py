"""Optics of the substrate: which lighting direction each point of a dimple answers.

This follows the seed's Sections 6-8. A dimple is a concave spherical mirror cut into the
plate top (the substrate polarity: the metalised reflectance paper; a master's optics is that
of the substrate moulded from it). Local coordinates of one dimple, in mm: origin at the
dimple centre on the rim plane (the plate top), x and y along the part axes, z up. The
sphere centre is above the rim plane, as in the seed's Fig. 4::

                      o  sphere centre (0, 0, R cos(eta/2))
                     /|\\
          ink plane /.|.\\ . . . . . . . . . . .  z = gap + film thickness
     rim plane ---+'  |  '+---------------------  z = 0 (plate top)
                   `. | .'      n = (o - s) / R   (the seed's n = -s for r = 1)
                     `s'        l = 2 n (n . v) - v   (Eq. 4)

``v`` points to the viewer and ``l`` to the light (unit vectors). For the normal view
``v = (0, 0, 1)`` a cap point at plan distance ``rho`` answers the light at ``2 asin(rho/R)``
from the plate normal, on the opposite side of the axis (Eq. 6): 70 deg caps answer light up
to 70 deg off the normal, a 140 deg cone.

A mask point ``p`` on the film blocks two directions (Eq. 8-9): the primary ``l1`` answered
at ``s1`` directly below ``p`` (the reflected ray to the viewer crosses ``p``), and the echo
``l2`` answered at the cap point ``s2`` whose incoming ray crosses ``p``. For a film at the
rim plane and 70 deg caps the two are at most 12.9 deg apart (the seed's Fig. 6).

Lengths are mm, angles returned in degrees unless a name says ``_rad``. Everything here is
numpy only; :func:`plot_echo` imports matplotlib when called.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .errors import DesignError, OptionError
from .model.constants import TOL
from .model.design import Design

log = logging.getLogger(__name__)

__all__ = [
    "NORMAL_VIEW", "PET_INDEX", "Film", "LightingMap", "EchoMap",
    "reflect", "view_rotation", "lighting_map", "lighting_polar_rad", "coverage",
    "lighting_coverage_deg", "view_warp_deg", "echo_map", "echo_profile",
    "max_echo_deviation", "plot_echo", "sensitivity", "deg_per_percent_radius",
    "deg_per_um_sag", "tolerance_in_degrees", "optics_summary",
]

#: the seed's design view: normal to the plate
NORMAL_VIEW = (0.0, 0.0, 1.0)
#: refractive index of a PET (Mylar) laser transparency, the seed's film
PET_INDEX = 1.65
#: grid nodes on each side of the axis for bracketing where incoming rays cross the ink plane
_ROOT_GRID = 4097
#: bisection steps after bracketing a root on that grid (2**-60 of a grid step: exact)
_BISECT_STEPS = 60
#: radial samples across the rim for the 1-D (rotationally symmetric) analyses
_RADIAL_SAMPLES = 4001
#: a ray this close to grazing the plate (|cos| below this) answers no light from above
_GRAZING_COS = 1e-9


# -- vectors -------------------------------------------------------------------------------
def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0) or not np.all(np.isfinite(v)):
        raise OptionError(f"view={v.tolist()} must be a finite, non-zero vector")
    return v / n


def _angle_rad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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
        return (d[..., 2] > _GRAZING_COS) & (k_rim <= k_exit + TOL.length_mm)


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
    h = h / np.linalg.norm(h) if np.linalg.norm(h) > _GRAZING_COS else np.array([0.0, 1.0])
    a = design.cap.rim_radius_mm
    pair = lighting_map(design, [a * h[0], -a * h[0]], [a * h[1], -a * h[1]], v)
    width = float(np.degrees(_angle_rad(pair.direction[0], pair.direction[1])))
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
    a = design.cap.rim_radius_mm
    g = np.linspace(-a, a, samples)
    x, y = np.meshgrid(g, g)
    th = math.radians(theta_deg)
    rot = view_rotation(th)
    base = lighting_map(design, x, y)
    turned = lighting_map(design, x, y, rot @ np.array(NORMAL_VIEW))
    counter = base.direction @ view_rotation(-th).T
    warp = np.degrees(_angle_rad(turned.direction, counter))
    change = np.degrees(_angle_rad(turned.direction, base.direction))
    slice_ = lighting_map(design, np.zeros_like(g), g, rot @ np.array(NORMAL_VIEW))
    slice_warp = np.degrees(_angle_rad(slice_.direction,
                                       lighting_map(design, np.zeros_like(g), g).direction
                                       @ view_rotation(-th).T))
    return {
        "view_tilt_deg": float(theta_deg),
        "max_warp_deg": float(np.nanmax(warp)),
        "max_warp_on_x0_deg": float(np.nanmax(slice_warp)),
        "max_change_deg": float(np.nanmax(change)),
        "visible_fraction": float(turned.visible[base.inside].mean()),
    }


# -- film and echo (Eq. 8-9) ---------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Film:
    """Where the ink sits above the rim plane.

    ``gap_mm`` of air lies between the rim plane and the film's underside; the ink is on the
    film's top face ``thickness_mm`` higher (0: ink facing the dimples, the seed's model).
    Rays through the film are refracted (index ``index``) and leave it parallel to their
    incoming direction, so the film only shifts where a ray crosses the ink plane.
    """

    gap_mm: float = 0.0
    thickness_mm: float = 0.0
    index: float = PET_INDEX

    def __post_init__(self) -> None:
        for k in ("gap_mm", "thickness_mm"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise OptionError(f"film {k}={v!r} must be a finite number >= 0")
        if not (isinstance(self.index, (int, float)) and math.isfinite(self.index)
                and self.index >= 1):
            raise OptionError(f"film index={self.index!r} must be a finite number >= 1")

    @property
    def ink_height_mm(self) -> float:
        return self.gap_mm + self.thickness_mm

    def lateral_mm(self, polar_rad) -> np.ndarray:
        """Plan distance a ray at ``polar_rad`` from the normal travels from rim to ink."""
        t = np.asarray(polar_rad, float)
        inner = np.arcsin(np.sin(t) / self.index)
        return self.gap_mm * np.tan(t) + self.thickness_mm * np.tan(inner)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


class EchoMap(NamedTuple):
    """Primary and echo lighting directions of film points (see :func:`echo_map`)."""

    #: (..., 3) primary direction l1 (answered directly below the film point); NaN off the cap
    primary: np.ndarray
    #: (..., 3) the cap point s1 below the film point (local mm)
    primary_point_mm: np.ndarray
    #: (...,) the film point lies over the cap
    inside: np.ndarray
    #: (..., K, 3) echo directions l2, NaN-padded; K = 1 for a film at the rim plane
    echo: np.ndarray
    #: (..., K, 3) the cap points s2 whose incoming ray crosses the film point
    echo_point_mm: np.ndarray
    #: (...,) number of echoes of each film point
    echo_count: np.ndarray
    #: (..., K) angle between primary and each echo (deg), NaN where either is missing
    deviation_deg: np.ndarray


@dataclass(frozen=True)
class _Crossing:
    """Where incoming rays cross the ink plane, as a function of the cap point's angle.

    ``phi`` is the signed angle of a cap point from the axis seen from the sphere centre, in
    one azimuthal plane; ``rho`` the signed plan position (mm) at which the incoming ray of
    the light that point answers (normal view) crosses the ink plane. Odd in ``phi``.
    """

    phi: np.ndarray
    rho: np.ndarray
    pieces: tuple[tuple[int, int], ...]  # index ranges [i, j] on which rho is monotone


def _crossing_rho(design: Design, film: Film, phi) -> np.ndarray:
    cap = design.cap
    phi = np.asarray(phi, float)
    a = np.abs(phi)
    polar = 2 * a
    with np.errstate(invalid="ignore", divide="ignore"):
        # incoming ray climbs from the cap point (depth R cos(phi) - R cos(eta/2) below the
        # rim) along l, tilted by 2 phi towards the far side of the axis
        depth = cap.radius_mm * np.cos(a) - cap.center_offset_mm
        back = depth * np.tan(polar) + film.lateral_mm(polar)
    return cap.radius_mm * np.sin(phi) - np.sign(phi) * back


@functools.lru_cache(maxsize=8)
def _crossing(design: Design, film: Film) -> _Crossing:
    cap = design.cap
    phi_max = min(cap.half_angle_rad, math.pi / 4 * (1 - 1e-9))  # light from above only
    phi = np.linspace(-phi_max, phi_max, 2 * _ROOT_GRID - 1)
    rho = _crossing_rho(design, film, phi)
    # a point answers light from above only if its incoming ray is not cut by the dimple wall
    s_xy = cap.radius_mm * np.sin(phi)
    ok = lighting_map(design, s_xy, np.zeros_like(s_xy)).visible & np.isfinite(rho)
    # monotone runs of rho over consecutive valid nodes; neighbouring runs share a node
    both = ok[:-1] & ok[1:]
    seg = np.where(both, np.where(np.diff(rho) >= 0, 1, -1), 0)  # one label per segment
    starts = np.r_[0, np.flatnonzero(np.diff(seg)) + 1]
    ends = np.r_[starts[1:], len(seg)]
    pieces = [(int(i), int(j)) for i, j in zip(starts, ends) if seg[i] != 0]
    return _Crossing(phi=phi, rho=rho, pieces=tuple(pieces))


def _invert(design: Design, film: Film, cr: _Crossing, target: np.ndarray) -> np.ndarray:
    """All ``phi`` with ``rho(phi) = target``: (P, K) NaN-padded, sorted, duplicates removed."""
    cols = []
    for i, j in cr.pieces:
        r, ph = cr.rho[i:j + 1], cr.phi[i:j + 1]
        if r[-1] < r[0]:
            r, ph = r[::-1], ph[::-1]
        col = np.full(target.size, np.nan)
        hit = (target >= r[0]) & (target <= r[-1])
        if hit.any():
            t = target[hit]
            idx = np.clip(np.searchsorted(r, t), 1, len(r) - 1)
            lo, hi = ph[idx - 1], ph[idx]  # rho rises from lo to hi
            for _ in range(_BISECT_STEPS):
                mid = 0.5 * (lo + hi)
                below = _crossing_rho(design, film, mid) < t
                lo = np.where(below, mid, lo)
                hi = np.where(below, hi, mid)
            col[hit] = 0.5 * (lo + hi)
        cols.append(col)
    if not cols:
        return np.full((target.size, 1), np.nan)
    out = np.sort(np.stack(cols, axis=1), axis=1)  # NaN sorts last
    # a root on a node shared by two runs is found twice
    step = float(cr.phi[1] - cr.phi[0])
    dup = np.zeros_like(out, dtype=bool)
    dup[:, 1:] = np.abs(np.diff(out, axis=1)) < step * 1e-6
    out[dup] = np.nan
    out = np.sort(out, axis=1)
    k = max(int(np.isfinite(out).sum(axis=1).max(initial=0)), 1)
    return out[:, :k]


def echo_map(design: Design, x_mm, y_mm, film: Film | None = None) -> EchoMap:
    """Primary and echo lighting directions of film points, normal view (seed Eq. 8-9).

    Parameters
    ----------
    design : Design
    x_mm, y_mm : array_like
        Plan positions on the film relative to the dimple centre (mm, part axes).
    film : Film, optional
        Default: ink at the rim plane (the seed's Fig. 5).

    Returns
    -------
    EchoMap
        Only echoes in the same dimple are listed; :func:`max_echo_deviation` reports
        whether the film is high enough for incoming rays to reach a neighbour.

    Examples
    --------
    >>> from substrate import preset
    >>> d = preset("1.0mm")
    >>> e = echo_map(d, [0.0, 0.25], [0.0, 0.0])
    >>> e.echo_count.tolist(), np.round(e.deviation_deg[:, 0], 2).tolist()
    ([1, 1], [0.0, 12.8])
    """
    film = film or Film()
    x, y = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
    shape = x.shape
    prim = lighting_map(design, x, y)
    rho = np.hypot(x, y).ravel()
    ux = np.where(rho > 0, x.ravel() / np.where(rho > 0, rho, 1), 1.0)
    uy = np.where(rho > 0, y.ravel() / np.where(rho > 0, rho, 1), 0.0)
    cr = _crossing(design, film)
    phi = _invert(design, film, cr, rho)  # (P, K) signed angles of the echo points
    k_max = phi.shape[1]
    r2 = design.cap.radius_mm * np.sin(phi)
    em = lighting_map(design, r2 * ux[:, None], r2 * uy[:, None])
    echo = em.direction
    dev = np.degrees(_angle_rad(prim.direction.reshape(-1, 1, 3), echo))
    count = np.isfinite(phi).sum(axis=1)
    return EchoMap(
        primary=prim.direction, primary_point_mm=prim.point_mm, inside=prim.inside,
        echo=echo.reshape(*shape, k_max, 3), echo_point_mm=em.point_mm.reshape(*shape, k_max, 3),
        echo_count=count.reshape(shape), deviation_deg=dev.reshape(*shape, k_max),
    )


def echo_profile(design: Design, film: Film | None = None, samples: int = _RADIAL_SAMPLES
                 ) -> dict[str, np.ndarray]:
    """The seed's Fig. 6: primary, echo and their angle along the ``x = 0`` slice.

    Angles are signed in the slice plane (positive: light from the +y side). The map is
    rotationally symmetric, so the slice holds everything (seed Sec. 6).
    """
    a = design.cap.rim_radius_mm
    y = np.linspace(-a, a, samples)
    e = echo_map(design, np.zeros_like(y), y, film)

    def signed(d: np.ndarray) -> np.ndarray:
        return np.degrees(np.arctan2(d[..., 1], d[..., 2]))

    return {
        "y_mm": y,
        "primary_deg": signed(e.primary),
        "echo_deg": signed(e.echo),
        "deviation_deg": e.deviation_deg,
    }


def max_echo_deviation(design: Design, film: Film | None = None) -> dict[str, Any]:
    """Largest angle between a primary and its echo over the cap (deg), and where it is.

    The radial profile is sampled densely, then the maximum is refined by golden-section
    search on the radius (the map is rotationally symmetric).

    Examples
    --------
    >>> from substrate import preset
    >>> round(max_echo_deviation(preset("1.0mm"))["max_echo_deviation_deg"], 1)
    12.9
    """
    film = film or Film()
    cap = design.cap
    a = cap.rim_radius_mm
    rho = np.linspace(0, a, _RADIAL_SAMPLES)

    def dev(r: np.ndarray) -> np.ndarray:
        d = echo_map(design, r, np.zeros_like(r), film).deviation_deg
        return np.where(np.isfinite(d), d, -np.inf).max(axis=-1)

    d = dev(rho)
    i = int(np.argmax(d))
    lo, hi = rho[max(i - 1, 0)], rho[min(i + 1, len(rho) - 1)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        c1, c2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = dev(np.array([c1, c2]))
        if f1 >= f2:
            hi = c2
        else:
            lo = c1
    r_best = 0.5 * (lo + hi)
    best = float(dev(np.array([r_best]))[0])
    if best < d[i]:
        best, r_best = float(d[i]), float(rho[i])
    if not math.isfinite(best):  # no film point over the cap has an echo in this dimple
        best, r_best = math.nan, math.nan
    # echoes from a neighbour: an incoming ray must cross the ink plane over this cap while
    # landing in the next dimple, whose rim is pitch - a from this centre
    cr = _crossing(design, film)
    valid = np.zeros(len(cr.phi), bool)
    for i, j in cr.pieces:
        valid[i:j + 1] = True
    reach = float(np.abs(cr.rho[valid]).max()) if valid.any() else 0.0
    no_echo = float(np.mean(echo_map(design, rho, np.zeros_like(rho), film).echo_count == 0))
    cross = reach > design.pitch_mm - a + TOL.length_mm
    if cross:
        log.warning("ink %.3g mm above the rim: incoming rays through the mask over one dimple "
                    "can reach its neighbour (reach %.3g mm > %.3g mm); those echoes are not "
                    "modelled", film.ink_height_mm, reach, design.pitch_mm - a)
    return {
        "max_echo_deviation_deg": best,
        "at_radius_mm": float(r_best),
        "at_rim_fraction": float(r_best / a),
        "film": film.to_dict(),
        "ink_height_mm": film.ink_height_mm,
        "echo_reach_mm": reach,
        "cross_dimple_echo": bool(cross),
        "radial_fraction_without_echo": no_echo,
    }


def plot_echo(design: Design, path: str | Path, film: Film | None = None) -> Path:
    """Plot primary and echo directions and their angle across the cap (the seed's Fig. 6)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import atomic_write_bytes

    film = film or Film()
    prof = echo_profile(design, film)
    mx = max_echo_deviation(design, film)
    a = design.cap.rim_radius_mm
    y = prof["y_mm"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    ax1.plot(y, prof["primary_deg"], label="primary $l_1$ (below the film point)")
    for k in range(prof["echo_deg"].shape[-1]):
        ax1.plot(y, prof["echo_deg"][:, k], "--", label="echo $l_2$" if k == 0 else None)
    ax1.set_ylabel("lighting angle from normal (deg)")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(alpha=0.3)
    dev = np.where(np.isfinite(prof["deviation_deg"]), prof["deviation_deg"], np.nan)
    for k in range(dev.shape[-1]):
        ax2.plot(y, dev[:, k], color="C3")
    best, r = mx["max_echo_deviation_deg"], mx["at_radius_mm"]
    if math.isfinite(best):
        for sgn in (-1, 1):
            ax2.plot([sgn * r], [best], "o", color="C3")
        ax2.text(0, best * 1.06, f"max {best:.2f} deg at |y| = {r:.3f} mm", ha="center",
                 fontsize=9)
    else:
        best = 1.0
        ax2.text(0, 0.5, "no film point over the cap has an echo in this dimple", ha="center")
    ax2.set_ylabel("angle between $l_1$ and $l_2$ (deg)")
    ax2.set_xlabel("film position y on the x = 0 slice (mm)")
    ax2.set_xlim(-a, a)
    ax2.set_ylim(0, max(best * 1.18, 1))
    ax2.grid(alpha=0.3)
    ink = "ink at the rim plane" if film.ink_height_mm == 0 else (
        f"ink {film.ink_height_mm * 1e3:g} um above the rim")
    fig.suptitle(f"{design.name}: {design.subtended_angle_deg:g} deg caps, "
                 f"d = {design.dimple_diameter_mm:g} mm, {ink}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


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
    rho = np.linspace(0.0, a, _RADIAL_SAMPLES)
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
