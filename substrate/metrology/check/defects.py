"""Local defects as verdicts: a contiguous run (a line) or patch (a map) of points departing
from the reference (a cap's sphere, the land's own reference) by more than the tolerance
fails what it sits on, and is named with where it is, its height or depth and its size.

Single-point instrument spikes (runs of at most :data:`SPIKE_RUN` points, patches of at most
:data:`SPIKE_PX` pixels) may be dropped, but only within the bound :data:`SPIKE_MAX_FRAC` of
the points judged (never fewer than :data:`SPIKE_MIN_POINTS`); beyond it the surface is not
decided. Arrays only (mm); the residuals are in the part's own orientation (a bump positive,
a pit negative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .decision import Verdict

__all__ = ["SPIKE_MAX_FRAC", "SPIKE_MIN_POINTS", "SPIKE_PX", "SPIKE_RUN", "Defect", "Spikes",
           "dedupe", "find_patches", "find_runs", "spike_note"]

#: a spike: a run of at most this many points of a line ...
SPIKE_RUN = 2
#: ... or a patch of at most this many pixels of a map
SPIKE_PX = 4
#: spikes dropped beyond this fraction of the points judged leave the surface undecided ...
SPIKE_MAX_FRAC = 0.005
#: ... but this many points may always be dropped: two spikes in a short stretch of land
#: (369 points of a lead-in) are 0.54 % of it, yet say nothing of the surface
SPIKE_MIN_POINTS = 2
#: points of a run averaged for its height (their noise averages)
_TOP = 3


@dataclass
class Spikes:
    """What was dropped as instrument spikes: points, fraction of those judged, the longest
    run (pixels of the largest patch)."""

    dropped: int = 0
    judged: int = 0
    longest: int = 0

    @property
    def fraction(self) -> float:
        return self.dropped / self.judged if self.judged else 0.0

    @property
    def bound_points(self) -> int:
        """How many points may be dropped of those judged."""
        return max(int(SPIKE_MAX_FRAC * self.judged), SPIKE_MIN_POINTS)

    @property
    def over_bound(self) -> bool:
        return self.dropped > self.bound_points

    def add(self, other: Spikes) -> None:
        self.dropped += other.dropped
        self.judged += other.judged
        self.longest = max(self.longest, other.longest)

    def to_json(self) -> dict[str, float]:
        return {"dropped": self.dropped, "judged": self.judged,
                "fraction": round(self.fraction, 6), "longest": self.longest,
                "bound_fraction": SPIKE_MAX_FRAC, "bound_points": self.bound_points,
                "bound_run": SPIKE_RUN,
                "bound_patch_px": SPIKE_PX}


@dataclass
class Defect:
    """A run or patch departing from its reference: signed height (um, part orientation),
    its expanded uncertainty, size (mm: width, and length when elongated), where (mm),
    on what ("cap" or "land"), and the verdict against ``limit_um``."""

    height_um: float
    U_um: float
    width_mm: float
    length_mm: float
    x_mm: float
    y_mm: float | None
    points: int
    verdict: Verdict
    limit_um: float
    on: str = "cap"
    from_centre_mm: float | None = None

    @property
    def kind(self) -> str:
        if self.height_um > 0:
            return "bump"
        return "scratch" if self.length_mm > 3 * self.width_mm else "pit"

    def text(self) -> str:
        size = (f"{_mm(self.width_mm)} x {_mm(self.length_mm)}" if self.length_mm >
                2 * self.width_mm else f"{_mm(self.width_mm)} wide")
        if self.on == "cap":
            where = f"{self.from_centre_mm:.2f} mm from the apex"
        elif self.y_mm is None:
            where = f"on the land at x={self.x_mm:.3f} mm"
        else:
            where = f"on the land at ({self.x_mm:.3f}, {self.y_mm:.3f}) mm"
        word = "out of tolerance" if self.verdict == "fail" else "not proven in tolerance"
        lim = "form" if self.on == "cap" else "land flatness"
        return (f"{self.kind} {self.height_um:+.1f} um, {size}, {where} (+- "
                f"{self.U_um:.2f} um against the {lim} limit {self.limit_um:g} um): {word}")

    def to_json(self) -> dict[str, object]:
        return {"kind": self.kind, "on": self.on, "height_um": round(self.height_um, 4),
                "U_um": round(self.U_um, 4), "width_mm": round(self.width_mm, 5),
                "length_mm": round(self.length_mm, 5), "x_mm": round(self.x_mm, 5),
                "y_mm": None if self.y_mm is None else round(self.y_mm, 5),
                "from_centre_mm": (None if self.from_centre_mm is None
                                   else round(self.from_centre_mm, 5)),
                "points": self.points, "verdict": self.verdict, "limit_um": self.limit_um}


def _mm(v: float) -> str:
    """A size as the text gives it: mm to 0.01 mm, um below that."""
    return f"{v:.2f} mm" if v >= 0.01 else f"{v * 1e3:.0f} um"


def _height(vals: np.ndarray, noise_um: float, limit_um: float) -> tuple[float, float, str]:
    """(height, U, verdict) of a run from its most departing points; verdict "" when the
    run is proven within the limit."""
    k = min(_TOP, len(vals))
    top = vals[np.argsort(-np.abs(vals))[:k]]
    h = float(np.mean(top))
    U = 2 * noise_um / math.sqrt(k)
    if abs(h) - U > limit_um:
        return h, U, "fail"
    if abs(h) + U > limit_um:
        return h, U, "inconclusive"
    return h, U, ""


def _threshold(noise_um: float, limit_um: float) -> float:
    return max(0.5 * limit_um, 4 * noise_um)


def find_runs(x: np.ndarray, r_um: np.ndarray, noise_um: float, limit_um: float,
              ) -> tuple[list[Defect], np.ndarray, Spikes]:
    """Runs of a line's residuals (um) beyond the limit: (defects, mask of the points that
    are spikes or defects, the spikes dropped)."""
    from .fitting import runs

    thr = _threshold(noise_um, limit_um)
    fin = np.isfinite(r_um)
    out: list[Defect] = []
    drop = np.zeros(len(r_um), bool)
    sp = Spikes(judged=int(fin.sum()))
    for sgn in (1.0, -1.0):
        for i0, i1 in runs(fin & (sgn * np.nan_to_num(r_um) > thr)):
            n = i1 - i0 + 1
            if n <= SPIKE_RUN:
                drop[i0 : i1 + 1] = True
                sp.dropped += n
                sp.longest = max(sp.longest, n)
                continue
            h, U, verdict = _height(r_um[i0 : i1 + 1], noise_um, limit_um)
            if not verdict:
                continue
            drop[i0 : i1 + 1] = True
            lo = x[i0 - 1] if i0 > 0 else x[i0]
            hi = x[i1 + 1] if i1 + 1 < len(x) else x[i1]
            w = float(hi - lo) - float(np.median(np.diff(x))) if len(x) > 1 else 0.0
            xm = float(x[i0 + int(np.argmax(np.abs(r_um[i0 : i1 + 1])))])
            out.append(Defect(h, U, max(w, 0.0), 0.0, xm, None, n, verdict, limit_um))
    return out, drop, sp


def find_patches(r_um: np.ndarray, xa: np.ndarray, ya: np.ndarray, noise_um: float,
                 limit_um: float, border: np.ndarray | None = None,
                 ) -> tuple[list[Defect], np.ndarray, Spikes]:
    """Patches of a map's residuals (um; NaN: not judged) on the grid x ``xa`` (rows) by
    y ``ya`` (columns) beyond the limit: (defects, mask of spike and defect pixels, the
    spikes dropped). Size: the patch's principal extents (sqrt(12) sigma). A patch touching
    ``border`` (the map's edge) is cut by it, like a partial dimple: left out, not judged."""
    from scipy import ndimage

    thr = _threshold(noise_um, limit_um)
    fin = np.isfinite(r_um)
    drop = np.zeros(r_um.shape, bool)
    sp = Spikes(judged=int(fin.sum()))
    out: list[Defect] = []
    for sgn in (1.0, -1.0):
        with np.errstate(invalid="ignore"):  # NaN (not judged) compares False
            over = r_um > thr if sgn > 0 else r_um < -thr
        if not over.any():
            continue
        lab, n = ndimage.label(over, structure=np.ones((3, 3), bool))
        if n == 0:
            continue
        for k, sl in enumerate(ndimage.find_objects(lab), start=1):
            ii, jj = np.nonzero(lab[sl] == k)
            ii, jj = ii + sl[0].start, jj + sl[1].start
            if len(ii) <= SPIKE_PX:
                drop[ii, jj] = True
                sp.dropped += len(ii)
                sp.longest = max(sp.longest, len(ii))
                continue
            h, U, verdict = _height(r_um[ii, jj], noise_um, limit_um)
            if not verdict:
                continue
            drop[ii, jj] = True
            if border is not None and border[ii, jj].any():
                continue
            px, py = xa[ii], ya[jj]
            ev = np.linalg.eigvalsh(np.cov(np.vstack([px, py])) if len(ii) > 2
                                    else np.zeros((2, 2)))
            cell = math.sqrt(abs((xa[1] - xa[0]) * (ya[1] - ya[0]))) if len(xa) > 1 else 0.0
            w, L = (math.sqrt(12 * max(e, 0.0)) + cell for e in ev)
            m = int(np.argmax(np.abs(r_um[ii, jj])))
            out.append(Defect(h, U, w, L, float(px[m]), float(py[m]), len(ii), verdict,
                              limit_um))
    return _merged(out), drop, sp


def _merged(found: list[Defect]) -> list[Defect]:
    """Pieces of one defect (a bump's top and its foot, parted by unmeasured steep flanks)
    as one: same sign, within the larger piece's extent; the higher peak, the wider size."""
    out: list[Defect] = []
    for f in sorted(found, key=lambda f: -abs(f.height_um)):
        for g in out:
            if (f.height_um > 0) == (g.height_um > 0) and math.hypot(
                    f.x_mm - g.x_mm, (f.y_mm or 0) - (g.y_mm or 0)) <= 0.5 * max(
                    f.length_mm, g.length_mm):
                g.width_mm, g.length_mm = max(g.width_mm, f.width_mm), max(g.length_mm,
                                                                          f.length_mm)
                g.points += f.points
                break
        else:
            out.append(f)
    return out


def spike_note(d: Any, sp: Spikes, what: str = "its points") -> None:
    """Say on ``d`` (notes, reasons) what was dropped as spikes; beyond the bound the
    surface is not decided."""
    if not sp.dropped:
        return
    text = (f"{sp.dropped} single-point spikes ({sp.fraction:.2%} of {what}, the largest "
            f"{sp.longest} points) dropped (bound: {SPIKE_MAX_FRAC:.1%} or "
            f"{SPIKE_MIN_POINTS} points, runs of at most {SPIKE_RUN} points, patches of at "
            f"most {SPIKE_PX} pixels)")
    if sp.over_bound:
        d.reasons.append(text.replace(") dropped (bound", ") beyond the bound (")
                         + ": not decided")
    else:
        d.notes.append(text)


def dedupe(found: list[Defect]) -> list[Defect]:
    """One of each defect seen from several dimples' land (the largest patch of it)."""
    out: list[Defect] = []
    for f in sorted(found, key=lambda f: -f.points):
        if not any(math.hypot(f.x_mm - g.x_mm, (f.y_mm or 0.0) - (g.y_mm or 0.0))
                   < max(g.length_mm, g.width_mm, 1e-3) for g in out):
            out.append(f)
    return out
