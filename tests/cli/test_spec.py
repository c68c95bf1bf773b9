"""``substrate spec``: the derived numbers of a cap as JSON, against the cap formulas."""

import json

import pytest


@pytest.mark.slow
def test_spec_json_keys(run_cli, analytic_cap):
    r = run_cli("spec", "--preset", "1.0mm", "--json")
    assert r.returncode == 0
    j = json.loads(r.stdout)
    R, h, _ = analytic_cap(1.0)
    for k in ("dimple_diameter_mm", "subtended_angle_deg", "pitch_mm", "sphere_radius_mm", "sag_mm",
              "fill_factor", "lighting_coverage_deg", "dimple_count"):
        assert k in j
    assert j["sphere_radius_mm"] == pytest.approx(R) and j["sag_mm"] == pytest.approx(h)
    assert j["lighting_coverage_deg"] == 140
    r = run_cli("spec", "--diameter", "2.3", "--angle", "70", "--json")
    j = json.loads(r.stdout)
    assert round(j["sag_mm"] * 1e3, 1) == 362.6 and "dimple_count" not in j
