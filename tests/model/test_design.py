"""The design value: validation, design files, presets' derived numbers."""

import pytest

import substrate
from substrate import Design, DesignError, preset


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(dimple_diameter_mm=-1.0), "dimple_diameter_mm=-1.0 must be a finite number > 0"),
        (dict(subtended_angle_deg=180.0), r"subtended_angle_deg=180.0 must be in 1 \.\. 179"),
        (dict(subtended_angle_deg=0.0), "subtended_angle_deg=0.0 must be a finite number > 0"),
        (dict(pitch_mm=0.9), "pitch_mm=0.9 must be >= dimple_diameter_mm=1"),
        (dict(size_mm=(-5.0, 10.0)), "size_mm width=-5.0 must be a finite number > 0"),
        (dict(size_mm=(8.0, 8.0)), "too small for one dimple"),
        (dict(base_thickness_mm=0.1), "base_thickness_mm=0.1 must be > sag"),
        (dict(polarity="mold"), "polarity='mold' must be one of master, substrate"),
        (dict(lattice_angle_deg=45), "lattice_angle_deg=45 must be 0"),
        (dict(name="a/b"), "name='a/b' must be"),
        (dict(margin_mm=-1.0), "margin_mm=-1.0 must be a finite number >= 0"),
    ],
)
def test_bad_design_values_named(kw, match):
    base = dict(
        name="t",
        dimple_diameter_mm=1.0,
        pitch_mm=1.05,
        size_mm=(20.0, 20.0),
        margin_mm=4.0,
        base_thickness_mm=2.0,
    )
    base.update(kw)
    with pytest.raises(DesignError, match=match):
        Design(**base)


def test_design_file_round_trip_and_unknown_keys(tmp_path):
    d = preset("2.3mm").replace(lattice_angle_deg=90, name="rt")
    for suffix in (".toml", ".json"):
        p = d.save(tmp_path / f"d{suffix}")
        assert substrate.load_design(p) == d
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "x"\ndimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\n'
        'colour = "red"\n'
    )
    with pytest.raises(DesignError, match="unknown key 'colour'"):
        substrate.load_design(bad)
    bad.write_text(
        "dimple_diameter_mm = 1.0\npitch_mm = 1.05\nsize_mm = [20, 20]\n[tolerances]\nsag = 2\n"
    )
    with pytest.raises(DesignError, match="unknown key tolerances.sag"):
        substrate.load_design(bad)


def test_land_and_rows_columns():
    d = Design(name="rc", dimple_diameter_mm=1.0, land_mm=0.05, rows=4, columns=5, margin_mm=2.0)
    assert d.pitch_mm == pytest.approx(1.05)
    assert d.dimple_count == 20
    with pytest.raises(DesignError, match="disagree"):
        Design(name="x", dimple_diameter_mm=1.0, pitch_mm=1.1, land_mm=0.05, rows=2, columns=2)


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("name", '""', "name='' must be"),
        ("dimple_diameter_mm", '"wide"', "dimple_diameter_mm='wide' must be a number"),
        ("subtended_angle_deg", "200.0", "subtended_angle_deg=200.0 must be in 1 .. 179"),
        ("pitch_mm", "-1.0", "pitch_mm=-1.0 must be a finite number > 0"),
        ("land_mm", "-0.1", "land_mm=-0.1 must be a finite number >= 0"),
        ("polarity", '"mould"', "polarity='mould' must be one of master, substrate"),
        ("size_mm", "[50.0]", "size_mm=(50.0,) must be [width, height]"),
        ("rows", "0", "rows=0 must be a whole number in 1 .. 1000000"),
        ("margin_mm", "-2.0", "margin_mm=-2.0 must be a finite number >= 0"),
        ("base_thickness_mm", "0.1", "base_thickness_mm=0.1 must be > sag"),
        (
            "lattice_angle_deg",
            "30",
            "lattice_angle_deg=30 must be 0 (rows along x) or 90 (rows along y)",
        ),
        ("fiducial_kind", '"star"', "fiducial_kind='star' must be one of cross, dot, none"),
        ("fiducial_size_mm", "0.0", "fiducial_size_mm=0.0 must be a finite number > 0"),
        ("fiducial_height_mm", "-0.05", "fiducial_height_mm=-0.05 must be a finite number > 0"),
        ("pin_holes", '"yes"', "pin_holes='yes' must be true or false"),
        ("pin_diameter_mm", "0.0", "pin_diameter_mm=0.0 must be a finite number > 0"),
        ("tolerances", "{ sag_um = -2.0 }", "tolerances.sag_um=-2.0 must be a finite number > 0"),
    ],
)
def test_every_design_file_field_has_an_actionable_message(tmp_path, key, value, needle):
    fields = {
        "name": '"t"',
        "dimple_diameter_mm": "1.0",
        "pitch_mm": "1.05",
        "size_mm": "[50.0, 50.0]",
        "base_thickness_mm": "2.0",
    }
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
