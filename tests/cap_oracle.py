"""The cap oracle the tests share: a spherical cap of rim diameter ``d`` subtending
``theta`` at its centre of curvature, from the formulas alone (never from the code under
test):

    R = (d / 2) / sin(theta / 2)          radius of curvature
    h = R (1 - cos(theta / 2))            sag (depth below the land)
    V = pi h^2 (3 R - h) / 3              cap volume
    z(rho) = sqrt(R^2 - rho^2) - (R - h)  height above the rim plane, rho <= d / 2

Import it as ``from cap_oracle import cap`` (``tests/`` is on the path: its conftest).
"""

import math
from typing import NamedTuple

import numpy as np

__all__ = ["Cap", "cap", "cap_height"]


class Cap(NamedTuple):
    """A cap from the formulas (mm, deg)."""

    d_mm: float
    theta_deg: float
    R_mm: float  # radius of curvature
    h_mm: float  # sag
    a_mm: float  # rim radius, d / 2
    volume_mm3: float


def cap(d_mm: float, theta_deg: float = 70.0) -> Cap:
    """The cap of rim diameter ``d_mm`` subtending ``theta_deg``."""
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    h = R * (1 - math.cos(half))
    return Cap(d_mm, theta_deg, R, h, d_mm / 2, math.pi * h * h * (3 * R - h) / 3)


def cap_height(R_mm: float, h_mm: float, rho_mm) -> np.ndarray:
    """Height of the sphere above the rim plane at distance ``rho_mm`` from the cap's axis:
    ``sqrt(R^2 - rho^2) - (R - h)`` inside the rim, 0 outside (mm)."""
    rho = np.asarray(rho_mm, float)
    a2 = R_mm * R_mm - (R_mm - h_mm) ** 2  # rim radius squared
    inside = rho * rho < a2
    return np.where(inside, np.sqrt(np.clip(R_mm * R_mm - rho * rho, 0, None)) - (R_mm - h_mm),
                    0.0)
