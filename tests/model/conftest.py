import math

import pytest


def _analytic(d_mm: float, theta_deg: float) -> tuple[float, float]:
    """R = (d/2) / sin(theta/2), sag = R (1 - cos(theta/2)), written out independently."""
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    return R, R * (1 - math.cos(half))


@pytest.fixture
def analytic():
    """The cap formulas written out independently of substrate.model.geometry."""
    return _analytic
