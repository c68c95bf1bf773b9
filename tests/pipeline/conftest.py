"""Shared by the build tests: the command line run in a subprocess, and the cap formulas
written out here (d = 2 R sin(t/2), h = R (1 - cos(t/2)))."""

import math
import subprocess
import sys

import pytest


def _run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "substrate", *args], capture_output=True,
                          text=True, cwd=cwd)


def _analytic_cap(d_mm, theta_deg=70.0):
    half = math.radians(theta_deg) / 2
    R = d_mm / 2 / math.sin(half)
    h = R * (1 - math.cos(half))
    return R, h, math.pi * h * h * (3 * R - h) / 3


@pytest.fixture(scope="session")
def run_cli():
    """``run_cli(*args, cwd=None)``: ``python -m substrate ARGS``, output captured as text."""
    return _run_cli


@pytest.fixture(scope="session")
def analytic_cap():
    """``analytic_cap(d_mm, theta_deg=70.0)``: (R, h, cap volume) from the formulas."""
    return _analytic_cap
