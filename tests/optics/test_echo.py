"""The echo (Eq. 8-9): the seed's 12.9 deg for ink at the rim plane, and a brute-force rim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from substrate import preset
from substrate.errors import OptionError
from substrate.optics import (
    Film,
    echo_map,
    max_echo_deviation,
)

PRESETS = ("1.0mm", "2.3mm")
SEED_ECHO_DEG = 12.9  # seed Fig. 6 / Sec. 8, 70 deg caps, film at the rim


# -- echo -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_max_echo_of_70deg_caps_is_seed_12_9(name):
    m = max_echo_deviation(preset(name))
    assert abs(m["max_echo_deviation_deg"] - SEED_ECHO_DEG) <= 0.1
    assert not m["cross_dimple_echo"]
    assert m["radial_fraction_without_echo"] == 0.0


def test_echo_at_rim_brute_force():
    """Independent 1-D computation: cap points on the slice, their incoming rays to the rim."""
    d = preset("1.0mm")
    cap = d.cap
    phi = np.linspace(0, cap.half_angle_rad, 200001)
    c = math.cos(cap.half_angle_rad)
    rho_in = cap.radius_mm * (np.sin(phi) - (np.cos(phi) - c) * np.tan(2 * phi))
    y = np.linspace(0.01, cap.rim_radius_mm * 0.99, 37)
    phi2 = np.interp(y, rho_in, phi)
    expect = np.degrees(2 * np.abs(np.arcsin(y / cap.radius_mm) - phi2))
    got = echo_map(d, np.zeros_like(y), y).deviation_deg[:, 0]
    np.testing.assert_allclose(got, expect, atol=1e-4)


def test_film_above_rim_widens_echo():
    d = preset("1.0mm")
    base = max_echo_deviation(d)["max_echo_deviation_deg"]
    thick = max_echo_deviation(d, Film(thickness_mm=0.1))["max_echo_deviation_deg"]
    assert thick > base + 3
    with pytest.raises(OptionError, match="gap_mm"):
        Film(gap_mm=-1e-3)
