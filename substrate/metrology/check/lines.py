"""Several line scans of one part, checked together.

Each scan may say where it ran (``--line X0 Y0 X1 Y1`` in part coordinates, or the file's
stage coordinates: Dektak ``Location``, an x3p profile's origin): its first point at
(X0, Y0), running towards (X1, Y1). Two such lines crossing one dimple at an angle fix its
centre: each line measures the centre's position along itself, and the other line's
measurement gives its distance from the first. That fixes both lines' offsets there, hence
the dimple's radius and sag from each section, which are combined (inverse-variance mean);
along each line the offsets of the other dimples follow from the line being straight
(:mod:`.offsets`). A stated line in part coordinates also puts each dimple on a lattice site,
its apex tolerance then counted from where the line is stated to run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import OptionError
from ...model.design import Design
from .decision import VERDICTS, Measured, combine, worst
from .judging import settle_hint, summary_reasons
from .line import LineMeasurement, judge_line
from .result import CheckResult, DimpleResult

__all__ = ["LineGeometry", "check_lines"]

#: lines crossing at less than this angle (deg) do not fix each other's offsets
_MIN_CROSSING_DEG = 20.0


@dataclass(frozen=True)
class LineGeometry:
    """Where a scan ran: its first point and unit direction (mm); ``part``: in part
    coordinates (``--line``), else the instrument's stage frame (only crossings use it)."""

    start: tuple[float, float]
    direction: tuple[float, float]
    part: bool

    @classmethod
    def from_points(cls, x0: float, y0: float, x1: float, y1: float) -> LineGeometry:
        from ...errors import OptionError

        d = math.hypot(x1 - x0, y1 - y0)
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)):
            raise OptionError(f"line=({x0:g}, {y0:g}, {x1:g}, {y1:g}) must be finite (mm)")
        if not d > 0:
            raise OptionError(f"line=({x0:g}, {y0:g}, {x1:g}, {y1:g}) must have two "
                              "different points")
        return cls((x0, y0), ((x1 - x0) / d, (y1 - y0) / d), True)

    def point(self, s: float) -> np.ndarray:
        return np.array(self.start) + s * np.array(self.direction)

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.direction[1], self.direction[0]])


def _fitted(lm: LineMeasurement) -> list[DimpleResult]:
    return [d for d in lm.dimples if d._section is not None]


def _base_offsets(lm: LineMeasurement, g: LineGeometry, x_first: float) -> np.ndarray | None:
    """Signed offset of each fitted dimple's lattice site from a line stated in part
    coordinates (None if a site is too far from the line to be the dimple it crosses)."""
    lat = lm.design.lattice
    out = []
    for d in _fitted(lm):
        p = g.point(d._section.x0 - x_first)  # type: ignore[union-attr]
        site = lat.position(lat.nearest_site(p[None, :]))[0]
        e = float(g.normal @ (site - np.array(g.start)))
        if abs(e) > lm.design.cap.rim_radius_mm:
            return None
        out.append(e)
    return np.array(out)


def _off_design(lm: LineMeasurement, g: LineGeometry, x_first: float) -> list[DimpleResult]:
    """The fitted dimples of a line stated in part coordinates that lie at no site of the
    design (off the field, off the plate, in a keep-out): the infinite lattice has a site
    there, the design does not."""
    lat = lm.design.lattice
    out = []
    for d in _fitted(lm):
        p = g.point(d._section.x0 - x_first)  # type: ignore[union-attr]
        if lat.index_of(lat.nearest_site(p[None, :]))[0] < 0:
            out.append(d)
    return out


Fixed = list[dict[int, tuple[float, float]]]
Pair = tuple[int, int, int, int]


def _crossings(lms: list[LineMeasurement], geos: list[LineGeometry | None], u_stage: float
               ) -> tuple[Fixed, list[Pair], dict[tuple[int, int], np.ndarray]]:
    """Per scan: fitted index -> (signed offset, U) fixed by crossings; the pairs
    (scan a, index a, scan b, index b) that are one dimple; and (scan, index) -> its centre."""
    fixed: Fixed = [{} for _ in lms]
    pairs = []
    centres: dict[tuple[int, int], np.ndarray] = {}
    a_rim = lms[0].design.cap.rim_radius_mm if lms else 0.0
    for a in range(len(lms)):
        for b in range(a + 1, len(lms)):
            ga, gb = geos[a], geos[b]
            if ga is None or gb is None or ga.part != gb.part:
                continue
            sin_g = abs(ga.direction[0] * gb.direction[1] - ga.direction[1] * gb.direction[0])
            if sin_g < math.sin(math.radians(_MIN_CROSSING_DEG)):
                continue
            xa0, xb0 = lms[a].scan.x_mm[0], lms[b].scan.x_mm[0]
            for i, da in enumerate(_fitted(lms[a])):
                for j, db in enumerate(_fitted(lms[b])):
                    sa = da._section.x0 - xa0  # type: ignore[union-attr]
                    sb = db._section.x0 - xb0  # type: ignore[union-attr]
                    A = np.array([ga.direction, gb.direction])
                    rhs = np.array([sa + np.dot(ga.direction, ga.start),
                                    sb + np.dot(gb.direction, gb.start)])
                    c = np.linalg.solve(A, rhs)
                    ea = float(ga.normal @ (c - np.array(ga.start)))
                    eb = float(gb.normal @ (c - np.array(gb.start)))
                    if abs(ea) > a_rim or abs(eb) > a_rim:
                        continue
                    ux = math.hypot(da._section.u_x0, db._section.u_x0)  # type: ignore[union-attr]
                    U = 2 * math.hypot(u_stage * math.sqrt(2), ux) / sin_g
                    fixed[a][i], fixed[b][j] = (ea, U), (eb, U)
                    pairs.append((a, i, b, j))
                    centres[(a, i)] = centres[(b, j)] = c
                    da.notes.append(f"crossed by scan {b} too: its offset is fixed there")
                    db.notes.append(f"crossed by scan {a} too: its offset is fixed there")
    return fixed, pairs, centres


