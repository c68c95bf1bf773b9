r"""Analytic geometry of one spherical cap, and the cap solver.

A cap is the part of a sphere of radius ``R`` cut off by a plane; seen from the sphere
centre its rim subtends the full angle ``theta`` (the seed's 70 deg)::

            rim diameter d
         |<------------->|
    -----+.             .+-----   z = 0 (plate top for a substrate, base of a master cap)
          `.    ___    .'  ^
            `-._|_|_.-'    | sag h
                           v
               \   |   /
             R  \  |  /  theta / 2 each side of the axis
                 \ | /
                  \|/   sphere centre

    d = 2 R sin(theta / 2)       h = R (1 - cos(theta / 2))

The maximum normal tilt on the cap is ``theta / 2``; a mirror cap with normals up to
``theta / 2`` off the view axis reflects light arriving up to ``theta`` off that axis, so the
lighting cone it covers is ``2 theta`` wide (140 deg for 70 deg caps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import combinations

from ..errors import ContradictionError, DesignError
from .constants import TOL
from .limits import check_number

__all__ = ["Cap", "solve_cap"]


@dataclass(frozen=True, kw_only=True)
class Cap:
    """One spherical cap, fixed by its rim diameter and subtended angle.

    Examples
    --------
    >>> cap = Cap(diameter_mm=1.0, angle_deg=70.0)
    >>> round(cap.radius_mm, 4), round(cap.sag_mm * 1000, 1)
    (0.8717, 157.6)
    >>> cap.lighting_coverage_deg
    140.0
    """

    diameter_mm: float
    angle_deg: float = 70.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.diameter_mm) and self.diameter_mm > 0):
            raise DesignError(f"dimple_diameter_mm={self.diameter_mm} must be > 0")
        if not (math.isfinite(self.angle_deg) and 0 < self.angle_deg < 180):
            raise DesignError(
                f"subtended_angle_deg={self.angle_deg} must be in (0, 180) "
                "(a cap no larger than a hemisphere)"
            )

    @property
    def half_angle_rad(self) -> float:
        return math.radians(self.angle_deg) / 2

    @property
    def rim_radius_mm(self) -> float:
        return self.diameter_mm / 2

    @property
    def radius_mm(self) -> float:
        """Sphere radius R = (d/2) / sin(theta/2)."""
        return self.rim_radius_mm / math.sin(self.half_angle_rad)

    @property
    def sag_mm(self) -> float:
        """Cap height h = R (1 - cos(theta/2))."""
        return self.radius_mm * (1 - math.cos(self.half_angle_rad))

    @property
    def center_offset_mm(self) -> float:
        """Distance from the sphere centre to the rim plane, R - h."""
        return self.radius_mm * math.cos(self.half_angle_rad)

    @property
    def max_normal_tilt_deg(self) -> float:
        return self.angle_deg / 2

    @property
    def max_light_angle_deg(self) -> float:
        """Largest angle off the view axis from which light still reaches the viewer."""
        return self.angle_deg

    @property
    def lighting_coverage_deg(self) -> float:
        """Full width of the lighting cone the cap answers (2 theta)."""
        return 2 * self.angle_deg

    @property
    def volume_mm3(self) -> float:
        """Cap volume pi h^2 (3R - h) / 3."""
        h, r = self.sag_mm, self.radius_mm
        return math.pi * h * h * (3 * r - h) / 3

    @property
    def area_mm2(self) -> float:
        """Curved area of the cap, 2 pi R h."""
        return 2 * math.pi * self.radius_mm * self.sag_mm

    def height(self, rho_mm):
        """Height of the cap above its rim plane at distance ``rho`` from the axis (0 outside).

        Works on floats and numpy arrays alike.
        """
        import numpy as np

        rho = np.asarray(rho_mm, dtype=float)
        r = self.radius_mm
        inside = rho < self.rim_radius_mm
        z = np.sqrt(np.clip(r * r - rho * rho, 0.0, None)) - self.center_offset_mm
        return np.where(inside, np.maximum(z, 0.0), 0.0)


def _from_pair(a: str, va: float, b: str, vb: float) -> dict[str, float]:
    """All four quantities from two of them; raises DesignError if the pair is impossible."""
    g = {a: va, b: vb}
    for k, v in g.items():
        if not (math.isfinite(v) and v > 0):
            raise DesignError(f"{k}={v} must be > 0")
    if "angle_deg" in g and not g["angle_deg"] < 180:
        raise DesignError(f"angle_deg={g['angle_deg']} must be in (0, 180)")
    d, r, h, t = (g.get(k) for k in ("diameter_mm", "radius_mm", "sag_mm", "angle_deg"))
    if d is not None and t is not None:
        r = d / 2 / math.sin(math.radians(t) / 2)
    elif d is not None and r is not None:
        if d / 2 > r:
            raise DesignError(f"radius_mm={r} must be >= diameter_mm/2 = {d / 2}")
        t = 2 * math.degrees(math.asin(d / 2 / r))
    elif d is not None and h is not None:
        if h >= d / 2:
            raise DesignError(
                f"sag_mm={h} must be < diameter_mm/2 = {d / 2} (a cap below a hemisphere)"
            )
        r = (d * d / 4 + h * h) / (2 * h)
        t = 2 * math.degrees(math.atan2(d / 2, r - h))
    elif r is not None and h is not None:
        if h >= r:
            raise DesignError(f"sag_mm={h} must be < radius_mm={r} (a cap below a hemisphere)")
        t = 2 * math.degrees(math.acos(1 - h / r))
    elif r is not None and t is not None:
        pass
    elif h is not None and t is not None:
        r = h / (1 - math.cos(math.radians(t) / 2))
    assert r is not None and t is not None
    cap_d = 2 * r * math.sin(math.radians(t) / 2)
    return {
        "diameter_mm": cap_d,
        "radius_mm": r,
        "sag_mm": r * (1 - math.cos(math.radians(t) / 2)),
        "angle_deg": t,
    }


def _agree(x: dict[str, float], y: dict[str, float]) -> bool:
    for k in ("diameter_mm", "radius_mm", "sag_mm"):
        if abs(x[k] - y[k]) > TOL.solver_rel * max(abs(x[k]), abs(y[k])) + TOL.length_mm:
            return False
    return abs(x["angle_deg"] - y["angle_deg"]) <= TOL.solver_angle_deg * 1e3


def solve_cap(
    *,
    diameter_mm: float | None = None,
    radius_mm: float | None = None,
    sag_mm: float | None = None,
    angle_deg: float | None = None,
) -> Cap:
    """The cap fixed by any two of diameter, sphere radius, sag and subtended angle.

    Given three or four that disagree, raises :class:`ContradictionError` whose message and
    ``report`` say what each pair implies, instead of choosing one.

    Examples
    --------
    >>> round(solve_cap(diameter_mm=1.0, sag_mm=0.1576).angle_deg, 1)
    70.0
    >>> solve_cap(diameter_mm=1.0, angle_deg=70, sag_mm=0.050)
    Traceback (most recent call last):
    ...
    substrate.errors.ContradictionError: diameter_mm=1.0, sag_mm=0.05, angle_deg=70 do not ...
    """
    given = {
        k: float(v)
        for k, v in (
            ("diameter_mm", diameter_mm),
            ("radius_mm", radius_mm),
            ("sag_mm", sag_mm),
            ("angle_deg", angle_deg),
        )
        if v is not None
    }
    if len(given) < 2:
        raise DesignError(
            f"need two of diameter, radius, sag, angle to fix a cap; got {sorted(given) or 'none'}"
        )
    pairs = []
    for (a, va), (b, vb) in combinations(given.items(), 2):
        pairs.append({"given": {a: va, b: vb}, "implies": _from_pair(a, va, b, vb)})
    first = pairs[0]["implies"]
    check_number("dimple_diameter_mm", first["diameter_mm"])
    check_number("subtended_angle_deg", first["angle_deg"])
    if all(_agree(first, p["implies"]) for p in pairs[1:]):
        return Cap(diameter_mm=first["diameter_mm"], angle_deg=first["angle_deg"])
    lines = []
    for p in pairs:
        (a, va), (b, vb) = p["given"].items()
        imp = p["implies"]
        rest = ", ".join(
            _fmt(k, imp[k]) for k in ("diameter_mm", "radius_mm", "sag_mm", "angle_deg")
            if k not in p["given"]
        )
        lines.append(f"{_fmt(a, va)} and {_fmt(b, vb)} imply {rest}")
    names = ", ".join(f"{k}={_num(v)}" for k, v in given.items())
    msg = f"{names} do not describe one cap; " + "; ".join(lines)
    raise ContradictionError(msg, {"given": given, "pairs": pairs})


def _num(v: float) -> str:
    return f"{v:g}"


def _fmt(k: str, v: float) -> str:
    if k == "sag_mm":
        return f"sag {v * 1000:.1f} um"
    if k == "angle_deg":
        return f"angle {v:.2f} deg"
    if k == "radius_mm":
        return f"radius {v:.4f} mm"
    return f"diameter {v:.4f} mm"
