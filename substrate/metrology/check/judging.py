"""The design's tolerances applied: per dimple (radius, sag, form, lighting), between
neighbours (pitch, missing dimples), and the reasons for the scan's verdict."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...model.design import Design, Tolerances
from ...optics import sensitivity
from .params import FIT
from .result import DimpleResult, round7

__all__ = [
    "judge_dimple",
    "judge_lighting",
    "match_lattice",
    "number",
    "overall_reasons",
    "pair_table",
]

#: lattice lines through centres: (m, n) primitive vectors, spacing p * sqrt(m^2 + mn + n^2)
_LATTICE_VECTORS = ((1, 0, "row"), (1, 1, "30 deg to the rows"), (2, 1, "19.1 deg to the rows"))

#: a neighbour pair on the lattice line: (dimple, next dimple, gap mm, deviation um, in tolerance)
Pair = tuple[DimpleResult, DimpleResult, float, float, bool]


def judge_dimple(d: DimpleResult, design: Design, tol: Tolerances) -> None:
    """Radius, sag and form residual against the design and its tolerances."""
    if d.radius_mm is None or d.sag_um is None:
        return
    cap = design.cap
    d.radius_dev_pct = (d.radius_mm / cap.radius_mm - 1) * 100
    d.sag_dev_um = d.sag_um - cap.sag_mm * 1e3
    if abs(d.radius_dev_pct) > tol.radius_pct:
        d.fail(
            f"radius {d.radius_mm:.4f} mm is {d.radius_dev_pct:+.2f} % from the design's "
            f"{cap.radius_mm:.4f} mm (tolerance +/-{tol.radius_pct:g} %)"
        )
    if abs(d.sag_dev_um) > tol.sag_um:
        d.fail(
            f"sag {d.sag_um:.2f} um is {d.sag_dev_um:+.2f} um from the design's "
            f"{cap.sag_mm * 1e3:.2f} um (tolerance +/-{tol.sag_um:g} um)"
        )
    if d.form_rms_um is not None and d.form_rms_um > tol.form_rms_um:
        d.fail(f"form residual {d.form_rms_um:.3f} um RMS exceeds {tol.form_rms_um:g} um")


def _lattice_line(gap_mm: float, pitch_mm: float) -> tuple[float, str] | None:
    """(spacing, name) of the lattice line whose spacing the median neighbour gap fits."""
    for m, n, label in _LATTICE_VECTORS:
        L = pitch_mm * math.sqrt(m * m + m * n + n * n)
        k = max(1, round(gap_mm / L))
        if abs(gap_mm / k - L) <= FIT.lattice_match_frac * L:
            return L, label
    return None


def match_lattice(
    dimples: list[DimpleResult], design: Design, tol: Tolerances, notes: list[str]
) -> tuple[dict[str, Any], list[Pair]]:
    """Match centres to a lattice line: pitch between neighbours, missing dimples (added to
    ``dimples``). Returns the pitch summary (its "pairs" filled by :func:`pair_table`) and
    the neighbour pairs."""
    p = design.pitch_mm
    out: dict[str, Any] = {"design_pitch_mm": p, "checked": False, "pairs": []}
    pairs: list[Pair] = []
    placed = sorted((d for d in dimples if d.radius_mm is not None), key=lambda d: d.x_mm)
    if len(placed) < 2:
        out["note"] = "fewer than two fitted dimples: no pitch to measure"
        return out, pairs
    xs = np.array([d.x_mm for d in placed])
    gaps = np.diff(xs)
    med = float(np.median(gaps))
    match = _lattice_line(med, p)
    if match is None:
        out["note"] = (
            f"neighbour spacing {med:.4f} mm is not that of a lattice line through "
            "centres: the scan is not along a row; pitch not checked"
        )
        notes.append(out["note"])
        return out, pairs
    L, label = match
    n = np.concatenate([[0], np.cumsum(np.maximum(1, np.rint(gaps / L)).astype(int))])
    s0 = float(np.mean(xs - n * L))
    out.update(checked=True, spacing_mm=L, line=label)
    for d, ni in zip(placed, n, strict=True):
        d.lattice_n = int(ni)
        d.lattice_error_um = (d.x_mm - (s0 + ni * L)) * 1e3
    for i in range(len(placed) - 1):
        a, b = placed[i], placed[i + 1]
        if n[i + 1] - n[i] != 1:
            continue
        g = b.x_mm - a.x_mm
        dev = (g - L) * 1e3
        ok = abs(dev) <= tol.pitch_um
        pairs.append((a, b, g, dev, ok))
        if not ok:
            for d, other in ((a, b), (b, a)):
                d.fail(
                    f"pitch to the dimple at x={other.x_mm:.4f} mm is {g:.5f} mm, "
                    f"{dev:+.2f} um from {L:.5f} mm (tolerance +/-{tol.pitch_um:g} um)"
                )
    _add_missing(dimples, s0, L, int(n[0]), int(n[-1]))
    return out, pairs


def _add_missing(dimples: list[DimpleResult], s0: float, L: float, n0: int, n1: int) -> None:
    """Lattice positions between found dimples where none stands (beyond the first and the
    last the scan may simply have left the dimple field)."""
    occupied = [dd.x_mm for dd in dimples]
    for k in range(n0 + 1, n1):
        pos = s0 + k * L
        if not any(abs(o - pos) < FIT.lattice_occupy_frac * L for o in occupied):
            d = DimpleResult(index=-1, x_mm=pos, missing=True, lattice_n=int(k))
            d.fail("no dimple found where the lattice puts one")
            dimples.append(d)


def number(dimples: list[DimpleResult]) -> None:
    """Sort the dimples along the scan and number them in that order."""
    dimples.sort(key=lambda d: d.x_mm)
    for i, d in enumerate(dimples):
        d.index = i


def pair_table(pairs: list[Pair]) -> list[dict[str, Any]]:
    """The neighbour pairs as the JSON gives them (after :func:`number`)."""
    return [
        {
            "from": a.index,
            "to": b.index,
            "pitch_mm": round7(g),
            "deviation_um": round7(dev),
            "verdict": "pass" if ok else "fail",
        }
        for a, b, g, dev, ok in pairs
    ]


def judge_lighting(dimples: list[DimpleResult], design: Design, tol: Tolerances) -> None:
    """Lighting-direction error of each measured dimple against the design's."""
    for d in dimples:
        if d.radius_mm is None or d.sag_um is None:
            continue
        s = sensitivity(design, d.radius_mm, d.sag_um * 1e-3, chord_mm=d.diameter_mm)
        d.lighting_deg = float(s["max_deg"])
        if d.lighting_deg > tol.lighting_deg:
            d.fail(
                f"lighting-direction error {d.lighting_deg:.2f} deg exceeds "
                f"{tol.lighting_deg:g} deg"
            )


def overall_reasons(dimples: list[DimpleResult], skipped: list[dict[str, Any]]) -> list[str]:
    """Why the scan fails, if it does: nothing checked, nothing fitted, dimples out of
    tolerance."""
    reasons = []
    whole = [d for d in dimples if not d.missing and d.radius_mm is not None]
    if not dimples:
        reasons.append(
            "the scan crosses no whole dimple"
            + (f" ({len(skipped)} cut by the scan ends or set aside)" if skipped else "")
        )
    elif not whole:
        reasons.append("no dimple could be fitted")
    bad = [d for d in dimples if d.verdict != "pass"]
    if bad:
        reasons.append(
            f"{len(bad)} of {len(dimples)} dimples out of tolerance: "
            + ", ".join(f"#{d.index} at x={d.x_mm:.4f} mm" for d in bad)
        )
    return reasons
