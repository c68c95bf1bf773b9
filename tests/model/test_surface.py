"""The one analytic_cap surface against the sphere equation."""

import numpy as np
import pytest

from substrate import preset


@pytest.mark.parametrize("angle", [0, 90])
def test_surface_height_matches_sphere_equation(angle, analytic_cap):
    """The analytic_cap surface against a brute-force nearest centre and the sphere equation."""
    from scipy.spatial import cKDTree

    from substrate.model.surface import surface_height

    d = preset("1.0mm").replace(lattice_angle_deg=angle)
    rng = np.random.default_rng(3)
    pts = rng.random((20000, 2)) * np.array(d.size_mm)
    dist, _ = cKDTree(d.lattice.centers).query(pts)
    R, h, _ = analytic_cap(1.0, 70)
    cap = np.where(dist < 0.5, np.sqrt(np.maximum(R * R - dist * dist, 0)) - (R - h), 0.0)
    for pol, s in (("master", 1), ("substrate", -1)):
        z = surface_height(d, pts[:, 0], pts[:, 1], pol)
        np.testing.assert_allclose(z, d.base_thickness_mm + s * cap, atol=1e-12)
