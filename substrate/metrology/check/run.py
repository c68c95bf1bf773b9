"""Scan files to results: each file read once, areal maps checked in 3-D, line scans alone
or together (several scans of one part), and the report and CSV written for them."""

from __future__ import annotations

import csv
import io
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import ScanCorrupt
from ...io import atomic_write_bytes
from ...model.design import Design, Tolerances
from ..scan import AreaMap, Scan, read_data
from .line import judge_line, measure_line
from .params import DEFAULTS, CheckOptions
from .result import CheckResult, PolarityChoice

if TYPE_CHECKING:
    from .areal import MapFrame

__all__ = ["check_files", "report_paths", "write_csv", "write_reports"]


def _guarded(what: str, fn: Callable[[], Any]) -> Any:
    """Run a check step; a numerical failure on a pathological scan is one line (exit 2),
    and numpy's warnings on empty or undefined slices stay quiet (their cases are handled).
    An ImportError is not the scan's fault (a broken install): it goes on to the command's
    boundary, an internal error (exit 70), not a corrupt scan."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            return fn()
    except (ValueError, ArithmeticError, IndexError) as e:
        from ...errors import SubstrateError

        if isinstance(e, SubstrateError):
            raise
        msg = (str(e).strip().splitlines() or [type(e).__name__])[0][:120]
        raise ScanCorrupt(f"{what}: the check cannot fit this scan ({type(e).__name__}: "
                          f"{msg})") from None


def check_files(
    paths: Sequence[str | Path],
    design: Design,
    *,
    tol: Tolerances | None = None,
    opts: CheckOptions | None = None,
    polarity: PolarityChoice = "auto",
    tip_radius_um: float | None = None,
    lines: Sequence[Sequence[float]] | None = None,
    origin: Sequence[float] | None = None,
    map_frame: MapFrame = "part",
    progress: Callable[[str], None] | None = None,
    read_options: dict[str, Any] | None = None,
) -> list[CheckResult]:
    """One result per areal map, and one for the line scans together (each alone if none
    says where it ran)."""
    from .lines import LineGeometry, check_lines

    tol = tol or design.tolerances
    opts = opts or DEFAULTS
    data = [read_data(p, **(read_options or {})) for p in paths]
    results: list[CheckResult] = []
    line_scans: list[tuple[int, Scan]] = []
    for k, d in enumerate(data):
        if isinstance(d, AreaMap):
            from .areal import check_map

            results.append(_guarded(d.source, lambda d=d: check_map(
                d, design, tol=tol, opts=opts, polarity=polarity, origin=origin,
                map_frame=map_frame, progress=progress)))
        else:
            line_scans.append((k, d))
    kw = {"polarity": polarity, "tip_radius_um": tip_radius_um, "tolerances": tol,
          "options": opts, "progress": progress}
    geos = []
    for k, s in line_scans:
        if lines is not None:
            geos.append(LineGeometry.from_points(*lines[k]))
        elif s.start_mm is not None and s.direction is not None:
            geos.append(LineGeometry(tuple(s.start_mm), tuple(s.direction), False))
        else:
            geos.append(None)
    lms = [_guarded(s.source, lambda s=s: measure_line(s, design, **kw)) for _, s in line_scans]
    if len(lms) > 1:
        for (_, s), g, lm in zip(line_scans, geos, lms, strict=True):
            if g is None:
                lm.notes.append(f"{s.source}: not placed (no --line, and the file states no "
                                "start and direction): judged alone, not combined with the "
                                "other scans")
    if len(lms) == 1 and (geos[0] is None or not geos[0].part):
        results.append(_guarded(lms[0].scan.source, lambda: judge_line(lms[0])))
    elif lms:
        combined, _ = _guarded("the scans", lambda: check_lines(lms, geos, design))
        results.append(combined)
    return results


def write_reports(results: list[CheckResult], path: str | Path) -> list[Path]:
    """The PNG report of every result (of a map: its field report): the first at ``path``,
    the k-th (k >= 2) beside it as ``<stem>-<k><suffix>``. Returns the paths written."""
    from .report import write_report

    return [write_report(r, q) for r, q in zip(results, report_paths(path, len(results)),
                                                strict=True)]


def report_paths(path: str | Path, n: int) -> list[Path]:
    """Where the reports of ``n`` results go: ``path``, then ``<stem>-<k><suffix>``."""
    p = Path(path)
    return [p if k == 1 else p.with_name(f"{p.stem}-{k}{p.suffix}") for k in range(1, n + 1)]


#: CSV columns: per dimple, then per quantity its value, u, U and verdict
CSV_FIELDS = ("index", "x_mm", "y_mm", "verdict", "partial", "missing", "scans")
CSV_QUANTITIES = ("radius_mm", "sag_um", "rim_diameter_mm", "position_um", "form_rms_um",
                  "form_pv_um", "lighting_deg")


def write_csv(results: list[CheckResult], path: str | Path) -> Path:
    """One row per dimple of every result: x_mm, y_mm, verdict and, for each quantity, its
    value, u, U and verdict (``radius_mm``, ``radius_mm_u``, ``radius_mm_U``,
    ``radius_mm_verdict``, ...)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head = list(CSV_FIELDS) + [f"{q}{s}" for q in CSV_QUANTITIES
                               for s in ("", "_u", "_U", "_verdict")] + ["source"]
    w.writerow(head)
    for r in results:
        src = r.scan.get("source") or ";".join(r.scan.get("files", []))
        for d in r.dimples:
            row: list[Any] = [d.index, _g(d.x_mm), _g(d.y_mm), d.verdict, 0, int(d.missing),
                              " ".join(map(str, d.scans))]
            for q in CSV_QUANTITIES:
                m = d.quantities.get(q)
                row += ["", "", "", ""] if m is None else [_g(m.value), _g(m.u), _g(m.U),
                                                           m.verdict]
            w.writerow(row + [src])
        for p in list(r.partial) + [s for s in r.skipped if "cut by" in s.get("reason", "")]:
            # cut by the map edge or the scan's ends: listed, never judged
            w.writerow(["", _g(p.get("x_mm")), _g(p.get("y_mm")), "partial", 1, 0, ""]
                       + [""] * (4 * len(CSV_QUANTITIES)) + [src])
    return atomic_write_bytes(path, buf.getvalue().encode("utf-8"))


def _g(v: float | None) -> str:
    return "" if v is None else f"{v:.7g}"
