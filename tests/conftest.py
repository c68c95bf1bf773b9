"""Shared by every test: the cap formulas written out independently of the code under test
(R = (d/2) / sin(t/2), h = R (1 - cos(t/2)), cap volume pi h^2 (3R - h) / 3), and the command
line run in a subprocess."""

import math
import os
import subprocess
import sys

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def _analytic_cap(d_mm: float, theta_deg: float = 70.0) -> tuple[float, float, float]:
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    h = R * (1 - math.cos(half))
    return R, h, math.pi * h * h * (3 * R - h) / 3


def _run_cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "substrate", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.fixture(scope="session")
def analytic_cap():
    """``analytic_cap(d_mm, theta_deg=70.0)``: (R, h, cap volume) from the formulas."""
    return _analytic_cap


@pytest.fixture(scope="session")
def run_cli():
    """``run_cli(*args, cwd=None)``: ``python -m substrate ARGS``, output captured as text."""
    return _run_cli
