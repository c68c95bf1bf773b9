"""The mask sampling template: its cells agree with an independent ray tracer written out
here (one concave spherical dimple of the substrate, film refraction by Snell's law), its
layout and description, its bytes repeat, and the build stage registers it."""

import hashlib
import json
import math
import zipfile

import numpy as np
import pytest

from substrate import preset
from substrate.export.mask_template import read_mask_template, write_mask_template
from substrate.optics import Film
from substrate.pipeline import BuildContext
from substrate.pipeline.stages import stage_mask_template

PRESETS = ("1.0mm", "2.3mm")


# -- independent ray tracer (part coordinates, one dimple of the substrate) ---------------
class Tracer:
    """Sphere of radius R whose centre sits R cos(eta/2) above the plate top at (cx, cy)."""

    def __init__(self, design, centre_xy):
        cap = design.cap
        self.R = cap.radius_mm
        self.a = cap.rim_radius_mm
        self.top = design.base_thickness_mm
        self.c = np.array([centre_xy[0], centre_xy[1],
                           self.top + math.sqrt(self.R**2 - self.a**2)])

    def hit(self, o, d):
        """First intersection below the plate top of the ray o + t d (t > 0) with the sphere."""
        oc = o - self.c
        b = oc @ d
        disc = b * b - (oc @ oc - self.R**2)
        assert disc >= 0, "ray misses the sphere"
        for t in sorted((-b - math.sqrt(disc), -b + math.sqrt(disc))):
            p = o + t * d
            if t > 1e-12 and p[2] <= self.top + 1e-12:
                return p
        raise AssertionError("ray does not reach the dimple")

    def normal(self, p):
        n = self.c - p  # concave mirror: towards the centre
        return n / np.linalg.norm(n)

    @staticmethod
    def mirror(d, n):
        return d - 2 * (d @ n) * n

    @staticmethod
    def refract(d, n, eta):
        """Snell refraction of unit d through a surface of unit normal n (n . d < 0)."""
        cos_i = -(n @ d)
        k = 1 - eta * eta * (1 - cos_i * cos_i)
        return eta * d + (eta * cos_i - math.sqrt(k)) * n


def _trace_down(tr, p, d, film):
    """From ink point p, travel along d (downwards) through film and gap to the dimple."""
    up = np.array([0.0, 0.0, 1.0])
    q = p.copy()
    if film.thickness_mm > 0:
        din = Tracer.refract(d, up, 1 / film.index)
        q = q + din * (film.thickness_mm / -din[2])
        d = Tracer.refract(din, up, film.index)
    q = q + d * (film.gap_mm / -d[2])
    assert abs(q[2] - tr.top) < 1e-9
    return tr.hit(q, d), d


@pytest.mark.parametrize(("name", "film"), [
    ("1.0mm", Film()), ("2.3mm", Film()), ("1.0mm", Film(gap_mm=0.01, thickness_mm=0.05)),
])
def test_template_cells_agree_with_ray_tracing(tmp_path, name, film):
    d = preset(name)
    npz, js, _ = write_mask_template(d, tmp_path, film=film)
    t = read_mask_template(npz)
    m = 7
    tr = Tracer(d, t["centers_mm"][m])
    ink = d.base_thickness_mm + film.ink_height_mm
    rng = np.random.default_rng(3)
    cells = np.argwhere(t["inside_cap"] & (t["echo_count"] > 0))
    assert len(cells) > 100
    for row, col in cells[rng.choice(len(cells), 12, replace=False)]:
        xy = t["centers_mm"][m] + t["local_xy_mm"][row, col]
        p = np.array([xy[0], xy[1], ink])
        # primary: look straight down through p, mirror the view ray: it must go to l1
        s1 = tr.hit(np.array([xy[0], xy[1], tr.top]), np.array([0.0, 0.0, -1.0]))
        to_light = Tracer.mirror(np.array([0.0, 0.0, -1.0]), tr.normal(s1))
        np.testing.assert_allclose(to_light, t["primary_dir"][row, col], atol=1e-9)
        # echo: light arriving along -l2 through p must, after the mirror, go to the viewer
        l2 = t["echo_dir"][row, col, 0]
        s2, d_in = _trace_down(tr, p, -l2, film)
        assert np.hypot(*(s2[:2] - t["centers_mm"][m])) <= d.cap.rim_radius_mm + 1e-9
        np.testing.assert_allclose(Tracer.mirror(d_in, tr.normal(s2)), [0, 0, 1], atol=1e-7)
        np.testing.assert_allclose(s2[:2] - t["centers_mm"][m],
                                   t["echo_point_mm"][row, col, 0, :2], atol=1e-7)


def test_template_layout_and_description(tmp_path):
    d = preset("1.0mm")
    npz, js, _ = write_mask_template(d, tmp_path)
    t = read_mask_template(npz)
    desc = json.loads(js.read_text())
    assert set(desc["arrays"]) == set(t)
    for k, a in desc["arrays"].items():
        assert a["shape"] == list(t[k].shape), k
    n = 32
    assert t["local_xy_mm"].shape == (n, n, 2)
    px = d.dimple_diameter_mm / n
    assert t["pixel_mm"] == pytest.approx(px)
    # row 0 is the +y edge, column 0 the -x edge, pixel centres
    assert t["local_xy_mm"][0, 0].tolist() == pytest.approx([-0.5 + px / 2, 0.5 - px / 2])
    rho = np.hypot(*np.moveaxis(t["local_xy_mm"], -1, 0))
    np.testing.assert_array_equal(t["inside_cap"], rho <= d.cap.rim_radius_mm)
    assert np.isnan(t["primary_dir"][~t["inside_cap"]]).all()
    assert (t["echo_count"][t["inside_cap"]] == 1).all()
    np.testing.assert_array_equal(t["centers_mm"], d.lattice.centers)
    assert np.nanmax(t["echo_deviation_deg"]) <= desc["summary"]["max_echo_deviation_deg"] + 1e-9
    # the light answered under a pixel comes from the far side of the axis
    inside = t["inside_cap"] & (rho > 0.1)
    dots = np.sum(t["primary_dir"][..., :2] * t["local_xy_mm"], axis=-1)
    assert (dots[inside] < 0).all()
    assert npz.stat().st_size < 100_000


def test_template_is_deterministic(tmp_path):
    d = preset("1.0mm")
    a, ja, _ = write_mask_template(d, tmp_path / "a")
    b, jb, _ = write_mask_template(d, tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()
    assert ja.read_bytes() == jb.read_bytes()
    with zipfile.ZipFile(a) as z:
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}


@pytest.mark.parametrize("name", PRESETS)
def test_stage_registers_template(tmp_path, name):
    ctx = BuildContext(design=preset(name), out_dir=tmp_path)
    stage_mask_template(ctx)
    art = ctx.artifacts["mask_sampling_template"]
    path = tmp_path / art["path"]
    assert art["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert art["samples_per_dimple"] == 32
    doc = ctx.artifacts["mask_sampling_template_doc"]
    assert json.loads((tmp_path / doc["path"]).read_text())["npz"] == path.name
    assert read_mask_template(path)["centers_mm"].shape == (preset(name).dimple_count, 2)
