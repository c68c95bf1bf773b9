"""``substrate optics`` and the echo plot."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from substrate import preset
from substrate.optics import (
    Film,
    plot_echo,
)

PRESETS = ("1.0mm", "2.3mm")
SEED_ECHO_DEG = 12.9  # seed Fig. 6 / Sec. 8, 70 deg caps, film at the rim


# -- command line ---------------------------------------------------------------------------
# the command line once in the fast subset (the 2.3 mm preset in the full run)
@pytest.mark.parametrize("name", [PRESETS[0], pytest.param(PRESETS[1], marks=pytest.mark.slow)])
def test_cli_optics_json_and_plot(tmp_path, name):
    png = tmp_path / "echo.png"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "substrate",
            "optics",
            "--preset",
            name,
            "--json",
            "--plot",
            str(png),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for k in (
        "lighting_coverage_deg",
        "max_echo_deviation_deg",
        "deg_per_percent_radius",
        "deg_per_um_sag",
    ):
        assert math.isfinite(out[k]), k
    assert abs(out["max_echo_deviation_deg"] - SEED_ECHO_DEG) <= 0.1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_optics_text_and_errors(capsys):
    from substrate.cli.main import main

    r = subprocess.run(
        [sys.executable, "-m", "substrate", "optics", "--view-tilt", "10"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "max echo deviation" in r.stdout and "12.86 deg" in r.stdout
    assert main(["optics", "--film-um", "-5"]) == 2  # in this process: no second start-up
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "thickness_mm" in err


@pytest.mark.slow
def test_plot_echo_writes_png(tmp_path):
    p = plot_echo(preset("1.0mm"), tmp_path / "e.png", Film(thickness_mm=0.05))
    assert p.read_bytes()[:4] == b"\x89PNG"
