"""Reference cross-sections and tip dilation, against the cap formulas written out here."""

import json
import math

import numpy as np
import pytest
from cap_oracle import cap

from substrate import Design, DesignError, OptionError
from substrate.cli import main
from substrate.export.profiles import (
    fiducial_line,
    lattice_line,
    point_line,
    reference_profile,
    tip_dilate,
    write_reference_csv,
)
from substrate.metrology.scan import read_scan
from substrate.pipeline import BuildContext
from substrate.pipeline.stages import stage_profiles


def small(**kw):
    base = dict(
        name="small",
        dimple_diameter_mm=1.0,
        subtended_angle_deg=70.0,
        pitch_mm=1.05,
        size_mm=(9.0, 8.0),
        margin_mm=1.0,
        base_thickness_mm=2.0,
    )
    return Design(**{**base, **kw})


def cap_numbers(d_mm, theta_deg=70.0):
    c = cap(d_mm, theta_deg)
    return c.R_mm, c.h_mm, c.a_mm


def depth_um(rho_mm, d_mm=1.0):
    """Depth of a 70 deg cap below its rim plane at distance rho (um), 0 outside."""
    R, h, a = cap_numbers(d_mm)
    rho = np.asarray(rho_mm, float)
    return np.where(rho < a, (np.sqrt(np.clip(R * R - rho * rho, 0, None)) - (R - h)) * 1e3, 0.0)


@pytest.mark.parametrize("name,angle", [("row_x", 0.0), ("row_60", 60.0), ("row_120", 120.0)])
@pytest.mark.parametrize("lattice_angle", [0, 90])
def test_lattice_lines_run_through_centres_at_the_pitch(name, angle, lattice_angle):
    d = small(lattice_angle_deg=lattice_angle)
    line = lattice_line(d, name)
    u = line.direction
    ang = (lattice_angle + angle) % 180
    assert math.degrees(math.atan2(u[1], u[0])) % 180 == pytest.approx(ang, abs=1e-9)
    prof = reference_profile(d, line, polarity="substrate", step_mm=0.002)
    cr = np.array(prof.crossings)
    assert len(cr) >= 2
    assert np.allclose(cr[:, 1], 0, atol=1e-9)  # through centres
    assert np.allclose(np.diff(cr[:, 0]), 1.05, atol=1e-9)  # one pitch apart
    # ends on the plate edge
    w, h = d.size_mm
    for p in (line.start_mm, line.end_mm):
        assert min(abs(p[0]), abs(p[0] - w), abs(p[1]), abs(p[1] - h)) < 1e-9


@pytest.mark.parametrize("polarity,sign", [("master", 1), ("substrate", -1)])
def test_reference_heights_are_the_cap(polarity, sign):
    d = small()
    prof = reference_profile(d, lattice_line(d, "row_x"), polarity=polarity, step_mm=0.001)
    centres = np.array([s for s, _ in prof.crossings])
    rho = np.min(np.abs(prof.x_mm[:, None] - centres[None, :]), axis=1)
    assert prof.z_um == pytest.approx(sign * depth_um(rho), abs=1e-6)
    R, h, _ = cap_numbers(1.0)
    extreme = prof.z_um.max() if sign > 0 else prof.z_um.min()
    assert extreme == pytest.approx(sign * h * 1e3, abs=1e-3)
    # the land between neighbours (50 um) is flat at z = 0
    mid = centres[:-1] + 0.525
    assert np.interp(mid, prof.x_mm, prof.z_um) == pytest.approx(0.0, abs=1e-9)


def test_offset_line_sees_the_section_of_the_sphere():
    d = small()
    e = 0.2
    prof = reference_profile(
        d, lattice_line(d, "row_x").offset(e), polarity="master", step_mm=0.001
    )
    R, h, a = cap_numbers(1.0)
    assert all(abs(off - e) < 1e-9 for _, off in prof.crossings)
    # section depth sqrt(R^2 - e^2) - (R - h); chord 2 sqrt(a^2 - e^2)
    assert prof.z_um.max() == pytest.approx((math.sqrt(R * R - e * e) - (R - h)) * 1e3, abs=1e-3)
    s0 = prof.crossings[1][0]
    inside = prof.x_mm[(prof.z_um > 0) & (np.abs(prof.x_mm - s0) < 0.5)]
    assert inside.max() - inside.min() == pytest.approx(2 * math.sqrt(a * a - e * e), abs=0.003)


