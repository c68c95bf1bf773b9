"""Metrology: reading instrument scans and checking them against the design."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..model.design import Design, Tolerances
from .check import CheckOptions, CheckResult, check_scan
from .check.result import PolarityChoice
from .scan import AreaMap, Scan, read_data, read_scan

__all__ = ["AreaMap", "CheckOptions", "CheckResult", "Scan", "check", "check_scan", "read_data",
           "read_scan"]


def check(scan_paths: str | Path | Sequence[str | Path], design: Design, *,
          polarity: PolarityChoice = "auto", tip_radius_um: float | None = None,
          tolerances: Tolerances | None = None, options: CheckOptions | None = None,
          together: bool = False, **read_options: Any
          ) -> CheckResult | list[CheckResult]:
    """Read each scan file and check it against ``design``, dimple by dimple (an areal map
    in 3-D, a line scan along its section).

    One path gives one :class:`CheckResult`, a sequence of paths a list of them (one per
    file; ``together=True``: the line scans combined into one result, as the command does).
    ``read_options`` go to :func:`read_data` (``x_unit``, ``z_unit``, ``row``, ``z_column``,
    ``pixel_um``).
    """
    from .check.run import check_files

    single = isinstance(scan_paths, (str, Path))
    paths = [scan_paths] if single else list(scan_paths)
    kw = dict(tol=tolerances, opts=options, polarity=polarity, tip_radius_um=tip_radius_um,
              read_options=read_options)
    if together and not single:
        return check_files(paths, design, **kw)  # type: ignore[arg-type]
    results = [check_files([p], design, **kw)[0] for p in paths]  # type: ignore[arg-type]
    return results[0] if single else results
