"""Metrology: reading instrument scans and checking them against the design."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..model.design import Design, Tolerances
from .check import CheckResult, check_scan
from .scan import Scan, read_scan

__all__ = ["CheckResult", "Scan", "check", "check_scan", "read_scan"]


def check(scan_paths: str | Path | Sequence[str | Path], design: Design, *,
          polarity: str = "auto", tip_radius_um: float | None = None,
          tolerances: Tolerances | None = None, **read_options: Any
          ) -> CheckResult | list[CheckResult]:
    """Read each scan file and check it against ``design``, dimple by dimple.

    One path gives one :class:`CheckResult`, a sequence of paths a list of them.
    ``read_options`` go to :func:`read_scan` (``x_unit``, ``z_unit``, ``row``, ``z_column``).
    """
    single = isinstance(scan_paths, (str, Path))
    paths = [scan_paths] if single else list(scan_paths)
    results = [check_scan(read_scan(p, **read_options), design, polarity=polarity,
                          tip_radius_um=tip_radius_um, tolerances=tolerances) for p in paths]
    return results[0] if single else results
