"""``substrate spec``: the derived numbers of a cap as JSON, against the cap formulas
written out here (d = 2 R sin(t/2), h = R (1 - cos(t/2)))."""

import json
import math
import subprocess
import sys

import pytest


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "substrate", *args], capture_output=True,
                          text=True)


def analytic_cap(d_mm, theta_deg=70.0):
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    return R, R * (1 - math.cos(half))


def test_spec_json_keys():
    r = run_cli("spec", "--preset", "1.0mm", "--json")
    assert r.returncode == 0
    j = json.loads(r.stdout)
    R, h = analytic_cap(1.0)
    for k in ("dimple_diameter_mm", "subtended_angle_deg", "pitch_mm", "sphere_radius_mm", "sag_mm",
              "fill_factor", "lighting_coverage_deg", "dimple_count"):
        assert k in j
    assert j["sphere_radius_mm"] == pytest.approx(R) and j["sag_mm"] == pytest.approx(h)
    assert j["lighting_coverage_deg"] == 140
    r = run_cli("spec", "--diameter", "2.3", "--angle", "70", "--json")
    j = json.loads(r.stdout)
    assert round(j["sag_mm"] * 1e3, 1) == 362.6 and "dimple_count" not in j