def _merge(ds: list[DimpleResult]) -> DimpleResult:
    """One dimple seen by several lines: each quantity combined, the verdicts anew."""
    out = ds[0]
    for other in ds[1:]:
        for name, q in other.quantities.items():
            mine = out.quantities.get(name)
            if mine is None:
                out.quantities[name] = q
            elif name in ("radius_mm", "sag_um"):
                out.quantities[name] = combine(mine, q)
            else:  # form, lighting, position along each line: the worse section counts
                out.quantities[name] = max(mine, q, key=lambda m: (_rank(m), m.value))
        out.scans += other.scans
        out.notes += other.notes
        if other.verdict == "fail" and not other.quantities:
            out.fail("; ".join(other.reasons))
    q = out.quantities
    if "radius_mm" in q:
        out.radius_mm, out.sag_um = q["radius_mm"].value, q["sag_um"].value
    out.reasons = [r for r in out.reasons if "tolerance" not in r]
    for name, m in q.items():
        if m.verdict != "pass":
            out.reasons.append(f"{name} {m.value:.5g} +- {m.U:.3g}: "
                               + ("out of tolerance" if m.verdict == "fail"
                                  else "not proven in tolerance"))
    out.verdict = "pass" if out.verdict != "fail" else "fail"
    out.judge()
    out.settle = settle_hint(out) if out.verdict == "inconclusive" else None
    return out


def _rank(m: Measured) -> int:
    return VERDICTS.index(m.verdict)


def check_lines(lms: list[LineMeasurement], geos: list[LineGeometry | None],
                design: Design) -> tuple[CheckResult, list[CheckResult]]:
    """(the part's combined result, each scan's own result)."""
    opts = lms[0].opts
    fixed, pairs, centres = _crossings(lms, geos, opts.stage_u_um * 1e-3)
    results = []
    for k, (lm, g) in enumerate(zip(lms, geos, strict=True)):
        base = None
        off: list[DimpleResult] = []
        if g is not None and g.part:
            off = _off_design(lm, g, float(lm.scan.x_mm[0]))
            if off and len(off) == len(_fitted(lm)):
                raise OptionError(
                    f"{lm.scan.source}: the line as placed (--line or the file's stage "
                    f"position, from ({g.start[0]:g}, {g.start[1]:g}) mm) crosses no dimple of "
                    f"the design: its {len(off)} dimples would lie off the dimple field; "
                    "check the line's coordinates")
            base = _base_offsets(lm, g, float(lm.scan.x_mm[0]))
            if base is None:
                lm.notes.append("the stated line does not cross the dimples the scan shows "
                                "at their lattice sites: its position is not used")
        fitted_ids = {id(d): i for i, d in enumerate(_fitted(lm))}
        r = judge_line(lm, base=base, fixed=fixed[k] or None)
        for d in off:
            d.fail("the design has no dimple here (outside the field, or in a keep-out)")
        if off:
            r.verdict = "fail"
        for d in r.dimples:
            d.scans = [k]
            if g is None:
                continue
            i = fitted_ids.get(id(d))
            p = g.point(d.x_mm - float(lm.scan.x_mm[0]))
            if (k, i) in centres:
                p = centres[(k, i)]
            elif base is not None and i is not None:
                p = p + base[i] * g.normal  # across the line: where its site is
            d.x_mm, d.y_mm = float(p[0]), float(p[1])
        results.append(r)
    groups: dict[int, list[DimpleResult]] = {}
    owner: dict[int, int] = {}
    fitted = [_fitted(lm) for lm in lms]
    for a, i, b, j in pairs:
        da, db = fitted[a][i], fitted[b][j]
        root = owner.get(id(da), owner.get(id(db), id(da)))
        owner[id(da)] = owner[id(db)] = root
        groups.setdefault(root, [])
        for d in (da, db):
            if d not in groups[root]:
                groups[root].append(d)
    merged_ids = {id(d) for g in groups.values() for d in g}
    dimples = [_merge(g) for g in groups.values()]
    for r in results:
        dimples += [d for d in r.dimples if id(d) not in merged_ids]
    for i, d in enumerate(dimples):
        d.index = i
    return _combined(results, dimples, design, lms), results


def _combined(results: list[CheckResult], dimples: list[DimpleResult], design: Design,
              lms: list[LineMeasurement]) -> CheckResult:
    verdicts = [d.verdict for d in dimples] + [r.pitch.get("verdict", "pass") for r in results]
    skipped = [s for r in results for s in r.skipped]
    reasons = summary_reasons(dimples, skipped)
    for k, r in enumerate(results):
        reasons += [f"scan {k}: {x}" for x in r.reasons if "dimples" not in x]
    whole = [d for d in dimples if not d.missing]
    verdict = worst(verdicts) if whole else "none"
    first = results[0]
    scans: list[dict[str, Any]] = [
        {**r.scan, "verdict": r.verdict, "leveling": r.leveling, "pitch": r.to_json()["pitch"],
         "polarity": r.polarity}
        for r in results
    ]
    out = CheckResult(
        verdict=verdict, dimples=dimples, pitch=first.pitch, leveling=first.leveling,
        scan={"files": [s["source"] for s in scans], "scans": scans},
        polarity=first.polarity, polarity_source=first.polarity_source,
        tolerances=first.tolerances, design=design, reasons=reasons,
        notes=[n for lm in lms for n in lm.notes], skipped=skipped,
        uncertainty=first.uncertainty, kind="lines",
    )
    return out
