"""The lighting map (Eq. 4-7), coverage and the oblique view, against the reflection law
and the seed's numbers (140 deg coverage, Eq. 6 and Eq. 7 written out here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from substrate import Design, preset
from substrate.model.surface import surface_height
from substrate.optics import (
    coverage,
    lighting_map,
    view_warp_deg,
)

PRESETS = ("1.0mm", "2.3mm")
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
    zx = (
        surface_height(d, cx + x + h, cy + y, "substrate")
        - surface_height(d, cx + x - h, cy + y, "substrate")
    ) / (2 * h)
    zy = (
        surface_height(d, cx + x, cy + y + h, "substrate")
        - surface_height(d, cx + x, cy + y - h, "substrate")
    ) / (2 * h)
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
    d = Design(
        name="c50", dimple_diameter_mm=1.0, subtended_angle_deg=50.0, pitch_mm=1.1, size_mm=(12, 12)
    )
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
    r_minus = np.array(
        [[1, 0, 0], [0, math.cos(th), -math.sin(th)], [0, math.sin(th), math.cos(th)]]
    )
    np.testing.assert_allclose(lr, l @ r_minus.T, atol=1e-12)
    # and Eq. 7 itself everywhere on the cap
    xs, ys2 = _random_cap_xy(d, 100, np.random.default_rng(2))
    s = np.stack([xs, ys2, -np.sqrt(cap.radius_mm**2 - xs**2 - ys2**2)], axis=-1) / cap.radius_mm
    X, Y, Z = s.T
    c, sn = math.cos(th), math.sin(th)
    eq7 = np.stack(
        [
            2 * X * Z * c + 2 * X * Y * sn,
            2 * Y * Z * c + sn * (2 * Y**2 - 1),
            c * (2 * Z**2 - 1) + 2 * Y * Z * sn,
        ],
        axis=-1,
    )
    np.testing.assert_allclose(lighting_map(d, xs, ys2, w).direction, eq7, atol=1e-12)


def test_view_warp_is_zero_on_slice_only():
    w = view_warp_deg(preset("1.0mm"), 10.0)
    assert w["max_warp_on_x0_deg"] < 1e-9
    assert 1.0 < w["max_warp_deg"] < 20.0
    assert abs(w["max_change_deg"] - 10.0) < 1e-6
