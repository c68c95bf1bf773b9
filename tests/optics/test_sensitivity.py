"""Shape errors as lighting errors, against closed-form cap formulas."""

from __future__ import annotations

import math

import pytest

from substrate import preset
from substrate.errors import DesignError
from substrate.optics import (
    deg_per_percent_radius,
    deg_per_um_sag,
    sensitivity,
    tolerance_in_degrees,
)

PRESETS = ("1.0mm", "2.3mm")


# -- sensitivity ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_sensitivity_against_cap_formulas(name):
    d = preset(name)
    cap = d.cap
    a, r, h = cap.rim_radius_mm, cap.radius_mm, cap.sag_mm
    perfect = sensitivity(d, r, h, 2 * a)
    assert perfect["max_deg"] < 1e-9 and perfect["rms_deg"] < 1e-9
    # radius +1 % at the design rim: the rim direction moves from 2 asin(a/R) to 2 asin(a/R')
    s = sensitivity(d, 1.01 * r, 1.01 * r - math.sqrt((1.01 * r) ** 2 - a * a), 2 * a)
    expect = math.degrees(2 * math.asin(a / r) - 2 * math.asin(a / (1.01 * r)))
    assert s["max_deg"] == pytest.approx(expect, rel=1e-6)
    assert 0 < s["rms_deg"] < s["max_deg"]
    # sag at the design rim: subtended angle 4 atan(h / a)
    per_um = max(
        abs(math.degrees(4 * (math.atan((h + e) / a) - math.atan(h / a)))) for e in (1e-3, -1e-3)
    )
    assert deg_per_um_sag(d) == pytest.approx(per_um, rel=1e-6)
    per_pct = max(
        abs(math.degrees(2 * math.asin(a / (f * r)) - 2 * math.asin(a / r))) for f in (1.01, 0.99)
    )
    assert deg_per_percent_radius(d) == pytest.approx(per_pct, rel=1e-6)


def test_sensitivity_short_chord_and_bad_input():
    d = preset("1.0mm")
    cap = d.cap
    s = sensitivity(d, cap.radius_mm, cap.sag_mm, 0.98 * 2 * cap.rim_radius_mm)
    assert s["map_max_deg"] < 1e-9  # same sphere: the map is right where the cap exists
    assert s["lost_area_fraction"] == pytest.approx(1 - 0.98**2)
    edge = math.degrees(2 * math.asin(0.98 * cap.rim_radius_mm / cap.radius_mm)) - 70.0
    assert s["edge_error_deg"] == pytest.approx(edge)
    assert s["max_deg"] == pytest.approx(abs(edge))
    assert s["sag_residual_um"] > 0
    assert math.isnan(sensitivity(d, math.nan, cap.sag_mm)["max_deg"])
    with pytest.raises(DesignError, match="radius_mm"):
        sensitivity(d, -1.0, cap.sag_mm)
    with pytest.raises(DesignError, match="chord_mm"):
        sensitivity(d, cap.radius_mm, cap.sag_mm, 3 * cap.radius_mm)


def test_tolerance_in_degrees_within_the_lighting_tolerance():
    for name in PRESETS:
        d = preset(name)
        t = tolerance_in_degrees(d)
        assert 0 < t["worst_case_deg"] <= t["lighting_tolerance_deg"]
        assert t["from_radius_deg"] == pytest.approx(deg_per_percent_radius(d) * 1.0, rel=0.02)
        assert t["from_sag_deg"] == pytest.approx(deg_per_um_sag(d) * 2.0, rel=0.02)
