"""Off-screen previews (pyvista): a picture of the part, repeatable to the byte."""

import numpy as np

from substrate.export.preview import WINDOW_PX, render_closeup, render_sheet


def test_previews_render_off_screen_and_repeat_exactly(tmp_path, small_design):
    from PIL import Image

    d = small_design()
    a = render_sheet(d, tmp_path / "a.png")
    b = render_sheet(d, tmp_path / "b.png")
    c = render_closeup(d, tmp_path / "c.png", polarity="substrate")
    assert a.read_bytes() == b.read_bytes()
    for p in (a, c):
        with Image.open(p) as im:
            assert im.size == WINDOW_PX
            px = np.asarray(im.convert("L"), float)
        assert px.std() > 10  # a picture, not a blank window
        assert (px < 250).mean() > 0.2  # the part fills a good share of the frame
