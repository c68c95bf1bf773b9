"""A panel's part artworks (issue 19: a 999-part panel spent minutes before stage 1 drawing
every part's whole artwork to check it, and again to draw it). Each part but the first is
now the first part's artwork with its own text layer: here every part so made is compared
with the part drawn alone and whole (``part_artwork``, the reference), and the number of
whole part drawings is counted in the build's check and in the panel's artwork.

The part: 32 x 32 mm of the 2.3 mm preset, margin 5 mm (see tests/model/test_panel.py)."""

import numpy as np
import pytest

import registration.panel_mask as pm
from registration.mask import MaskOptions
from substrate import preset
from substrate.pipeline import BuildOptions

PART = dict(name="cp", size_mm=(32.0, 32.0), margin_mm=5.0)


def panel(rows, columns, **part):
    return preset("2.3mm").replace(**{**PART, **part}).replace(
        panel={"rows": rows, "columns": columns, "street_mm": 1.0, "border_mm": 6.0})


def _same_layers(a, b):
    assert [lay.name for lay in a.layers] == [lay.name for lay in b.layers]
    for x, y in zip(a.layers, b.layers, strict=True):
        assert len(x.pieces) == len(y.pieces), x.name
        for p, q in zip(x.pieces, y.pieces, strict=True):
            assert np.array_equal(p.outer, q.outer) and len(p.holes) == len(q.holes)
            assert all(np.array_equal(h, k) for h, k in zip(p.holes, q.holes, strict=True))


@pytest.mark.parametrize("toner_side", ["down", "up"])
def test_each_part_is_the_part_drawn_alone(toner_side):
    d = panel(1, 3)
    opts = MaskOptions(toner_side=toner_side, polarity="substrate")
    serials = []
    for p, art, t, info in pm.part_artworks(d, opts):
        ref, t_ref, info_ref = pm.part_artwork(d, p, opts)
        _same_layers(art, ref)
        assert (art.title, art.meta, info) == (ref.title, ref.meta, info_ref)
        assert (t.ax, t.bx, t.ay, t.by) == (t_ref.ax, t_ref.bx, t_ref.ay, t_ref.by)
        serials.append(art.meta["design"])
    assert serials == [p.serial for p in d.panel.parts] and len(set(serials)) == 3


def test_planning_draws_one_part_whole_not_every_part(monkeypatch):
    d = panel(2, 3)
    whole = []
    real = pm.mask_artwork
    monkeypatch.setattr(pm, "mask_artwork", lambda *a, **k: whole.append(1) or real(*a, **k))
    BuildOptions(polarities=("master",)).check(d)
    assert len(whole) == 1  # was 6: every part, before the first progress line
    art, _, _ = pm.panel_mask_artwork(d)
    assert len(whole) == 2  # was 6 more
    n_text = sum(len(lay.pieces) for lay in art.layers if lay.name == "text")
    one = pm.part_artwork(d, d.panel.parts[0])[0]
    assert n_text > 6 * 0.9 * sum(len(lay.pieces) for lay in one.layers if lay.name == "text")
