"""Check a measured cross-section against the design, dimple by dimple.

The steps, in the order they run (all lengths in mm; um only in the results)::

    raw scan --(polarity: features pointing down)--> envelope line (rough tilt)
      -> runs deeper than 30 % of the sag = candidate dimples (spikes, partial ones set aside)
      -> land = everything outside the candidates' rims: robust line fit = tilt and offset
      -> per dimple: circle fit inside the rim band  -> tip correction (R -/+ r)
      -> chord shorter than the design's: the line missed the apex -> offset and corrected R, sag
      -> centres matched to the lattice line: pitch, missing dimples
      -> verdict against the design's tolerances

Levelling on the land matters: a line fitted through the whole profile leans into the
dimples, tilting and lifting the reference and so biasing every sag. A stylus of tip
radius r records a concave arc of radius R as an arc of radius R - r (a convex one as
R + r) with the same apex, so the fitted radius is corrected by r and the sag is not.

Modules: :mod:`.measure` (polarity, candidates, land, per-dimple sections) on the plain
numerics of :mod:`.fitting`, :mod:`.judging` (tolerances to verdicts and reasons),
:mod:`.result` (what the check returns), :mod:`.report` (the PNG), :mod:`.params` (the
checker's fixed numbers).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import OptionError
from ...model.design import Design, Tolerances
from ...model.polarity import Polarity
from ..scan import Scan
from .judging import (
    judge_dimple,
    judge_lighting,
    match_lattice,
    number,
    overall_reasons,
    pair_table,
)
from .measure import (
    choose_polarity,
    correct_off_apex,
    find_candidates,
    land_mask,
    level,
    measure_dimples,
)
from .params import FIT, FitModel
from .report import write_report
from .result import CheckResult, DimpleResult, LevelledProfile

__all__ = ["FIT", "CheckResult", "DimpleResult", "FitModel", "check_scan", "write_report"]


def _tip_radius(
    scan: Scan, tip_radius_um: float | None, radius_mm: float
) -> tuple[float | None, str]:
    """(stylus tip radius in um or None, where it came from: option, file or none)."""
    src = "option" if tip_radius_um is not None else ("file" if scan.tip_radius_um else "none")
    tip_um = tip_radius_um if tip_radius_um is not None else scan.tip_radius_um
    if tip_um is not None and not (math.isfinite(tip_um) and 0 <= tip_um * 1e-3 < radius_mm):
        raise OptionError(f"tip-radius-um={tip_um:g} must be >= 0 and below the sphere radius")
    return tip_um, src


def check_scan(
    scan: Scan,
    design: Design,
    *,
    polarity: str = "auto",
    tip_radius_um: float | None = None,
    tolerances: Tolerances | None = None,
) -> CheckResult:
    """Level, find, fit and judge every dimple a line scan crosses.

    Parameters
    ----------
    scan : the measured profile (:func:`substrate.metrology.scan.read_scan`)
    design : the design the part was built from
    polarity : "master", "substrate" or "auto" (from the profile; the design's on a tie)
    tip_radius_um : stylus tip radius; default the file's, if it gives one
    tolerances : default the design's
    """
    tol = tolerances or design.tolerances
    x = np.asarray(scan.x_mm, float)
    z_mm = np.asarray(scan.z_um, float) * 1e-3
    tip_um, tip_src = _tip_radius(scan, tip_radius_um, design.cap.radius_mm)
    r_tip = (tip_um or 0.0) * 1e-3
    pol, pol_src, reasons = choose_polarity(x, z_mm, design, polarity)
    sign = Polarity(pol).sign
    zd = -sign * z_mm  # features point down, land on top
    step = float(np.median(np.diff(x)))
    notes: list[str] = []
    # 1. rough level and candidates
    env, h_env, cands = find_candidates(x, zd, design)
    # 2. land line, from everything outside the candidates
    land = land_mask(x, h_env, cands, design, r_tip, step)
    leveling, m, b = level(x, zd, land, env, sign, notes)
    zl = zd - (m * x + b)  # levelled, down frame (mm)
    # 3. dimples: circle fits, then the offset of the scan line from the apexes
    dimples, skipped = measure_dimples(x, zl, cands, design, r_tip, sign, step)
    correct_off_apex(dimples, design.cap.rim_radius_mm)
    # 4. verdicts: each dimple, the pitch and missing dimples, the lighting error
    for d in dimples:
        judge_dimple(d, design, tol)
    pitch, pairs = match_lattice(dimples, design, tol, notes)
    number(dimples)
    pitch["pairs"] = pair_table(pairs)
    judge_lighting(dimples, design, tol)
    reasons += overall_reasons(dimples, skipped)
    return CheckResult(
        verdict="fail" if reasons else "pass",
        dimples=dimples,
        pitch=pitch,
        leveling=leveling,
        scan={
            "format": scan.format,
            "points": scan.points,
            "tip_radius_um": tip_um,
            "tip_radius_source": tip_src,
            "length_mm": scan.length_mm,
            "step_mm": step,
            "source": scan.source,
            "notes": list(scan.notes),
        },
        polarity=pol,
        polarity_source=pol_src,
        tolerances=tol,
        design=design,
        reasons=reasons,
        notes=notes,
        skipped=skipped,
        _profile=LevelledProfile(
            x=x, z_level_um=-sign * zl * 1e3, land=land, sign=sign, r_tip_mm=r_tip
        ),
    )