def test_tip_dilation_offsets_arcs_by_the_tip_radius():
    # concave arc of radius R (bottom at 0): a ball of radius r traces radius R - r, same bottom
    R, r = 0.2, 0.01  # mm
    x = np.arange(-0.1, 0.1, 2e-5)
    bowl = (R - np.sqrt(R * R - x * x)) * 1e3
    tr = tip_dilate(x, bowl, r * 1e3)
    inner = np.abs(x) < 0.05
    expect = (R - r - np.sqrt((R - r) ** 2 - x * x)) * 1e3
    assert tr[inner] == pytest.approx(expect[inner], abs=2e-3)
    # convex arc: R + r
    dome = -bowl
    tr = tip_dilate(x, dome, r * 1e3)
    expect = (np.sqrt((R + r) ** 2 - x * x) - (R + r)) * 1e3
    assert tr[inner] == pytest.approx(expect[inner], abs=2e-3)
    # a 1 um step down: the tip rounds the edge over one tip radius, sqrt(r^2 - d^2) - r
    z = np.where(x < 0, 0.0, -1.0)
    tr = tip_dilate(x, z, r * 1e3)
    edge = x[x < 0].max()  # the last sample on the upper side
    near = (x > 0) & (x < edge + 0.004)
    dd = x[near] - edge
    assert tr[near] == pytest.approx((np.sqrt(r * r - dd * dd) - r) * 1e3, abs=1e-6)
    assert tr[x < 0] == pytest.approx(0.0) and tip_dilate(x, z, 0.0) == pytest.approx(z)


@pytest.mark.slow
def test_csv_has_header_lines_and_reads_back_as_a_scan(tmp_path):
    d = small()
    line = lattice_line(d, "row_60")
    prof = reference_profile(d, line, polarity="substrate", step_mm=0.002, tip_radius_um=2.5)
    p = write_reference_csv(tmp_path / "ref.csv", prof)
    text = p.read_text()
    head = [ln for ln in text.splitlines() if ln.startswith("#")]
    assert any("design: small" in h for h in head)
    assert any(h.startswith("# line: row_60") for h in head)
    assert any("polarity: substrate" in h for h in head)
    assert any("tip_radius_um: 2.5" in h for h in head)
    assert "x_mm,z_um,z_tip_um" in text.splitlines()
    scan = read_scan(p)
    assert scan.points == len(prof.x_mm)
    assert scan.z_um == pytest.approx(prof.z_um, abs=1e-5)
    tip = read_scan(p, z_column=2)
    assert np.all(tip.z_um >= scan.z_um - 1e-5)  # the trace never dips below the surface


def test_fiducial_and_point_lines(tmp_path):
    d = small()
    manifest = {
        "design": d.to_dict(),
        "artifacts": {},
        "fiducials": [
            {"id": "F1", "kind": "cross", "x_mm": 0.5, "y_mm": 0.5, "size_mm": 1.0},
            {"id": "F2", "kind": "cross", "x_mm": 8.5, "y_mm": 7.5, "size_mm": 1.0},
        ],
    }
    line = fiducial_line(d, manifest, "F1", "F2")
    assert line.start_mm == (0.5, 0.5) and line.end_mm == (8.5, 7.5)
    assert line.length_mm == pytest.approx(math.hypot(8, 7))
    prof = reference_profile(d, line, step_mm=0.005)
    assert prof.z_um[0] == 0 and prof.z_um[-1] == 0 and prof.z_um.max() > 0
    mp = tmp_path / "manifest.json"
    mp.write_text(json.dumps(manifest))
    assert fiducial_line(d, mp, "F2", "F1").start_mm == (8.5, 7.5)
    with pytest.raises(OptionError, match="F9"):
        fiducial_line(d, manifest, "F1", "F9")
    with pytest.raises(DesignError, match="fiducials"):
        fiducial_line(d, {"design": {}}, "F1", "F2")
    with pytest.raises(OptionError, match="must lie on the"):
        point_line(d, (0, 0), (10, 0))
    assert point_line(d, (0, 4), (9, 4)).length_mm == pytest.approx(9)


def test_build_stage_registers_references(tmp_path):
    d = small(polarity="substrate")
    ctx = BuildContext(design=d, out_dir=tmp_path)
    stage_profiles(ctx)
    roles = set(ctx.artifacts)
    assert {"profile_reference_row_x", "profile_reference_row_60"} <= roles
    assert {"profile_reference_row_x_master", "profile_reference_row_60_master"} <= roles
    a = ctx.artifacts["profile_reference_row_x"]
    assert (
        a["polarity"] == "substrate"
        and a["line"] == "row_x"
        and a["step_mm"] == pytest.approx(0.001)
    )
    scan = read_scan(tmp_path / a["path"])
    assert scan.points == a["points"] and scan.z_um.min() == pytest.approx(
        -cap_numbers(1.0)[1] * 1e3, abs=0.01
    )


def test_cli_profile(tmp_path, capsys):
    def profile(args: str) -> int:
        return main(["profile", "--preset", "1.0mm", *args.split()])

    out = tmp_path / "p.csv"
    assert profile(f"--size 12x10 --line row_120 --step-um 2 --polarity substrate --out {out}") == 0
    assert read_scan(out).z_um.min() < -150
    assert profile("--size 12x10 --points 0 5 12 5 --step-um 5") == 0
    text = capsys.readouterr().out
    assert text.startswith("# substrate reference") and "x_mm,z_um" in text
    assert profile("--points 0 5 60 5") == 2  # leaves the 50 mm plate
