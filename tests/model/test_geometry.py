"""The cap solver and the presets, against the analytic_cap formulas and the seed."""

import math

import pytest

from substrate import DesignError, preset, solve_cap
from substrate.errors import ContradictionError


@pytest.mark.parametrize(
    "name,d,R_seed,sag_um_seed", [("1.0mm", 1.0, 0.8717, 157.6), ("2.3mm", 2.3, 2.005, 362.6)]
)
def test_presets_match_seed_numbers(name, d, R_seed, sag_um_seed, analytic_cap):
    des = preset(name)
    R, h, _ = analytic_cap(d, 70)
    assert des.dimple_diameter_mm == d and des.subtended_angle_deg == 70
    assert des.cap.radius_mm == pytest.approx(R, rel=1e-12)
    assert des.cap.sag_mm == pytest.approx(h, rel=1e-12)
    assert round(des.cap.radius_mm, 4 if d == 1.0 else 3) == R_seed
    assert round(des.cap.sag_mm * 1e3, 1) == sag_um_seed
    der = des.derived()
    assert der["max_normal_tilt_deg"] == 35 and der["lighting_coverage_deg"] == 140
    assert der["cap_volume_mm3"] == pytest.approx(math.pi * h * h * (3 * R - h) / 3, rel=1e-12)
    p = des.pitch_mm
    assert der["fill_factor"] == pytest.approx((math.pi * d * d / 4) / (math.sqrt(3) / 2 * p * p))
    assert der["dimple_count"] == len(des.lattice.centers) > 100


@pytest.mark.parametrize(
    "pair",
    [
        ("diameter_mm", "angle_deg"),
        ("diameter_mm", "radius_mm"),
        ("diameter_mm", "sag_mm"),
        ("radius_mm", "sag_mm"),
        ("radius_mm", "angle_deg"),
        ("sag_mm", "angle_deg"),
    ],
)
def test_solver_any_two(pair, analytic_cap):
    R, h, _ = analytic_cap(1.0, 70)
    truth = {"diameter_mm": 1.0, "angle_deg": 70.0, "radius_mm": R, "sag_mm": h}
    cap = solve_cap(**{k: truth[k] for k in pair})
    assert cap.diameter_mm == pytest.approx(1.0, rel=1e-9)
    assert cap.angle_deg == pytest.approx(70.0, rel=1e-9)
    assert cap.radius_mm == pytest.approx(R, rel=1e-9)
    assert cap.sag_mm == pytest.approx(h, rel=1e-9)


def test_solver_consistent_three_and_four(analytic_cap):
    R, h, _ = analytic_cap(2.3, 70)
    assert solve_cap(
        diameter_mm=2.3, angle_deg=70, sag_mm=h, radius_mm=R
    ).radius_mm == pytest.approx(R)


def test_solver_names_the_seed_contradiction():
    # The seed: 1.0 mm dimples subtending 70 deg (Sec. 11) and "a depth on the order of
    # 50 microns" (Fig. 14)
    with pytest.raises(ContradictionError) as ei:
        solve_cap(diameter_mm=1.0, angle_deg=70, sag_mm=0.050)
    msg = str(ei.value)
    assert "sag 157.6 um" in msg  # d and angle imply
    # d and 50 um imply R = (d^2/4 + h^2) / 2h and angle 2 atan(d/2 / (R - h))
    R_dh = (0.25 + 0.05**2) / 0.1
    assert f"radius {R_dh:.4f} mm" in msg
    ang = 2 * math.degrees(math.atan2(0.5, R_dh - 0.05))
    assert f"angle {ang:.2f} deg" in msg
    # angle and 50 um imply a 0.317 mm dimple
    R_ah = 0.05 / (1 - math.cos(math.radians(35)))
    assert f"diameter {2 * R_ah * math.sin(math.radians(35)):.4f} mm" in msg
    assert len(ei.value.report["pairs"]) == 3


def test_solver_refuses_impossible_pairs():
    with pytest.raises(DesignError, match="radius_mm=0.4 must be >= diameter_mm/2"):
        solve_cap(diameter_mm=1.0, radius_mm=0.4)
    with pytest.raises(DesignError, match="need two"):
        solve_cap(diameter_mm=1.0)
