"""The film over the cap and the echo: the second direction a mask point blocks (Eq. 8-9)."""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np

from ..errors import OptionError
from ..model.constants import TOL
from ..model.design import Design
from .constants import BISECT_STEPS, PET_INDEX, RADIAL_SAMPLES, ROOT_GRID
from .lighting import angle_between_rad, lighting_map

log = logging.getLogger(__name__)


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
    phi = np.linspace(-phi_max, phi_max, 2 * ROOT_GRID - 1)
    rho = _crossing_rho(design, film, phi)
    # a point answers light from above only if its incoming ray is not cut by the dimple wall
    s_xy = cap.radius_mm * np.sin(phi)
    ok = lighting_map(design, s_xy, np.zeros_like(s_xy)).visible & np.isfinite(rho)
    # monotone runs of rho over consecutive valid nodes; neighbouring runs share a node
    both = ok[:-1] & ok[1:]
    seg = np.where(both, np.where(np.diff(rho) >= 0, 1, -1), 0)  # one label per segment
    starts = np.r_[0, np.flatnonzero(np.diff(seg)) + 1]
    ends = np.r_[starts[1:], len(seg)]
    pieces = [(int(i), int(j)) for i, j in zip(starts, ends, strict=True) if seg[i] != 0]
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
            for _ in range(BISECT_STEPS):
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
    dev = np.degrees(angle_between_rad(prim.direction.reshape(-1, 1, 3), echo))
    count = np.isfinite(phi).sum(axis=1)
    return EchoMap(
        primary=prim.direction, primary_point_mm=prim.point_mm, inside=prim.inside,
        echo=echo.reshape(*shape, k_max, 3), echo_point_mm=em.point_mm.reshape(*shape, k_max, 3),
        echo_count=count.reshape(shape), deviation_deg=dev.reshape(*shape, k_max),
    )


def echo_profile(design: Design, film: Film | None = None, samples: int = RADIAL_SAMPLES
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
    rho = np.linspace(0, a, RADIAL_SAMPLES)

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


