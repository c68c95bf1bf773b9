"""No registration mark lies in a keep-out (``[[keep_outs]]``: ejector pins, gates, labels).

The issue's 100 mm wafer had its verniers V1x and V2x placed inside its centre keep-out K1:
the free-zone search took a keep-out, which holds no dimples, for free space. Checked here
against geometry the test computes itself: the mark's relief as drawn (``outline``, sampled
densely) and its mask artwork's box, against each keep-out circle by plain distances, on the
layouts the issue names, each with a keep-out put where its first mark F1 went without one.
"""

import math

import numpy as np
import pytest

from registration.fiducials import outline, place_fiducials
from substrate import DesignError, preset

#: the issue's layouts (margins as tests/export/test_spec_layout.py's PLATES)
WAFER100 = dict(outline={"shape": "wafer", "diameter_mm": 100}, margin_mm=3.0,
                keep_outs=[{"shape": "circle", "center_mm": [50, 50], "diameter_mm": 8}])
LAYOUTS = {
    "default": ("1.0mm", {}),
    "coupon15_2.3": ("2.3mm", dict(size_mm=(15.0, 15.0), margin_mm=2.8)),
    "wafer100": ("1.0mm", WAFER100),
    "wafer150": ("2.3mm", dict(outline={"shape": "wafer", "diameter_mm": 150}, margin_mm=3.0)),
    "a4": ("1.0mm", dict(size_mm=(210.0, 297.0))),
}


def _samples(loop, step=0.01):
    pts = []
    if hasattr(loop, "r"):  # a Circle
        t = np.linspace(0, 2 * math.pi, 720)
        return np.c_[loop.cx + loop.r * np.cos(t), loop.cy + loop.r * np.sin(t)]
    for a, b in zip(loop, np.roll(loop, -1, axis=0), strict=True):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return np.concatenate(pts)


def _box_circle_gap(box, cx, cy, r):
    """Distance from the axis box (x0, y0, x1, y1) to the circle's disc (negative: they
    overlap)."""
    x0, y0, x1, y1 = box
    dx, dy = max(x0 - cx, 0.0, cx - x1), max(y0 - cy, 0.0, cy - y1)
    return math.hypot(dx, dy) - r


def _gaps(fids, circles):
    """(id, gap) of every mark against every keep-out circle: the relief's outline samples
    (and its centre, for a mark drawn round a keep-out) and the mask artwork's box."""
    out = []
    for f in fids:
        pts = np.concatenate([_samples(lp) for lp in outline(f, tol_mm=1e-4)]
                             + [[[f.x_mm, f.y_mm]]])
        kind, e = f.mask_extent()
        for cx, cy, r in circles:
            relief = float(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy).min() - r)
            mask = (math.hypot(e[0] - cx, e[1] - cy) - e[2] - r if kind == "circle"
                    else _box_circle_gap(e, cx, cy, r))
            out.append((f.id, min(relief, mask)))
    return out


def _with_keep_out_at_f1(base, kw):
    d0 = preset(base).replace(name="k", **kw)
    f1 = next(f for f in place_fiducials(d0) if f.id == "F1")
    ko = {"shape": "circle", "center_mm": [f1.x_mm, f1.y_mm], "diameter_mm": 3.0}
    return d0.replace(keep_outs=[*(k.spec for k in d0.keep_outs), ko])


def _circles(design):
    return [(k.spec["center_mm"][0], k.spec["center_mm"][1], k.spec["diameter_mm"] / 2)
            for k in design.keep_outs]


@pytest.mark.slow
def test_the_wafer_verniers_stay_out_of_its_keep_out():
    """The issue's case: K1 (8 mm at the centre of the 100 mm wafer) holds no mark; the
    verniers that fit nowhere else are left out (and the plan says so), not put in K1."""
    d = preset("1.0mm").replace(name="wafer100", **WAFER100)
    fids = place_fiducials(d)
    assert {"F1", "F2", "F3", "F4"} <= {f.id for f in fids}
    gaps = _gaps(fids, _circles(d))
    assert min(g for _, g in gaps) > 0, [x for x in gaps if x[1] <= 0]


@pytest.mark.parametrize("name", [
    "coupon15_2.3",
    pytest.param("default", marks=pytest.mark.slow),
    pytest.param("wafer100", marks=pytest.mark.slow),
    pytest.param("wafer150", marks=pytest.mark.slow),
    pytest.param("a4", marks=pytest.mark.slow),
])
def test_no_mark_lies_in_a_keep_out_where_a_mark_would_go(name):
    """A 3 mm keep-out where F1 was placed without it: the marks move out of it (the four
    marks still placed), none enters any keep-out, F1 included."""
    d = _with_keep_out_at_f1(*LAYOUTS[name])
    fids = place_fiducials(d)
    assert {"F1", "F2", "F3", "F4"} <= {f.id for f in fids}
    gaps = _gaps(fids, _circles(d))
    assert min(g for _, g in gaps) > 0, [x for x in gaps if x[1] <= 0]


def test_a_plate_with_no_room_outside_its_keep_outs_is_refused_in_one_line():
    """A 10 mm coupon with a keep-out on its F1 corner has no room for a chiral set: refused
    (DesignError naming the plate, its keep-outs and the marks), not marked inside the
    keep-out."""
    d = _with_keep_out_at_f1("1.0mm", dict(size_mm=(10.0, 10.0), margin_mm=3.0))
    with pytest.raises(DesignError, match="outside its keep-outs has no room for "
                                          "fiducial_kind"):
        place_fiducials(d)
