"""The shared cap oracle (``tests/cap_oracle.py``) against identities it does not use: the
chord-sagitta relation a^2 = h (2R - h), the subtended angle from the rim, and the volume
as the integral of the height over the rim disc."""

import math

import numpy as np
import pytest
from cap_oracle import cap, cap_height


@pytest.mark.parametrize("d_mm,theta_deg", [(1.0, 70.0), (2.3, 70.0), (0.4, 120.0)])
def test_the_oracle_keeps_the_identities_of_a_spherical_cap(d_mm, theta_deg):
    c = cap(d_mm, theta_deg)
    assert c.a_mm**2 == pytest.approx(c.h_mm * (2 * c.R_mm - c.h_mm), rel=1e-12)
    assert 2 * math.degrees(math.atan2(c.a_mm, c.R_mm - c.h_mm)) == pytest.approx(theta_deg)
    rho = (np.arange(200_000) + 0.5) * c.a_mm / 200_000  # midpoint rule over the disc
    volume = float(np.sum(cap_height(c.R_mm, c.h_mm, rho) * 2 * np.pi * rho) * c.a_mm / 200_000)
    assert volume == pytest.approx(c.volume_mm3, rel=1e-8)
    assert cap_height(c.R_mm, c.h_mm, [0.0, 1.01 * c.a_mm]) == pytest.approx([c.h_mm, 0.0])
