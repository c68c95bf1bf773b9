"""Reference cross-sections of a built design, as a profilometer would record them.

A reference is the analytic surface (:func:`substrate.model.surface.surface_height`) sampled
along a straight line in plan, with heights relative to the land (the plate top)::

      master:     __/~~\\__/~~\\__       z >= 0: caps stand on the land
      substrate:  ~~\\__/~~\\__/~~       z <= 0: dimples are cut into it
                  |<- x_mm along the line, from its start ->|

Lines run along one of the three lattice directions through dimple centres
(``row_x``: along the rows, which is x for ``lattice_angle_deg = 0``; ``row_60`` and
``row_120``: turned 60 and 120 deg from the rows), between two fiducials of a build
manifest, or between any two points of the plate. A stylus of tip radius r does not
record the surface but its dilation by a ball of radius r (:func:`tip_dilate`); the
reference CSV carries that trace as a third column when a tip radius is given.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DesignError, OptionError
from ..io import atomic_write_text
from ..model.constants import TOL
from ..model.design import Design
from ..model.polarity import Polarity
from ..model.surface import surface_height

__all__ = [
    "DEFAULT_STEP_MM",
    "LATTICE_LINES",
    "ProfileLine",
    "ReferenceProfile",
    "fiducial_line",
    "lattice_line",
    "load_fiducials",
    "point_line",
    "reference_profile",
    "tip_dilate",
    "write_reference_csv",
]

#: default sampling step of a reference (1 um: > 400 samples across the smallest preset cap)
DEFAULT_STEP_MM = 1e-3
#: finest step accepted (10 nm); finer grids only bloat the file
MIN_STEP_MM = 1e-5
#: a coarser step no longer resolves a cap's curvature (mm)
MAX_STEP_MM = 0.1
#: the largest stylus tip a profilometer carries (mm)
MAX_TIP_MM = 0.5
#: lattice direction names -> index k of the direction ``lattice_angle + 60 k``
LATTICE_LINES = {"row_x": 0, "row_60": 1, "row_120": 2}
#: lines the build writes a reference for (manifest roles ``profile_reference_<name>``)
BUILD_LINES = ("row_x", "row_60")


@dataclass(frozen=True)
class ProfileLine:
    """A straight scan line in plan, part coordinates (mm)."""

    name: str
    start_mm: tuple[float, float]
    end_mm: tuple[float, float]
    description: str = ""

    @property
    def length_mm(self) -> float:
        return math.dist(self.start_mm, self.end_mm)

    @property
    def direction(self) -> np.ndarray:
        d = np.subtract(self.end_mm, self.start_mm)
        return d / np.hypot(*d)

    def points(self, s_mm: np.ndarray) -> np.ndarray:
        """(N, 2) plan positions at distances ``s_mm`` from the start."""
        return np.asarray(self.start_mm) + np.asarray(s_mm, float)[:, None] * self.direction

    def offset(self, d_mm: float) -> ProfileLine:
        """The parallel line ``d_mm`` to the left of this one (same length)."""
        u = self.direction
        n = np.array([-u[1], u[0]]) * d_mm
        return ProfileLine(
            f"{self.name}+{d_mm:g}mm",
            tuple(np.add(self.start_mm, n)),
            tuple(np.add(self.end_mm, n)),
            f"{self.description}, offset {d_mm * 1e3:.1f} um",
        )


def _clip_to_plate(design: Design, p: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Endpoints of the infinite line p + t u inside the plate rectangle (Liang-Barsky)."""
    w, h = design.size_mm  # type: ignore[misc]
    lo, hi = -math.inf, math.inf
    for pi, ui, top in ((p[0], u[0], w), (p[1], u[1], h)):
        if abs(ui) < 1e-12:
            continue
        t0, t1 = sorted(((0 - pi) / ui, (top - pi) / ui))
        lo, hi = max(lo, t0), min(hi, t1)
    return p + lo * u, p + hi * u


def _central_dimple(design: Design) -> int:
    c = design.lattice.centers
    return int(np.argmin(np.hypot(*(c - c.mean(axis=0)).T)))


def _fullest_line(design: Design, u: np.ndarray) -> int:
    """On a clipped field: the dimple nearest the field's middle among the lattice lines of
    direction ``u`` through the most dimples (a row that exists and is as long as any)."""
    c = design.lattice.centers
    n = np.array([-u[1], u[0]])
    key = np.round((c @ n) / (design.pitch_mm * math.sqrt(3) / 2)).astype(np.int64)
    vals, counts = np.unique(key, return_counts=True)
    best = vals[counts == counts.max()]
    mid = c.mean(axis=0)
    on = np.nonzero(np.isin(key, best))[0]
    return int(on[np.argmin(np.hypot(*(c[on] - mid).T))])


