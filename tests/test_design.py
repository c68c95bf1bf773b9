"""The design model, the cap solver and the lattice, against the analytic formulas and the seed."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import substrate
from substrate import Design, DesignError, preset, solve_cap
from substrate.errors import ContradictionError


def analytic(d_mm, theta_deg):
    """R = (d/2) / sin(theta/2), sag = R (1 - cos(theta/2)), written out independently."""
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    return R, R * (1 - math.cos(half))


@pytest.mark.parametrize("name,d,R_seed,sag_um_seed", [("1.0mm", 1.0, 0.8717, 157.6), ("2.3mm", 2.3, 2.005, 362.6)])
def test_presets_match_seed_numbers(name, d, R_seed, sag_um_seed):
    des = preset(name)
    R, h = analytic(d, 70)
    assert des.dimple_diameter_mm == d and des.subtended_angle_deg == 70
    assert des.cap.radius_mm == pytest.approx(R, rel=1e-12)
    assert des.cap.sag_mm == pytest.approx(h, rel=1e-12)
    assert round(des.cap.radius_mm, 4 if d == 1.0 else 3) == R_seed
    assert round(des.cap.sag_mm * 1e3, 1) == sag_um_seed
    der = des.derived()
    assert der["max_normal_tilt_deg"] == 35 and der["lighting_coverage_deg"] == 140
    assert der["cap_volume_mm3"] == pytest.approx(math.pi * h * h * (3 * R - h) / 3, rel=1e-12)
    p = des.pitch_mm
    assert der["fill_factor"] == pytest.approx((math.pi * d * d / 4) / (math.sqrt(3) / 2 * p * p))
    assert der["dimple_count"] == len(des.lattice.centers) > 100


def test_touching_fill_factor_is_hexagonal_packing():
    des = preset("1.0mm").replace(land_mm=0.0)
    assert des.pitch_mm == 1.0
    assert des.fill_factor == pytest.approx(math.pi / (2 * math.sqrt(3)))


@pytest.mark.parametrize("pair", [("diameter_mm", "angle_deg"), ("diameter_mm", "radius_mm"),
                                  ("diameter_mm", "sag_mm"), ("radius_mm", "sag_mm"),
                                  ("radius_mm", "angle_deg"), ("sag_mm", "angle_deg")])
def test_solver_any_two(pair):
    R, h = analytic(1.0, 70)
    truth = {"diameter_mm": 1.0, "angle_deg": 70.0, "radius_mm": R, "sag_mm": h}
    cap = solve_cap(**{k: truth[k] for k in pair})
    assert cap.diameter_mm == pytest.approx(1.0, rel=1e-9)
    assert cap.angle_deg == pytest.approx(70.0, rel=1e-9)
    assert cap.radius_mm == pytest.approx(R, rel=1e-9)
    assert cap.sag_mm == pytest.approx(h, rel=1e-9)


def test_solver_consistent_three_and_four():
    R, h = analytic(2.3, 70)
    assert solve_cap(diameter_mm=2.3, angle_deg=70, sag_mm=h, radius_mm=R).radius_mm == pytest.approx(R)


def test_solver_names_the_seed_contradiction():
    # The seed: 1.0 mm dimples subtending 70 deg (Sec. 11) and "a depth on the order of 50 microns" (Fig. 14)
    with pytest.raises(ContradictionError) as ei:
        solve_cap(diameter_mm=1.0, angle_deg=70, sag_mm=0.050)
    msg = str(ei.value)
    assert "sag 157.6 um" in msg  # d and angle imply
    # d and 50 um imply R = (d^2/4 + h^2) / 2h and angle 2 atan(d/2 / (R - h))
    R_dh = (0.25 + 0.05**2) / 0.1
    assert f"radius {R_dh:.4f} mm" in msg
    ang = 2 * math.degrees(math.atan2(0.5, R_dh - 0.05))
    assert f"angle {ang:.2f} deg" in msg
    # angle and 50 um imply a 0.317 mm dimple
    R_ah = 0.05 / (1 - math.cos(math.radians(35)))
    assert f"diameter {2 * R_ah * math.sin(math.radians(35)):.4f} mm" in msg
    assert len(ei.value.report["pairs"]) == 3


def test_solver_refuses_impossible_pairs():
    with pytest.raises(DesignError, match="radius_mm=0.4 must be >= diameter_mm/2"):
        solve_cap(diameter_mm=1.0, radius_mm=0.4)
    with pytest.raises(DesignError, match="need two"):
        solve_cap(diameter_mm=1.0)


@pytest.mark.parametrize("kw,match", [
    (dict(dimple_diameter_mm=-1.0), "dimple_diameter_mm=-1.0 must be a finite number > 0"),
    (dict(subtended_angle_deg=180.0), r"subtended_angle_deg=180.0 must be in \(0, 180\)"),
    (dict(subtended_angle_deg=0.0), "subtended_angle_deg=0.0 must be a finite number > 0"),
    (dict(pitch_mm=0.9), "pitch_mm=0.9 must be >= dimple_diameter_mm=1"),
    (dict(size_mm=(-5.0, 10.0)), "size_mm width=-5.0 must be a finite number > 0"),
    (dict(size_mm=(8.0, 8.0)), "too small for one dimple"),
    (dict(base_thickness_mm=0.1), "base_thickness_mm=0.1 must be > sag"),
    (dict(polarity="mold"), "polarity='mold' must be one of master, substrate"),
    (dict(lattice_angle_deg=45), "lattice_angle_deg=45 must be 0"),
    (dict(name="a/b"), "name='a/b' must be"),
    (dict(margin_mm=-1.0), "margin_mm=-1.0 must be a finite number >= 0"),
])
def test_bad_design_values_named(kw, match):
    base = dict(name="t", dimple_diameter_mm=1.0, pitch_mm=1.05, size_mm=(20.0, 20.0), margin_mm=4.0,
                base_thickness_mm=2.0)
    base.update(kw)
    with pytest.raises(DesignError, match=match):
        Design(**base)


def test_design_file_round_trip_and_unknown_keys(tmp_path):
    d = preset("2.3mm").replace(lattice_angle_deg=90, name="rt")
    for suffix in (".toml", ".json"):
        p = d.save(tmp_path / f"d{suffix}")
        assert substrate.load_design(p) == d
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ndimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\ncolour = "red"\n')
    with pytest.raises(DesignError, match="unknown key 'colour'"):
        substrate.load_design(bad)
    bad.write_text('dimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\n[tolerances]\nsag = 2\n')
    with pytest.raises(DesignError, match="unknown key tolerances.sag"):
        substrate.load_design(bad)


def test_land_and_rows_columns():
    d = Design(name="rc", dimple_diameter_mm=1.0, land_mm=0.05, rows=4, columns=5, margin_mm=2.0)
    assert d.pitch_mm == pytest.approx(1.05)
    assert d.dimple_count == 20
    with pytest.raises(DesignError, match="disagree"):
        Design(name="x", dimple_diameter_mm=1.0, pitch_mm=1.1, land_mm=0.05, rows=2, columns=2)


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
        des = Design(name="h", dimple_diameter_mm=d, land_mm=land, size_mm=(w, h), margin_mm=margin,
                     base_thickness_mm=2 * d, lattice_angle_deg=angle)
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


def test_import_is_light():
    import subprocess
    import sys

    code = ("import sys, substrate, substrate.model.design, substrate.model.surface; "
            "heavy=[m for m in ('OCP','cadquery','vtk','pyvista','manifold3d','trimesh','matplotlib') if m in sys.modules]; "
            "print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("angle", [0, 90])
def test_surface_height_matches_sphere_equation(angle):
    """The analytic surface against a brute-force nearest centre and the sphere equation."""
    from scipy.spatial import cKDTree

    from substrate.model.surface import surface_height

    d = preset("1.0mm").replace(lattice_angle_deg=angle)
    rng = np.random.default_rng(3)
    pts = rng.random((20000, 2)) * np.array(d.size_mm)
    dist, _ = cKDTree(d.lattice.centers).query(pts)
    R, h = analytic(1.0, 70)
    cap = np.where(dist < 0.5, np.sqrt(np.maximum(R * R - dist * dist, 0)) - (R - h), 0.0)
    for pol, s in (("master", 1), ("substrate", -1)):
        z = surface_height(d, pts[:, 0], pts[:, 1], pol)
        np.testing.assert_allclose(z, d.base_thickness_mm + s * cap, atol=1e-12)


@pytest.mark.parametrize("key,value,needle", [
    ("name", '""', "name='' must be"),
    ("dimple_diameter_mm", '"wide"', "dimple_diameter_mm='wide' must be a number"),
    ("subtended_angle_deg", "200.0", "subtended_angle_deg=200.0 must be in (0, 180)"),
    ("pitch_mm", "-1.0", "pitch_mm=-1.0 must be a finite number > 0"),
    ("land_mm", "-0.1", "land_mm=-0.1 must be a finite number >= 0"),
    ("polarity", '"mould"', "polarity='mould' must be one of master, substrate"),
    ("size_mm", "[50.0]", "size_mm=(50.0,) must be [width, height]"),
    ("rows", "0", "rows=0 must be a whole number >= 1"),
    ("margin_mm", "-2.0", "margin_mm=-2.0 must be a finite number >= 0"),
    ("base_thickness_mm", "0.1", "base_thickness_mm=0.1 must be > sag"),
    ("lattice_angle_deg", "30", "lattice_angle_deg=30 must be 0 (rows along x) or 90 (rows along y)"),
    ("fiducial_kind", '"star"', "fiducial_kind='star' must be one of cross, dot, none"),
    ("fiducial_size_mm", "0.0", "fiducial_size_mm=0.0 must be a finite number > 0"),
    ("fiducial_height_mm", "-0.05", "fiducial_height_mm=-0.05 must be a finite number > 0"),
    ("pin_holes", '"yes"', "pin_holes='yes' must be true or false"),
    ("pin_diameter_mm", "0.0", "pin_diameter_mm=0.0 must be a finite number > 0"),
    ("tolerances", "{ sag_um = -2.0 }", "tolerances.sag_um=-2.0 must be a finite number > 0"),
])
def test_every_design_file_field_has_an_actionable_message(tmp_path, key, value, needle):
    fields = {"name": '"t"', "dimple_diameter_mm": "1.0", "pitch_mm": "1.05",
              "size_mm": "[50.0, 50.0]", "base_thickness_mm": "2.0"}
    if key == "land_mm":
        fields.pop("pitch_mm")
    if key == "rows":
        fields.pop("size_mm")
        fields["columns"] = "5"
    fields[key] = value
    f = tmp_path / "d.toml"
    f.write_text("".join(f"{k} = {v}\n" for k, v in fields.items()))
    with pytest.raises(DesignError) as ei:
        substrate.load_design(f)
    assert needle in str(ei.value)
