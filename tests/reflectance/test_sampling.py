"""Sampling onto the part: the film samples are the mask template's, each controls the
direction Eq. 6 gives, the echo relation follows the rays, the image is placed with its
aspect kept, and every dimple gets its cell's area average, not the nearest pixel."""

import math

import numpy as np
import pytest

from substrate import preset
from substrate.export.mask_template import mask_template
from substrate.optics import Film
from substrate.reflectance import ReflectanceMap, dimple_coefficients, place_image, sample_grid
from substrate.reflectance.sampling import _cell_strips, field_box


def test_grid_is_the_mask_sampling_template():
    d = preset("1.0mm")
    g = sample_grid(d, 32)
    t = mask_template(d, 32)
    assert np.array_equal(g.local_xy_mm, t["local_xy_mm"])
    assert np.array_equal(g.inside, t["inside_cap"])
    assert np.array_equal(g.primary, t["primary_dir"], equal_nan=True)
    assert np.array_equal(g.echo, t["echo_dir"], equal_nan=True)
    assert g.pixel_mm == float(t["pixel_mm"])


@pytest.mark.parametrize("name", ["1.0mm", "2.3mm"])
def test_each_sample_controls_the_direction_of_eq_6(name, analytic_cap):
    d = preset(name)
    R, _, _ = analytic_cap(d.dimple_diameter_mm, 70.0)
    g = sample_grid(d, 32)
    xy = g.local_xy_mm[g.inside]
    rho = np.hypot(xy[:, 0], xy[:, 1])
    l = g.primary[g.inside]
    polar = np.arccos(np.clip(l[:, 2], -1, 1))
    assert polar == pytest.approx(2 * np.arcsin(rho / R), abs=1e-9)
    # from the far side of the axis: the light's plan direction opposes the sample's
    far = rho > 1e-6
    cos = np.sum(l[far, :2] * xy[far], axis=1) / (np.hypot(*l[far, :2].T) * rho[far])
    assert cos == pytest.approx(-1.0, abs=1e-9)
    assert np.degrees(polar.max()) < 70.0 and np.count_nonzero(g.inside) > 0.7 * 32 * 32
    # the sample at a known position, computed here: rho = 0.4 mm of a 1.0 mm dimple
    assert math.degrees(2 * math.asin(0.4 / 0.8717)) == pytest.approx(54.6, abs=0.1)


def _entry_here(d, x, y, ink_mm=0.0, index=1.65):
    """Where the light of the direction answered at plan (x, y) enters the ink plane,
    worked out here: cap point, normal to the sphere centre, mirror of the view, then up to
    the rim plane and through a film of thickness ink_mm (Snell) to its top face."""
    half = math.radians(70) / 2
    R = d.dimple_diameter_mm / 2 / math.sin(half)
    zc = R * math.cos(half)
    rho = np.hypot(x, y)
    z = zc - np.sqrt(R * R - rho * rho)  # below the rim plane
    n = np.stack([-x, -y, zc - z], axis=-1) / R
    l = 2 * n * n[..., 2:3] - np.array([0, 0, 1.0])
    k = -z / l[..., 2]
    p = np.stack([x + k * l[..., 0], y + k * l[..., 1]], axis=-1)
    h = np.hypot(l[..., 0], l[..., 1])
    inner = np.arcsin(h / index)
    shift = ink_mm * np.tan(inner)
    with np.errstate(invalid="ignore"):
        p = p + np.stack([l[..., 0] / h, l[..., 1] / h], axis=-1) * np.nan_to_num(shift)[..., None]
    return p


@pytest.mark.parametrize("ink_um", [0.0, 100.0])
def test_entry_sample_follows_the_incoming_ray(ink_um):
    d = preset("1.0mm")
    g = sample_grid(d, 32, Film(thickness_mm=ink_um * 1e-3))
    xy = g.local_xy_mm[g.inside]
    p = _entry_here(d, xy[:, 0], xy[:, 1], ink_um * 1e-3)
    half, s = d.dimple_diameter_mm / 2, g.pixel_mm
    col, row = np.floor((p[:, 0] + half) / s), np.floor((half - p[:, 1]) / s)
    ok = (col >= 0) & (col < 32) & (row >= 0) & (row < 32)
    want = np.where(ok, row * 32 + col, -1)
    got = g.entry_index[g.inside]
    assert np.count_nonzero(got != want) <= 2  # a crossing on a sample edge may round either way
    moved = np.count_nonzero(got != np.flatnonzero(g.inside.ravel()))
    assert moved > 0.8 * len(got)  # the light enters elsewhere than it leaves: the echo