def _clip_to_outline(design: Design, p: np.ndarray, u: np.ndarray, a: np.ndarray,
                     b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stretch of the chord a-b (through p, along u) that lies on the plate and holds p:
    cut where it crosses the plate outline (a polyline within 1 um)."""
    poly = design.plate_outline.polyline(1e-3)
    q0, q1 = poly, np.roll(poly, -1, axis=0)
    d = q1 - q0
    den = u[0] * d[:, 1] - u[1] * d[:, 0]
    ok = np.abs(den) > 1e-15
    w = q0[ok] - p
    t = (w[:, 0] * d[ok, 1] - w[:, 1] * d[ok, 0]) / den[ok]  # along the line from p
    s = (w[:, 0] * u[1] - w[:, 1] * u[0]) / den[ok]  # along the edge
    t = t[(s >= 0) & (s <= 1)]
    lo = max([x for x in t if x < 0], default=float((a - p) @ u))
    hi = min([x for x in t if x > 0], default=float((b - p) @ u))
    return p + lo * u, p + hi * u


def lattice_line(design: Design, name: str = "row_x", *, through: int | None = None) -> ProfileLine:
    """The line along a lattice direction through a dimple centre, edge to edge of the plate.

    Parameters
    ----------
    design : Design
    name : {"row_x", "row_60", "row_120"}
        Lattice direction: along the rows, or turned 60 or 120 deg from them.
    through : int, optional
        Index of the dimple (``design.lattice.centers``) the line passes through; default
        the dimple nearest the middle of the field (on a clipped field: of the lines in
        this direction through the most dimples). The line ends at the plate outline.

    Examples
    --------
    >>> from substrate import preset
    >>> d = preset("1.0mm")
    >>> line = lattice_line(d, "row_x")
    >>> line.start_mm[0], line.end_mm[0], round(line.length_mm, 3)
    (0.0, 50.0, 50.0)
    """
    if name not in LATTICE_LINES:
        raise OptionError(f"line={name!r} must be one of {', '.join(LATTICE_LINES)}")
    n = len(design.lattice)
    if n == 0:
        raise DesignError(f"design {design.name!r} has no dimples to draw a line through")
    k = LATTICE_LINES[name]
    ang = design.lattice_angle_deg + 60.0 * k
    u = np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang))])
    if through is None:
        i = _fullest_line(design, u) if design.clipped else _central_dimple(design)
    else:
        i = int(through)
    if not 0 <= i < n:
        raise OptionError(f"through={through!r} must be a dimple index in 0..{n - 1}")
    c = design.lattice.centers[i]
    a, b = _clip_to_plate(design, c, u)
    if not design.plate_outline.is_axis_rectangle:
        a, b = _clip_to_outline(design, c, u, a, b)
    return ProfileLine(
        name,
        (float(a[0]), float(a[1])),
        (float(b[0]), float(b[1])),
        f"lattice direction {ang:g} deg through dimple {i} at ({c[0]:.4f}, {c[1]:.4f}) mm",
    )


def _inside_plate(design: Design, p: tuple[float, float]) -> bool:
    w, h = design.size_mm  # type: ignore[misc]
    e = TOL.length_mm
    if not design.plate_outline.is_axis_rectangle:  # off a round plate is not land
        return bool(design.plate_outline.signed_distance([p])[0] <= e)
    return -e <= p[0] <= w + e and -e <= p[1] <= h + e


def point_line(
    design: Design,
    start_mm: tuple[float, float],
    end_mm: tuple[float, float],
    *,
    name: str = "points",
) -> ProfileLine:
    """The line between two plan points of the plate (mm, part coordinates)."""
    start = (float(start_mm[0]), float(start_mm[1]))
    end = (float(end_mm[0]), float(end_mm[1]))
    for label, p in (("start", start), ("end", end)):
        if not _inside_plate(design, p):
            w, h = design.size_mm  # type: ignore[misc]
            what = (f"{w:g} x {h:g} mm plate" if design.plate_outline.is_axis_rectangle
                    else f"{design.plate_outline.shape} plate (inside its outline)")
            raise OptionError(f"line {label}=({p[0]:g}, {p[1]:g}) mm must lie on the {what}")
    if math.dist(start, end) <= TOL.length_mm:
        raise OptionError(f"line from {start} to {end} has zero length")
    return ProfileLine(
        name, start, end, f"from ({start[0]:g}, {start[1]:g}) to ({end[0]:g}, {end[1]:g}) mm"
    )


def load_fiducials(source: str | Path | dict[str, Any]) -> dict[str, tuple[float, float]]:
    """Fiducial positions ``{id: (x_mm, y_mm)}`` from a build manifest (path or dict).

    The manifest's ``fiducials`` key is a list of ``{id, kind, x_mm, y_mm, size_mm}``.
    """
    if isinstance(source, dict):
        data, where = source, "manifest"
    else:
        where = str(source)
        try:
            data = json.loads(Path(source).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise DesignError(f"{where}: cannot read the build manifest ({e})") from None
    fids = data.get("fiducials") if isinstance(data, dict) else None
    if not isinstance(fids, list) or not fids:
        raise DesignError(
            f"{where}: no 'fiducials' list; lines between fiducials need the manifest of a "
            "build that placed them"
        )
    out: dict[str, tuple[float, float]] = {}
    for f in fids:
        try:
            out[str(f["id"])] = (float(f["x_mm"]), float(f["y_mm"]))
        except (KeyError, TypeError, ValueError):
            raise DesignError(
                f"{where}: fiducial entry {f!r} must have id, x_mm and y_mm"
            ) from None
    return out


def fiducial_line(
    design: Design, fiducials: str | Path | dict[str, Any], id_a: str, id_b: str
) -> ProfileLine:
    """The line from fiducial ``id_a`` to fiducial ``id_b`` of a build manifest.

    The fiducial marks themselves are not part of the analytic surface model, so the
    profile shows the land and the dimples the line crosses between them.
    """
    pos = load_fiducials(fiducials)
    for i in (id_a, id_b):
        if i not in pos:
            raise OptionError(f"fiducial id={i!r} must be one of {', '.join(sorted(pos))}")
    line = point_line(design, pos[id_a], pos[id_b], name=f"fiducials_{id_a}_{id_b}")
    return ProfileLine(
        line.name, line.start_mm, line.end_mm, f"from fiducial {id_a} to fiducial {id_b}"
    )


def tip_dilate(x_mm: np.ndarray, z_um: np.ndarray, tip_radius_um: float) -> np.ndarray:
    """The trace a stylus of tip radius r records over the profile ``z(x)`` (um).

    The tip apex height at x is ``max_u z(u) - r + sqrt(r^2 - (u - x)^2)`` over
    ``|u - x| <= r``: the surface dilated by the ball. On a concave arc of radius R the
    trace is an arc of radius R - r with the same bottom, on a convex one R + r; sharp
    concave corners are bridged and convex edges rounded. Needs a uniform grid.

    Examples
    --------
    >>> x = np.linspace(-0.01, 0.01, 201)          # a 1 um deep V groove, 0.1 um step
    >>> z = -np.clip(1 - np.abs(x) * 200, 0, None)
    >>> float(tip_dilate(x, z, 5.0).min()) > -1.0    # the tip cannot reach the bottom
    True
    """
    x = np.asarray(x_mm, float)
    z = np.asarray(z_um, float)
    r_mm = float(tip_radius_um) * 1e-3
    if not (math.isfinite(r_mm) and 0 <= r_mm <= MAX_TIP_MM):
        raise OptionError(f"tip_radius_um={tip_radius_um!r} must be in 0 .. "
                          f"{MAX_TIP_MM * 1e3:g} um (a stylus tip)")
    if r_mm == 0 or len(x) < 2:
        return z.copy()
    dx = np.diff(x)
    step = float(np.median(dx))
    if step <= 0 or np.max(np.abs(dx - step)) > 1e-3 * step:
        raise OptionError("tip dilation needs a uniformly sampled, increasing profile")
    k_max = int(math.floor(r_mm / step))
    out = z.copy()
    n = len(z)
    for k in range(1, min(k_max, n - 1) + 1):
        d = k * step
        drop_um = (r_mm - math.sqrt(r_mm * r_mm - d * d)) * 1e3
        np.maximum(out[k:], z[:-k] - drop_um, out=out[k:])
        np.maximum(out[:-k], z[k:] - drop_um, out=out[:-k])
    return out


@dataclass
class ReferenceProfile:
    """One sampled reference cross-section (x along the line in mm, heights in um)."""

    design: Design
    line: ProfileLine
    polarity: Polarity
    step_mm: float
    x_mm: np.ndarray
    z_um: np.ndarray
    tip_radius_um: float | None = None
    z_tip_um: np.ndarray | None = None
    #: dimples the line crosses: (x_mm along the line, offset_mm of the centre from the line)
    crossings: list[tuple[float, float]] = field(default_factory=list)

    def header_lines(self) -> list[str]:
        d, cap, ln = self.design, self.design.cap, self.line
        side = ("caps stand on the land" if self.polarity == Polarity.MASTER
                else "dimples cut into the land")
        out = [
            "substrate reference cross-section "
            "(heights relative to the land, from the analytic surface)",
            f"design: {d.name} (sphere radius {cap.radius_mm:.6f} mm, "
            f"sag {cap.sag_mm * 1e3:.3f} um, "
            f"rim diameter {d.dimple_diameter_mm:g} mm, pitch {d.pitch_mm:g} mm)",
            f"line: {ln.name}: {ln.description}; from ({ln.start_mm[0]:.6f}, {ln.start_mm[1]:.6f}) "
            f"to ({ln.end_mm[0]:.6f}, {ln.end_mm[1]:.6f}) mm, length {ln.length_mm:.6f} mm",
            f"polarity: {self.polarity} ({side}; z = 0 on the land)",
            f"step_mm: {self.step_mm:g}; points: {len(self.x_mm)}",
        ]
        if self.tip_radius_um is not None:
            out.append(
                f"tip_radius_um: {self.tip_radius_um:g} "
                "(z_tip_um: the trace of a stylus of that radius)"
            )
        cr = ",".join(f"{s:.6f}@{e:.6f}" for s, e in self.crossings)
        out.append(f"crossings ({len(self.crossings)} dimples, x_mm@offset_mm of centre): {cr}")
        return out

    def to_csv_text(self) -> str:
        lines = [f"# {h}" for h in self.header_lines()]
        if self.z_tip_um is None:
            lines.append("x_mm,z_um")
            lines += [f"{x:.6f},{z:.5f}" for x, z in zip(self.x_mm, self.z_um, strict=True)]
        else:
            lines.append("x_mm,z_um,z_tip_um")
            lines += [
                f"{x:.6f},{z:.5f},{t:.5f}"
                for x, z, t in zip(self.x_mm, self.z_um, self.z_tip_um, strict=True)
            ]
        return "\n".join(lines) + "\n"


def _crossings(design: Design, line: ProfileLine) -> list[tuple[float, float]]:
    c = design.lattice.centers
    if not len(c):
        return []
    u = line.direction
    rel = c - np.asarray(line.start_mm)
    s = rel @ u
    e = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
    ok = (e < design.cap.rim_radius_mm) & (s >= 0) & (s <= line.length_mm)
    order = np.argsort(s[ok])
    return [(float(a), float(b)) for a, b in zip(s[ok][order], e[ok][order], strict=True)]


def reference_profile(
    design: Design,
    line: ProfileLine,
    *,
    polarity: Polarity | None = None,
    step_mm: float = DEFAULT_STEP_MM,
    tip_radius_um: float | None = None,
) -> ReferenceProfile:
    """Sample the design's surface along ``line`` every ``step_mm`` (heights in um, land = 0)."""
    pol = Polarity.parse(polarity or design.polarity)
    if not (math.isfinite(step_mm) and MIN_STEP_MM <= step_mm <= MAX_STEP_MM):
        raise OptionError(f"step={step_mm * 1e3:g} um must be in {MIN_STEP_MM * 1e3:g} .. "
                          f"{MAX_STEP_MM * 1e3:g} um")
    n = int(math.floor(line.length_mm / step_mm + 1e-9)) + 1
    s = np.arange(n) * step_mm
    p = line.points(s)
    z_um = (surface_height(design, p[:, 0], p[:, 1], pol) - design.base_thickness_mm) * 1e3
    z_tip = tip_dilate(s, z_um, tip_radius_um) if tip_radius_um else None
    return ReferenceProfile(
        design=design,
        line=line,
        polarity=pol,
        step_mm=step_mm,
        x_mm=s,
        z_um=z_um,
        tip_radius_um=tip_radius_um if tip_radius_um else None,
        z_tip_um=z_tip,
        crossings=_crossings(design, line),
    )


def write_reference_csv(path: str | Path, profile: ReferenceProfile) -> Path:
    """Write the reference as CSV (``x_mm,z_um[,z_tip_um]`` under ``#`` header lines)."""
    return atomic_write_text(path, profile.to_csv_text())
