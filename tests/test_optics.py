"""Optics of the substrate (issue 6): lighting map, echo, sensitivity, CLI.

Reference data come from the seed (140 deg coverage, 12.9 deg echo, Eq. 6 and Eq. 7 written
out here), from the analytic surface model in substrate.surface (normals by finite
differences) and from closed-form cap formulas. The mask template, checked against an
independent ray tracer, is tested in tests/export/test_mask_template.py.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from substrate import Design, preset
from substrate.errors import DesignError, OptionError
from substrate.model.surface import surface_height
from substrate.optics import (
    Film,
    coverage,
    deg_per_percent_radius,
    deg_per_um_sag,
    echo_map,
    lighting_map,
    max_echo_deviation,
    plot_echo,
    sensitivity,
    tolerance_in_degrees,
    view_warp_deg,
)

PRESETS = ("1.0mm", "2.3mm")
SEED_ECHO_DEG = 12.9  # seed Fig. 6 / Sec. 8, 70 deg caps, film at the rim
SEED_COVERAGE_DEG = 140.0  # seed Sec. 5: 70 deg caps answer 140 of 180 deg


def _deg(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))


def _random_cap_xy(design, n, rng, frac=0.999):
    a = design.cap.rim_radius_mm * frac
    r = a * np.sqrt(rng.random(n))
    t = rng.random(n) * 2 * np.pi
    return r * np.cos(t), r * np.sin(t)


# -- lighting map ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_reflection_law_on_random_points(name):
    """Angle of incidence = angle of reflection about the model surface's normal, coplanar."""
    d = preset(name)
    rng = np.random.default_rng(6)
    x, y = _random_cap_xy(d, 300, rng)
    cx, cy = d.lattice.centers[len(d.lattice) // 2]
    # normal of the analytic surface model by central differences (independent of optics)
    h = 1e-6
    zx = (surface_height(d, cx + x + h, cy + y, "substrate")
          - surface_height(d, cx + x - h, cy + y, "substrate")) / (2 * h)
    zy = (surface_height(d, cx + x, cy + y + h, "substrate")
          - surface_height(d, cx + x, cy + y - h, "substrate")) / (2 * h)
    n = np.stack([-zx, -zy, np.ones_like(zx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    for view in ([0, 0, 1], [0.3, -0.2, 0.93], [-0.1, 0.05, 1.0]):
        v = np.asarray(view, float) / np.linalg.norm(view)
        m = lighting_map(d, x, y, v)
        l = m.direction
        assert m.inside.all()
        np.testing.assert_allclose(np.linalg.norm(l, axis=-1), 1, atol=1e-12)
        np.testing.assert_allclose(_deg(l, n), _deg(np.broadcast_to(v, l.shape), n), atol=1e-3)
        # coplanar with the normal, on the other side of it
        np.testing.assert_allclose(np.einsum("ij,ij->i", np.cross(n, v), l), 0, atol=1e-6)
        assert np.all(np.einsum("ij,ij->i", np.cross(n, v), np.cross(n, l)) <= 1e-9)


@pytest.mark.parametrize("name", PRESETS)
def test_normal_view_is_seed_eq6(name):
    d = preset(name)
    cap = d.cap
    x, y = _random_cap_xy(d, 200, np.random.default_rng(1))
    z = -np.sqrt(cap.radius_mm**2 - x**2 - y**2)  # sphere centre at the origin (seed Fig. 4)
    s = np.stack([x, y, z], axis=-1) / cap.radius_mm
    eq6 = np.stack([2 * s[:, 0] * s[:, 2], 2 * s[:, 1] * s[:, 2], 2 * s[:, 2] ** 2 - 1], axis=-1)
    np.testing.assert_allclose(lighting_map(d, x, y).direction, eq6, atol=1e-12)


@pytest.mark.parametrize("name", PRESETS)
def test_coverage_of_70deg_caps_is_140deg(name):
    d = preset(name)
    c = coverage(d)
    assert abs(c["coverage_deg"] - SEED_COVERAGE_DEG) < 1e-6
    assert abs(c["max_rim_angle_deg"] - SEED_COVERAGE_DEG / 2) < 1e-6
    assert c["visible_rim_fraction"] == 1.0


def test_coverage_follows_the_subtended_angle():
    d = Design(name="c50", dimple_diameter_mm=1.0, subtended_angle_deg=50.0, pitch_mm=1.1,
               size_mm=(12, 12))
    assert abs(coverage(d)["coverage_deg"] - 100.0) < 1e-6


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, -15.0])
def test_rotated_view_equals_seed_rotation_on_x0_slice(theta_deg):
    d = preset("1.0mm")
    cap = d.cap
    th = math.radians(theta_deg)
    y = np.linspace(-cap.rim_radius_mm, cap.rim_radius_mm, 101)
    x = np.zeros_like(y)
    w = np.array([0.0, math.sin(th), math.cos(th)])  # seed: w = R(theta) v, v = (0, 0, 1)
    lr = lighting_map(d, x, y, w).direction
    # seed: l_R = R(-theta) l on x = 0, l from Eq. 6 on the unit sphere
    zs = -np.sqrt(cap.radius_mm**2 - y**2) / cap.radius_mm
    ys = y / cap.radius_mm
    l = np.stack([np.zeros_like(ys), 2 * ys * zs, 2 * zs**2 - 1], axis=-1)
    r_minus = np.array([[1, 0, 0], [0, math.cos(th), -math.sin(th)],
                        [0, math.sin(th), math.cos(th)]])
    np.testing.assert_allclose(lr, l @ r_minus.T, atol=1e-12)
    # and Eq. 7 itself everywhere on the cap
    xs, ys2 = _random_cap_xy(d, 100, np.random.default_rng(2))
    s = np.stack([xs, ys2, -np.sqrt(cap.radius_mm**2 - xs**2 - ys2**2)], axis=-1) / cap.radius_mm
    X, Y, Z = s.T
    c, sn = math.cos(th), math.sin(th)
    eq7 = np.stack([2 * X * Z * c + 2 * X * Y * sn, 2 * Y * Z * c + sn * (2 * Y**2 - 1),
                    c * (2 * Z**2 - 1) + 2 * Y * Z * sn], axis=-1)
    np.testing.assert_allclose(lighting_map(d, xs, ys2, w).direction, eq7, atol=1e-12)


def test_view_warp_is_zero_on_slice_only():
    w = view_warp_deg(preset("1.0mm"), 10.0)
    assert w["max_warp_on_x0_deg"] < 1e-9
    assert 1.0 < w["max_warp_deg"] < 20.0
    assert abs(w["max_change_deg"] - 10.0) < 1e-6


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
    per_um = max(abs(math.degrees(4 * (math.atan((h + e) / a) - math.atan(h / a))))
                 for e in (1e-3, -1e-3))
    assert deg_per_um_sag(d) == pytest.approx(per_um, rel=1e-6)
    per_pct = max(abs(math.degrees(2 * math.asin(a / (f * r)) - 2 * math.asin(a / r)))
                  for f in (1.01, 0.99))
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


# -- command line ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_cli_optics_json_and_plot(tmp_path, name):
    png = tmp_path / "echo.png"
    r = subprocess.run([sys.executable, "-m", "substrate", "optics", "--preset", name, "--json",
                        "--plot", str(png)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for k in ("lighting_coverage_deg", "max_echo_deviation_deg", "deg_per_percent_radius",
              "deg_per_um_sag"):
        assert math.isfinite(out[k]), k
    assert abs(out["max_echo_deviation_deg"] - SEED_ECHO_DEG) <= 0.1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_optics_text_and_errors():
    r = subprocess.run([sys.executable, "-m", "substrate", "optics", "--view-tilt", "10"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "max echo deviation" in r.stdout and "12.86 deg" in r.stdout
    bad = subprocess.run([sys.executable, "-m", "substrate", "optics", "--film-um", "-5"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "thickness_mm" in bad.stderr


def test_plot_echo_writes_png(tmp_path):
    p = plot_echo(preset("1.0mm"), tmp_path / "e.png", Film(thickness_mm=0.05))
    assert p.read_bytes()[:4] == b"\x89PNG"