def test_echo_points_and_entry_samples_are_one_relation():
    """The template's echo of sample k is the direction whose light enters through k."""
    d = preset("1.0mm")
    g = sample_grid(d, 32)
    cap = np.flatnonzero(g.inside.ravel())
    echo = g.echo_index.reshape(32 * 32, -1)[cap, 0]
    entry = g.entry_index.ravel()
    ok = echo >= 0
    back = entry[echo[ok]]
    r0, c0 = np.divmod(cap[ok], 32)
    r1, c1 = np.divmod(back, 32)
    near = np.maximum(np.abs(r0 - r1), np.abs(c0 - c1)) <= 1
    assert ok.mean() > 0.95 and near.mean() > 0.97


def test_placement_fit_fill_and_scale():
    d = preset("1.0mm")
    x0, y0, x1, y1 = field_box(d)
    fit = place_image(d, 400, 300, "fit")
    ext = (fit.x0_mm, fit.y_top_mm - 300 * fit.mm_per_px, fit.x0_mm + 400 * fit.mm_per_px,
           fit.y_top_mm)
    assert ext[0] >= x0 - 1e-9 and ext[2] <= x1 + 1e-9 and ext[1] >= y0 - 1e-9
    assert ext[2] - ext[0] == pytest.approx(x1 - x0)  # the wider side fills the field
    fill = place_image(d, 400, 300, "fill")
    assert fill.x0_mm <= x0 and fill.x0_mm + 400 * fill.mm_per_px >= x1
    assert fill.y_top_mm - 300 * fill.mm_per_px == pytest.approx(y0)
    given = place_image(d, 400, 300, 0.05)
    assert given.mm_per_px == 0.05 and given.to_dict()["image_mm"] == pytest.approx([20, 15])
    c = ((given.x0_mm + given.x0_mm + 20) / 2, given.y_top_mm - 7.5)
    assert c == pytest.approx(((x0 + x1) / 2, (y0 + y1) / 2))
    with pytest.raises(Exception, match="image-fit='stretch'"):
        place_image(d, 10, 10, "stretch")


@pytest.mark.parametrize("angle", [0, 90])
def test_cell_strips_cover_the_hexagonal_cell(angle):
    d = preset("1.0mm").replace(lattice_angle_deg=angle)
    ys, ye, hw = _cell_strips(d)
    p = d.pitch_mm
    assert np.sum(2 * hw * (ye - ys)) == pytest.approx(math.sqrt(3) / 2 * p * p, rel=1e-12)
    assert ys.min() == pytest.approx(-(p / math.sqrt(3) if angle == 0 else p / 2))


def _constant_map(img):
    c = np.zeros(img.shape + (6,))
    c[..., 5] = img
    return ReflectanceMap(coefficients=c)


def test_dimples_get_the_area_average_not_the_nearest_pixel():
    d = preset("1.0mm").replace(size_mm=(20.0, 20.0))
    x0, y0, x1, y1 = field_box(d)
    # a checkerboard of 0.05 mm pixels: nearest-pixel sampling would give 0 or 1
    n = int(round((x1 - x0) / 0.05))
    checker = (np.add.outer(np.arange(n), np.arange(n)) % 2).astype(float)
    pl = place_image(d, n, n, 0.05)
    c, cov = dimple_coefficients(_constant_map(checker), d, pl)
    inner = cov > 0.999
    assert inner.sum() > 0.7 * len(c)
    assert np.abs(c[inner, 5] - 0.5).max() < 0.01
    # a ramp along x: the cell average is the ramp at the cell's centre
    xs = x0 + (np.arange(n) + 0.5) * 0.05
    ramp = np.tile((xs - x0) / (x1 - x0), (n, 1))
    c, cov = dimple_coefficients(_constant_map(ramp), d, pl)
    want = (d.lattice.centers[:, 0] - pl.x0_mm) / (x1 - x0)
    assert np.abs(c[inner, 5] - want[inner]).max() < 2e-3
    # a picture half as wide as the field, centred: coverage, and black off the picture
    half = place_image(d, n // 2, n, 0.05)
    c, cov = dimple_coefficients(_constant_map(np.ones((n, n // 2))), d, half)
    assert cov.min() == 0.0 and cov.max() == pytest.approx(1.0)
    assert c[:, 5] == pytest.approx(cov, abs=1e-9)  # the average of 1 on the image, 0 off it
