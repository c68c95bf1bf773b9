"""The hex lattice: neighbour distances, counts, fill factor."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from substrate import Design, DesignError, preset


def test_touching_fill_factor_is_hexagonal_packing():
    des = preset("1.0mm").replace(land_mm=0.0)
    assert des.pitch_mm == 1.0
    assert des.fill_factor == pytest.approx(math.pi / (2 * math.sqrt(3)))


def _nn_distances(c):
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(c).query(c, k=2)
    return dist[:, 1]


@settings(max_examples=40, deadline=None)
@given(
    d=st.floats(0.3, 3.0),
    land=st.floats(0.0, 0.5),
    w=st.floats(5.0, 40.0),
    h=st.floats(5.0, 40.0),
    margin=st.floats(0.0, 3.0),
    angle=st.sampled_from([0, 90]),
)
def test_lattice_properties(d, land, w, h, margin, angle):
    try:
        des = Design(
            name="h",
            dimple_diameter_mm=d,
            land_mm=land,
            size_mm=(w, h),
            margin_mm=margin,
            base_thickness_mm=2 * d,
            lattice_angle_deg=angle,
        )
    except DesignError as e:
        assert "too small" in str(e) or "two rows" in str(e)
        return
    c = des.lattice.centers
    r = d / 2
    eps = 1e-9
    assert len(c) >= 1
    # every centre inside the field minus the margin, rims included
    assert (c[:, 0] - r >= margin - eps).all() and (c[:, 0] + r <= w - margin + eps).all()
    assert (c[:, 1] - r >= margin - eps).all() and (c[:, 1] + r <= h - margin + eps).all()
    if len(c) > 1:
        nn = _nn_distances(c)
        np.testing.assert_allclose(nn, des.pitch_mm, rtol=1e-9)
    # the design's row spacing: distinct rows are p sqrt(3)/2 apart
    rows = np.unique(np.round(c[:, 1 if angle == 0 else 0], 9))
    if len(rows) > 1:
        np.testing.assert_allclose(np.diff(rows), des.pitch_mm * math.sqrt(3) / 2, atol=2e-9)
