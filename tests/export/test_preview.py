"""Off-screen previews (pyvista): framed pictures a buyer reads right (title, scale bar,
fiducials, convex caps lit as convex), repeatable to the byte."""

import numpy as np
import pytest

from substrate.export.preview import (
    WINDOW_PX,
    _camera,
    closeup_side_mm,
    render_closeup_meta,
    render_sheet_meta,
    render_view,
)


@pytest.mark.slow
def test_previews_render_off_screen_and_repeat_exactly(tmp_path, small_design):
    from PIL import Image

    d = small_design()
    a, ma = render_sheet_meta(d, tmp_path / "a.png")
    b, _ = render_sheet_meta(d, tmp_path / "b.png")
    c, mc = render_closeup_meta(d, tmp_path / "c.png", polarity="substrate")
    assert a.read_bytes() == b.read_bytes()
    for p in (a, c):
        with Image.open(p) as im:
            assert im.size[0] == WINDOW_PX[0] and im.size[1] > WINDOW_PX[1]
            px = np.asarray(im.convert("L"), float)
            text = dict(im.text)
        assert px.std() > 10  # a picture, not a blank window
        assert (px < 250).mean() > 0.2  # the part fills a good share of the frame
        assert "height exaggeration 1" in text["Description"] and text["Title"]
    assert ma["scale_bar_mm"] > 0 and mc["side_mm"] == closeup_side_mm(d) == 5.0


def test_scale_is_exact_along_x(tmp_path, small_design):
    """Two lattice sites a pitch apart along x are px_per_mm * pitch apart in the picture."""
    d = small_design()
    c = d.lattice.centers
    w = d.size_mm[0]
    i = int(np.argmin(c[:, 0] + c[:, 1]))
    j = int(np.argmin(np.hypot(c[:, 0] - c[i, 0] - d.pitch_mm, c[:, 1] - c[i, 1])))
    pts = np.array([[w - c[k, 0], c[k, 1], 2.0] for k in (i, j)])  # master frame, plate top
    cam = _camera((w / 2, 4.2, 1.0), 8.4, 48.0, 0.0, 1.55)
    _, _, uv, ppm = render_view(d, (0.0, w, 0.0, 8.4), 300, "master", 0.0, cam,
                                tmp_path / "x.png", extra_points=pts)
    assert abs(uv[0, 0] - uv[1, 0]) == pytest.approx(d.pitch_mm * ppm, rel=1e-6)
    assert uv[0, 1] == pytest.approx(uv[1, 1], abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("polarity,brighter", [("master", "upper_left"),
                                               ("substrate", "lower_right")])
def test_light_from_the_upper_left_shows_convex_as_convex(tmp_path, small_design, polarity,
                                                          brighter):
    """A convex cap is brighter on the flank facing the upper left of the picture, a dimple
    on the flank facing the lower right: the reading a viewer's light-from-above prior gives."""
    d = small_design()
    c = d.lattice.centers
    k = int(np.argmin(np.hypot(c[:, 0] - 4.0, c[:, 1] - 4.2)))
    x = d.size_mm[0] - c[k, 0] if polarity == "master" else c[k, 0]
    y, r, t = c[k, 1], d.dimple_diameter_mm / 2, 2.0
    ring = [(x + 0.9 * r * np.cos(a), y + 0.9 * r * np.sin(a), t) for a in
            np.linspace(0, 2 * np.pi, 48, endpoint=False)]
    cam = _camera((x, y, t - 0.3), 3.0, 35.0, 0.0, 1.9)
    img, _, uv, _ = render_view(d, (x - 1.5, x + 1.5, y - 1.5, y + 1.5), 400, polarity,
                                t - 0.6, cam, tmp_path / "c.png",
                                extra_points=np.array([(x, y, t)] + ring))
    grey = img[..., :3].mean(axis=2)
    from matplotlib.path import Path as MPath

    rows, cols = np.mgrid[0:grey.shape[0], 0:grey.shape[1]]
    pix = np.column_stack([cols.ravel() + 0.5, rows.ravel() + 0.5])
    inside = MPath(uv[1:]).contains_points(pix).reshape(grey.shape)
    cu, cv = uv[0]
    upper_left = inside & ((cols - cu) + (rows - cv) < 0)
    lower_right = inside & ((cols - cu) + (rows - cv) > 0)
    a, b = grey[upper_left].mean(), grey[lower_right].mean()
    assert (a > b + 5) if brighter == "upper_left" else (b > a + 5), (a, b)


def test_closeups_of_the_presets_differ_in_scale(tmp_path):
    from substrate import preset

    assert closeup_side_mm(preset("1.0mm")) == 5.0
    assert closeup_side_mm(preset("2.3mm")) == 10.0
