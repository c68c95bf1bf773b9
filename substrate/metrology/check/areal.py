"""Areal maps checked in 3-D, dimple by dimple.

The steps::

    map (NaN: not measured) --block means--> coarse map (a pixel ~ rim radius / 20)
      -> polarity; robust plane on the coarse map (features and debris clipped)
      -> deep regions = candidate dimples; cut by the map edge: partial (listed, not judged)
      -> land = coarse blocks clear of every dimple's rim: the plane again, with its
         uncertainty; the candidates found on it
      -> fiducial marks in view (:mod:`.areal_marks`): set aside, matched to the design's,
         the map's frame and shift taken from them
      -> the plate's form (bow, warp): a polynomial through the same land blocks, reported
      -> per dimple (:mod:`.areal_dimple`): a sphere (centre x, y, height, R) fitted by
         vertical least squares to the measured points inside the rim band, with the form's
         tangent plane left in (tilt is a rotation: a sphere stays a sphere); its sag
         against its own land annulus; residual form RMS, PV, defects (:mod:`.defects`);
         measured aperture fraction
      -> the design's lattice registered to the centres (translation within half a pitch,
         rotation; the field's pitch from a scale fit), each centre's error from its site
      -> every quantity value +- U, verdicts by the rule of :mod:`.decision`

Coordinates: a map's own x, y (file offsets and pixel size) are part coordinates unless
``origin`` (the part position of the map's first point) or ``map_frame="master"`` (the
master's mirrored file frame, x -> W - x) says otherwise. Non-measured points are normal: a
70 deg cap's rim slopes of 35 deg are beyond an objective below NA 0.57; the fit uses what
was measured and its covariance grows as the measured aperture shrinks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal, get_args

import numpy as np

from ...model.design import Design, Tolerances
from ...model.polarity import POLARITIES, Polarity
from ..scan import AreaMap
from .areal_dimple import Features, fit_dimple
from .areal_fit import apply_rigid, block_means, deep_regions, fit_rigid, positions, robust_plane
from .areal_marks import agreement, use_marks
from .decision import K, measured, worst
from .defects import Spikes, dedupe, spike_note
from .fitting import on_apex_run_width
from .judging import _lighting_measure, quantity_reasons, settle_hint, summary_reasons
from .lattice import cumulative_limit_um, local_pitches
from .params import DEFAULTS, FIT, CheckOptions
from .reference import PlateForm, fit_form
from .result import CheckResult, DimpleResult, PolarityChoice, Section

__all__ = ["check_map", "MapFrame", "MAP_FRAMES"]

#: the frame a map's x runs in: the part's, or the master's mirrored one (x -> W - x)
MapFrame = Literal["part", "master"]
MAP_FRAMES: tuple[MapFrame, ...] = get_args(MapFrame)

class _Frame:
    """Map coordinates (mm) <-> part coordinates."""

    def __init__(self, m: AreaMap, design: Design, origin: Any, map_frame: MapFrame) -> None:
        if origin is not None and not all(math.isfinite(float(v)) for v in origin):
            from ...errors import OptionError

            raise OptionError(f"origin=({origin[0]:g}, {origin[1]:g}) must be finite (mm)")
        if map_frame not in MAP_FRAMES:
            from ...errors import OptionError

            raise OptionError(f"map_frame={map_frame!r} must be {' or '.join(MAP_FRAMES)}")
        self.x0, self.y0 = (float(origin[0]), float(origin[1])) if origin else (m.x0_mm, m.y0_mm)
        self.dx, self.dy = m.dx_mm, m.dy_mm
        self.mirror = map_frame == "master"
        self.W = float(design.size_mm[0]) if design.size_mm else 0.0
        self.shift = np.zeros(2)  # part = mirror(map) + shift (set by the fiducial marks)

    def x(self, i: np.ndarray | float) -> np.ndarray | float:
        return self.x0 + np.asarray(i) * self.dx

    def y(self, j: np.ndarray | float) -> np.ndarray | float:
        return self.y0 + np.asarray(j) * self.dy

    def to_part(self, xy: np.ndarray) -> np.ndarray:
        xy = np.array(xy, float)
        if self.mirror:
            xy[..., 0] = self.W - xy[..., 0]
        return xy + self.shift

    def in_part(self, img: np.ndarray) -> np.ndarray:
        """An image over the map's grid (x by y) turned so part x and y increase along its
        axes, as a figure drawn in part coordinates needs (a master's file frame runs x
        backwards)."""
        if (self.dx < 0) != self.mirror:
            img = img[::-1]
        return img[:, ::-1] if self.dy < 0 else img

    def to_map(self, xy: np.ndarray) -> np.ndarray:
        xy = np.array(xy, float) - self.shift
        if self.mirror:
            xy[..., 0] = self.W - xy[..., 0]
        return xy


def _rough_land(zc: np.ndarray, XY: np.ndarray) -> np.ndarray:
    """A first land plane from the coarse map's flat blocks: the caps' slopes are
    symmetric about their axes, so the median slope is the tilt, and the land is where the
    slope is the tilt (a cap is that flat only within 1 % of its radius of its apex)."""
    fin = np.isfinite(zc)
    if zc.shape[0] < 3 or zc.shape[1] < 3 or fin.sum() < 8:
        return np.array([float(np.nanmedian(zc)) if fin.any() else 0.0, 0, 0, 0, 0])
    hx = float(XY[0, 1, 0] - XY[0, 0, 0])
    hy = float(XY[1, 0, 1] - XY[1, 0, 0])
    gx, gy = np.gradient(zc, hx, hy)
    tx, ty = float(np.nanmedian(gx)), float(np.nanmedian(gy))
    flat = fin & np.isfinite(gx) & np.isfinite(gy) & (np.hypot(gx - tx, gy - ty) < 0.01)
    if flat.sum() < 8:
        flat = fin
    p, _, _ = robust_plane(XY[0][flat], XY[1][flat], zc[flat])
    return p


def _polarity(r: np.ndarray, design: Design, polarity: PolarityChoice
              ) -> tuple[Polarity, str]:
    """The polarity asked for, or the one the heights above the land say: caps rising
    from it (a master) or dimples below it."""
    if polarity in POLARITIES:
        return Polarity(polarity), "option"
    h = design.cap.sag_mm
    up = int(np.sum(r > FIT.detect_depth_frac * h))
    down = int(np.sum(r < -FIT.detect_depth_frac * h))
    if up == down:
        return design.polarity, "design"
    return (Polarity.MASTER if up > down else Polarity.SUBSTRATE), "detected"


def _coarse(m: AreaMap, fr: _Frame, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(coarse heights mm, measured fraction, coarse x and y grids, block size)."""
    b = max(1, int(round(a / 20 / min(m.dx_mm, m.dy_mm))))
    b = min(b, max(1, min(m.shape) // 8))
    zc, frac = block_means(m.z_um, b)
    ci = (np.arange(zc.shape[0]) * b + (b - 1) / 2)
    cj = (np.arange(zc.shape[1]) * b + (b - 1) / 2)
    X, Y = np.meshgrid(fr.x(ci), fr.y(cj), indexing="ij")
    return zc * 1e-3, frac, np.stack([X, Y]), b


def _plane_at(p: np.ndarray, x: Any, y: Any) -> Any:
    return p[0] + p[1] * (x - p[3]) + p[2] * (y - p[4])


def _candidates(zl: np.ndarray, XY: np.ndarray, design: Design, fr: _Frame, m: AreaMap
                ) -> tuple[list[tuple[float, float, str, float]], list[dict[str, Any]]]:
    """Deep regions of the levelled coarse map: (x, y, kind, area) in map coordinates, kind
    "dimple", "partial" or "wide", the largest first; and what was set aside (small spots,
    regions far deeper than a dimple: off the plate, pin holes)."""
    cap = design.cap
    a, h = cap.rim_radius_mm, cap.sag_mm
    w = on_apex_run_width(cap.radius_mm, h)
    pix = abs((XY[0, 1, 0] - XY[0, 0, 0]) * (XY[1, 0, 1] - XY[1, 0, 0])) if min(
        zl.shape) > 1 else 1.0
    expect = math.pi * (w / 2) ** 2
    xlo, xhi = sorted((fr.x(0), fr.x(m.shape[0] - 1)))
    ylo, yhi = sorted((fr.y(0), fr.y(m.shape[1] - 1)))
    out, skipped = [], []
    deep = np.nan_to_num(zl, nan=0.0) < -FIT.detect_depth_frac * h
    for ii, jj in deep_regions(deep):
        area = len(ii) * pix
        x, y = float(XY[0][ii, jj].mean()), float(XY[1][ii, jj].mean())
        if area < 0.15 * expect:
            skipped.append({"x_mm": x, "y_mm": y, "reason": "small deep spot, not a dimple"})
            continue
        if float(np.nanmedian(zl[ii, jj])) < -FIT.max_depth_frac * h:
            skipped.append({"x_mm": x, "y_mm": y, "reason": "deeper than any dimple: off the "
                            "plate, a hole or unmeasured"})
            continue
        edge = x - a < xlo or x + a > xhi or y - a < ylo or y + a > yhi
        kind = "partial" if edge else ("wide" if area > 2.0 * expect else "dimple")
        out.append((x, y, kind, area))
    out.sort(key=lambda c: -c[3])  # the largest first: a piece of a dimple cut by
    return out, skipped             # unmeasured points then joins the dimple fitted before


def _land_plane(zc: np.ndarray, frac: np.ndarray, XY: np.ndarray, zl: np.ndarray,
                design: Design) -> tuple[np.ndarray, float, int, float, float, PlateForm]:
    """The land plane and the plate's form from coarse blocks clear of every feature: the
    deep regions grown to the rims they belong to (a cap cut by the map edge included), plus
    a guard (a distance transform: memory of the coarse map's size, whatever the dimple's).
    Returns (plane coefficients, residual sigma, blocks used, u of its offset, u of its
    tilt (mm), the form: plane and bow, a polynomial through the same blocks)."""
    from scipy import ndimage

    cap = design.cap
    a, h = cap.rim_radius_mm, cap.sag_mm
    px = abs(float(XY[0, 1, 0] - XY[0, 0, 0])) if zc.shape[0] > 1 else a
    py = abs(float(XY[1, 0, 1] - XY[1, 0, 0])) if zc.shape[1] > 1 else px
    grow = a - on_apex_run_width(cap.radius_mm, h) / 2 + FIT.land_guard_frac * a + 2 * px
    deep = np.nan_to_num(zl, nan=0.0) < -FIT.detect_depth_frac * h
    near = (ndimage.distance_transform_edt(~deep, sampling=(px, py)) <= grow) if deep.any() \
        else np.zeros(deep.shape, bool)
    keep = np.isfinite(zc) & (frac > 0.5) & ~near
    x, y, z = XY[0][keep], XY[1][keep], zc[keep]
    if z.size < 8:
        x, y, z = XY[0][np.isfinite(zc)], XY[1][np.isfinite(zc)], zc[np.isfinite(zc)]
    p, inl, sig = robust_plane(x, y, z)
    n = int(inl.sum())
    sxx = float(np.sum((x[inl] - p[3]) ** 2 + (y[inl] - p[4]) ** 2)) / 2
    u_b = sig / math.sqrt(max(n, 1))
    u_m = sig / math.sqrt(sxx) if sxx > 0 else math.inf
    deg = 2 if n >= 30 else 1 if n >= 6 else 0
    form = fit_form(x, z, deg, y=y) if deg else PlateForm(
        np.array([p[0] - p[1] * p[3] - p[2] * p[4], p[1], p[2]]), 1, (0.0, 0.0), 1.0, 0.0,
        sig * 1e3, n)
    return p, sig, n, u_b, u_m, form


def _quantities(d: DimpleResult, fit: Any, info: dict[str, Any], design: Design,
                tol: Tolerances, level_u: float, lat: float, zu: float = 0.0) -> None:
    """Radius, sag, rim diameter, form and lighting of one fitted sphere, its sag against
    the dimple's own reference (``info["c"]``: the centre's height above it)."""
    cap = design.cap
    R, zc = fit.R, info["c"]
    C = fit.cov
    dl = fit.d_lateral
    R0, h0 = cap.radius_mm, cap.sag_mm * 1e3
    tr = R0 * tol.radius_pct / 100
    d.quantities["radius_mm"] = measured(
        R, {"fit": math.sqrt(C[3, 3]), "lateral": abs(dl[3]) * lat, "z_scale": R * zu},
        R0 - tr, R0 + tr)
    u_h = math.sqrt(max(C[3, 3] + C[2, 2] - 2 * C[2, 3], 0.0))
    d.quantities["sag_um"] = measured(
        (R - zc) * 1e3, {"fit": u_h * 1e3, "level": level_u * 1e3,
                         "plate_form": info["u_model"][1] * 1e3,
                         # the cap's departure from its sphere beyond the noise: what of it
                         # the fit took for sphere is not known (systematic, not / sqrt n)
                         "form": info["u_form"] * 1e3,
                         "lateral": abs(dl[3] - dl[2]) * lat * 1e3,
                         "z_scale": (R - zc) * zu * 1e3}, h0 - tol.sag_um, h0 + tol.sag_um)
    rim = math.sqrt(max(R * R - zc * zc, 0.0))
    g = np.array([-zc / rim, R / rim]) * 2 if rim > 0 else np.zeros(2)
    u_rim = math.sqrt(max(float(g @ C[2:, 2:] @ g), 0.0))
    d.quantities["rim_diameter_mm"] = measured(2 * rim, {"fit": u_rim}, None, None)
    n_eff = max(fit.n_eff, 2.0)
    if info.get("why_ref"):  # the sag against no land of its own: not decided
        d.quantities["sag_um"].verdict = "inconclusive"
        d.reasons.append(info["why_ref"])
    rms = info["rms"] * 1e3
    d.quantities["form_rms_um"] = measured(rms, {"form": rms / math.sqrt(2 * n_eff)}, None,
                                           tol.form_rms_um)
    d.quantities["form_pv_um"] = measured(info["pv"] * 1e3, {}, None, None)
    s = Section(x0=fit.x0, R_f=R, zc_f=zc, cov=np.zeros((2, 2)), budget_R={}, budget_zc={},
                t=0.0, u_t=0.0, u_x0=0.0, n_eff=n_eff)
    uR, uh = d.quantities["radius_mm"].u, d.quantities["sag_um"].u * 1e-3
    d.quantities["lighting_deg"] = _lighting_measure(design, s, 0.0, 0.0, uR, uh,
                                                     tol.lighting_deg)
    d.radius_mm, d.sag_um, d.diameter_mm = R, (R - zc) * 1e3, 2 * rim
    d.radius_dev_pct, d.sag_dev_um = (R / R0 - 1) * 100, (R - zc) * 1e3 - h0
    d.form_rms_um, d.form_pv_um = rms, info["pv"] * 1e3
    d.lighting_deg = d.quantities["lighting_deg"].value
    d.aperture_fraction = info["aperture"]
    d._resmap = info["resmap"]
    d.points = fit.n


def _register(dimples: list[DimpleResult], centres: np.ndarray, u_c: np.ndarray,
              design: Design, tol: Tolerances, lat: float) -> dict[str, Any]:
    """Sites for the centres (part coordinates), rotation and translation fitted; each
    centre's error from its site (its accumulated position) judged against the order's
    cumulative pitch, each neighbour spacing and the field's pitch against the pitch
    tolerance."""
    lattice = design.lattice
    p = design.pitch_mm
    sites = lattice.position(lattice.nearest_site(centres))
    out: dict[str, Any] = {"design_pitch_mm": p, "checked": len(dimples) >= 3,
                           "verdict": "pass"}
    if len(dimples) < 3:
        out["note"] = "fewer than three whole dimples: no lattice to register"
        return out
    keep = np.ones(len(sites), bool)
    for _ in range(3):
        prm, cov = fit_rigid(sites[keep], centres[keep])
        pred = apply_rigid(prm, sites, sites[keep].mean(axis=0))
        err = np.hypot(*(centres - pred).T)
        lim = max(4 * 1.4826 * float(np.median(err[keep])), 2 * tol.pitch_um * 1e-3, 1e-4)
        new = err <= lim
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
    cum = cumulative_limit_um(design)
    out["cumulative_pitch_um"] = cum
    got = positions(sites, centres, u_c, keep, lat, cum)
    off = keep & np.array([q.verdict == "fail" for q, _ in got])
    if off.any() and (keep & ~off).sum() >= 4:  # a dimple proven off its site is no
        keep = keep & ~off                      # reference for the others' registration
        got = positions(sites, centres, u_c, keep, lat, cum)
    prm, cov = fit_rigid(sites[keep], centres[keep])
    c0 = sites[keep].mean(axis=0)
    for d, (q, (dx, dy)) in zip(dimples, got, strict=True):
        d.quantities["position_um"] = q
        d.position_um = q.value
        d.notes.append(f"centre {dx:+.2f}, {dy:+.2f} um from its lattice site")
    ps, pcov = fit_rigid(sites[keep], centres[keep], scale=True)
    u_k = math.sqrt(max(pcov[3, 3], 0.0))
    out.update(checked=True, line="field")
    out["pitch_mm"] = measured(p * (1 + ps[3]), {"fit": p * u_k, "lateral": p * lat},
                               p - tol.pitch_um * 1e-3, p + tol.pitch_um * 1e-3)
    out["rotation_deg"] = measured(math.degrees(prm[2]), {"fit": math.degrees(
        math.sqrt(max(cov[2, 2], 0.0)))}, None, None)
    out["translation_um"] = [float(prm[0] * 1e3), float(prm[1] * 1e3)]
    out["pairs"], out["reasons"] = local_pitches(_neighbours(sites, centres, u_c, p), p, tol,
                                                 lat, 0.0)
    out["verdict"] = worst([out["pitch_mm"].verdict]
                           + [q["pitch_um"].verdict for q in out["pairs"]])
    out["_transform"] = (prm, c0)
    return out


def _neighbours(sites: np.ndarray, centres: np.ndarray, u_c: np.ndarray, p: float
                ) -> list[tuple[Any, Any, float, float, float]]:
    """Pairs of dimples on neighbouring sites: (site a, site b, their centres' distance, u
    of each centre along it)."""
    from scipy.spatial import cKDTree

    out = []
    for i, j in sorted(cKDTree(sites).query_pairs(1.05 * p)):
        v = centres[j] - centres[i]
        dist = float(np.hypot(*v))
        e = v / dist if dist > 0 else np.zeros(2)
        out.append((f"({sites[i, 0]:.3f}, {sites[i, 1]:.3f})",
                    f"({sites[j, 0]:.3f}, {sites[j, 1]:.3f})", dist,
                    float(abs(e @ u_c[i])), float(abs(e @ u_c[j]))))
    return out



def _missing(dimples: list[DimpleResult], zl: np.ndarray, frac: np.ndarray, XY: np.ndarray,
             fr: _Frame, m: AreaMap, design: Design, reg: dict[str, Any]) -> None:
    """Sites wholly inside the map, measured there, flat at land level, with no dimple."""
    if "_transform" not in reg:
        return
    prm, c0 = reg["_transform"]
    a, h = design.cap.rim_radius_mm, design.cap.sag_mm
    corners = fr.to_part(np.array([[fr.x(0), fr.y(0)],
                                   [fr.x(m.shape[0] - 1), fr.y(m.shape[1] - 1)]]))
    lo, hi = corners.min(axis=0) + a, corners.max(axis=0) - a
    sites = design.lattice.centers
    sites = sites[np.all((sites >= lo - design.pitch_mm) & (sites <= hi + design.pitch_mm),
                         axis=1)]
    if not len(sites):
        return
    pred = apply_rigid(prm, sites, c0)
    inside = np.all((pred >= lo) & (pred <= hi), axis=1)
    have = np.array([[d.x_mm, d.y_mm] for d in dimples]) if dimples else np.zeros((0, 2))
    step = abs(XY[0, 1, 0] - XY[0, 0, 0]) if zl.shape[0] > 1 else abs(fr.dx)
    for s in pred[inside]:
        if len(have) and np.min(np.hypot(*(have - s).T)) < 0.4 * design.pitch_mm:
            continue
        xm, ym = fr.to_map(s)
        near = np.hypot(XY[0] - xm, XY[1] - ym) < max(0.5 * a, 2 * step)
        if frac[near].mean() > 0.5 and np.nanmax(np.abs(zl[near])) < FIT.detect_depth_frac * h:
            d = DimpleResult(index=-1, x_mm=float(s[0]), y_mm=float(s[1]), missing=True)
            d.fail("no dimple found where the lattice puts one")
            dimples.append(d)


def _fit_all(m: AreaMap, fr: _Frame, cands: list[tuple[float, float, str, float]],
             form: PlateForm, sign: float, design: Design, tol: Tolerances,
             opts: CheckOptions, say: Callable[[str], None], feats: Features
             ) -> tuple[list[DimpleResult], list[dict[str, Any]], list[Any], list[Any],
                        dict[str, Any]]:
    """Every candidate fitted (or set aside): (dimples, partial ones, centres, their u, what
    the land annuli showed: defects and spikes)."""
    lat = opts.lateral_u_pct / 100
    a = design.cap.rim_radius_mm
    dimples: list[DimpleResult] = []
    partial: list[dict[str, Any]] = []
    centres: list[Any] = []
    u_c: list[Any] = []
    fitted_map: list[tuple[float, float]] = []
    land: dict[str, Any] = {"defects": [], "spikes": Spikes(), "seen": 0}
    whole = [c for c in cands if c[2] != "partial"]
    full = math.pi * (on_apex_run_width(design.cap.radius_mm, design.cap.sag_mm) / 2) ** 2
    pieces = {j for j, c in enumerate(cands) for i, o in enumerate(cands)
              if i != j and math.hypot(c[0] - o[0], c[1] - o[1]) < 0.8 * a}
    pieces |= {j for j, c in enumerate(cands)
               if c[3] < (0.8 if c[2] == "partial" else 0.6) * full}
    for k, (x, y, kind, _) in enumerate(cands):
        if any(math.hypot(x - fx, y - fy) < 0.8 * a for fx, fy in fitted_map):
            continue  # a piece of a dimple fitted already (cut by unmeasured points)
        xp, yp = fr.to_part(np.array([x, y]))
        if kind == "partial":
            partial.append({"x_mm": float(xp), "y_mm": float(yp), "reason": "cut by the map edge"})
            continue
        d = DimpleResult(index=len(dimples), x_mm=float(xp), y_mm=float(yp))
        if k % 10 == 0:
            say(f"{m.source}: fitting dimple {len(dimples) + 1} of {len(whole)}")
        dimples.append(d)
        if kind == "wide":
            d.fail("a deep feature far wider than one cap of this design")
            continue
        # the features about it by their centres where their deep part is whole, else by a
        # circle through their deep region's boundary (cut by the map edge) or only by
        # their deep regions (Features)
        # (pieces of one cut by unmeasured points, by their deep regions only)
        others = [(cx, cy) for j, (cx, cy, kd, area) in enumerate(cands)
                  if j != k and j not in pieces] + feats.cut
        got = fit_dimple(m, fr, x, y, form, sign, design, others, feats)
        if got == "unmeasured":
            d.verdict = "inconclusive"
            d.reasons.append("too little of it measured to fit a sphere (its centre or most "
                             "of its aperture not measured)")
            d.settle = "a map that measures this dimple"
            continue
        if isinstance(got, str):
            d.fail("a deep feature that no spherical cap fits")
            continue
        fit, info = got
        fitted_map.append((fit.x0, fit.y0))
        d.x_mm, d.y_mm = (float(v) for v in fr.to_part(np.array(info["foot"])))
        _defects_of(d, info, fr, land)
        level_u = info["u_level"] if info["u_level"] is not None else 0.0
        _quantities(d, fit, info, design, tol, level_u, lat, opts.z_u_pct / 100)
        centres.append((d.x_mm, d.y_mm))
        um = info["u_model"][0]
        u_c.append((math.hypot(math.sqrt(max(fit.cov[0, 0], 0)), um),
                    math.hypot(math.sqrt(max(fit.cov[1, 1], 0)), um)))
    return dimples, partial, centres, u_c, land


def _defects_of(d: DimpleResult, info: dict[str, Any], fr: _Frame, land: dict[str, Any]
                ) -> None:
    """The dimple's own defects and spikes (named), its land annulus's kept for the land."""
    for dft in info["defects"] + info["land_defects"]:
        dft.x_mm, dft.y_mm = (float(v) for v in fr.to_part(np.array([dft.x_mm, dft.y_mm])))
    for dft in info["defects"]:
        d.reasons.append(dft.text())
    d._defects, d._spikes = info["defects"], info["spikes"]
    spike_note(d, info["spikes"])
    land["defects"] += info["land_defects"]
    land["spikes"].add(info["land_spikes"])
    land["seen"] += 1


def check_map(
    m: AreaMap,
    design: Design,
    *,
    tol: Tolerances | None = None,
    opts: CheckOptions | None = None,
    polarity: PolarityChoice = "auto",
    origin: Any = None,
    map_frame: MapFrame = "part",
    progress: Callable[[str], None] | None = None,
) -> CheckResult:
    """Level the map on its land, find every whole dimple, fit each as a sphere, register
    the lattice, and judge every dimple (see the module docstring)."""
    tol, opts = tol or design.tolerances, opts or DEFAULTS
    cap = design.cap
    a = cap.rim_radius_mm
    lat = opts.lateral_u_pct / 100
    px = max(abs(m.dx_mm), abs(m.dy_mm))
    if px > a / 5:  # as a line's step: ten samples across a dimple at the least
        from ...errors import ScanError

        raise ScanError(f"{m.source}: its pixel of {px * 1e3:.4g} um is too coarse to resolve "
                        f"a dimple {2 * a:g} mm across (at most {a / 5 * 1e3:.4g} um: ten "
                        "pixels across it)")
    fr = _Frame(m, design, origin, map_frame)
    say = progress if (progress and m.points > 4_000_000) else (lambda s: None)
    say(f"{m.source}: {m.shape[0]} x {m.shape[1]} map: coarse view")
    zc, frac, XY, b = _coarse(m, fr, a)
    r0 = zc - _plane_at(_rough_land(zc, XY), XY[0], XY[1])
    pol, pol_src = _polarity(r0, design, polarity)
    sign = pol.sign
    zl = -sign * r0
    plane, sig, n_land, u_b, u_m, form = _land_plane(zc, frac, XY, zl, design)
    zl = -sign * (zc - form(XY[0], XY[1]))
    cands, skipped = _candidates(zl, XY, design, fr, m)  # on the land plane: the rough one
    # leans where the map holds much that is not land (beyond the plate edge, say)
    cands, marks = use_marks(m, fr, zl, XY, plane, sign, design, sig, cands)
    dimples, partial, centres, u_c, land = _fit_all(m, fr, cands, form, sign, design, tol,
                                                    opts, say, Features(zl, XY, b, fr, design))
    fitted = [d for d in dimples if d.quantities]
    reg = _register(fitted, np.array(centres).reshape(-1, 2), np.array(u_c).reshape(-1, 2),
                    design, tol, lat)
    _missing(dimples, zl, frac, XY, fr, m, design, reg)
    reg.pop("_transform", None)
    out = _areal_result(m, design, tol, opts, dimples, partial, skipped, reg, pol, pol_src,
                        (plane, sig, n_land, u_b, u_m), zl, XY, fr, b)
    _land_result(out, land, design, form, XY, fr)
    doubt = agreement(marks, reg, tol.pitch_um)
    if doubt:
        out.reasons.append(doubt)
        out.verdict = worst([out.verdict, "inconclusive"])
    out.fiducials = marks
    if marks:
        f = marks
        out.notes += list(f.get("notes", [])) + ([f["note"]] if f.get("note") else [])
        if f.get("found"):
            out.notes.append(
                f"fiducials {', '.join(k['id'] for k in f['found'])} in view: map placed by "
                f"{f['shift_mm'][0]:+.4f}, {f['shift_mm'][1]:+.4f} mm in the {f['frame']} frame; "
                f"the lattice then lies {math.hypot(*f.get('lattice_offset_um', (0, 0))):.1f} "
                "um from where they put it")
    return out


def _land_result(out: CheckResult, land: dict[str, Any], design: Design, form: PlateForm,
                 XY: np.ndarray, fr: _Frame) -> None:
    """The plate's form and the land (its annuli about the dimples) against the order's land
    flatness, into the result."""
    found = dedupe(land["defects"])
    sp = land["spikes"]
    verdict = worst([f.verdict for f in found] + (["inconclusive"] if sp.over_bound else []))
    out.land = {"limit_um": float(design.order.land_flatness_um),
                "judged": "the land annulus about each whole dimple", "dimples": land["seen"],
                "defects": [f.to_json() for f in found], "spikes": sp.to_json(),
                "verdict": verdict}
    out.reasons += [f.text() for f in found]
    out.plate_form = form.to_json()
    grid = form(XY[0], XY[1])
    lin = np.column_stack([np.ones(grid.size), XY[0].ravel(), XY[1].ravel()])
    cc, *_ = np.linalg.lstsq(lin, grid.ravel(), rcond=None)
    step = max(1, int(math.ceil(max(grid.shape) / 200)))
    out._form_map = fr.in_part((grid - (lin @ cc).reshape(grid.shape))[::step, ::step] * 1e3)
    if out.verdict != "none":
        out.verdict = worst([out.verdict, verdict])


def _areal_result(m: AreaMap, design: Design, tol: Tolerances, opts: CheckOptions,
                  dimples: list[DimpleResult], partial: list[dict[str, Any]],
                  skipped: list[dict[str, Any]], reg: dict[str, Any], pol: str, pol_src: str,
                  land: tuple[Any, ...], zl: np.ndarray, XY: np.ndarray, fr: _Frame,
                  b: int) -> CheckResult:
    plane, sig, n_land, u_b, u_m = land
    for i, d in enumerate(dimples):
        d.index = i
        quantity_reasons(d, design, tol)
        d.judge()
        if d.quantities or d.verdict != "inconclusive":  # else: not measured, said so
            d.settle = settle_hint(d) if d.verdict == "inconclusive" else None
        if d.verdict == "inconclusive" and d.settle and "line through" in d.settle:
            d.settle = "a finer or less noisy map of this dimple"
    reasons = summary_reasons(dimples, [], "the map holds no whole dimple"
                              + (f" ({len(partial)} cut by its edge)" if partial else ""))
    if reg.get("pitch_mm") is not None and reg["pitch_mm"].verdict != "pass":
        reasons.append(f"the field's pitch {reg['pitch_mm'].value:.5f} +- "
                       f"{reg['pitch_mm'].U:.5f} mm is {reg['pitch_mm'].verdict}")
    reasons += list(reg.get("reasons", []))
    whole = [d for d in dimples if not d.missing]
    verdict = worst([d.verdict for d in dimples] + [reg.get("verdict", "pass")]) if whole \
        else "none"
    ext = fr.to_part(np.array([[XY[0].min(), XY[1].min()], [XY[0].max(), XY[1].max()]]))
    leveling = {"method": "plane, the plate's form and each dimple's own land",
                "tilt_um_per_mm": [float(plane[1] * 1e3),
                                                       float(plane[2] * 1e3)],
                "land_rms_um": sig * 1e3, "land_blocks": n_land, "u_offset_um": u_b * 1e3,
                "u_tilt_um_per_mm": u_m * 1e3}
    scan = {"format": m.format, "source": m.source, "points": m.points,
            "shape": list(m.shape), "pixel_size_mm": [m.dx_mm, m.dy_mm],
            "origin_mm": [fr.x0, fr.y0], "map_frame": "master" if fr.mirror else "part",
            "measured_fraction": float(np.isfinite(m.z_um[::max(1, b), ::max(1, b)]).mean()),
            "notes": list(m.notes)}
    step = max(1, int(math.ceil(max(zl.shape) / 600)))
    return CheckResult(
        verdict=verdict, dimples=dimples, pitch=reg, leveling=leveling, scan=scan,
        polarity=pol, polarity_source=pol_src, tolerances=tol, design=design,
        reasons=reasons, notes=[], skipped=skipped, kind="areal", partial=partial,
        uncertainty={"k": K, "lateral_u_pct": opts.lateral_u_pct, "z_u_pct": opts.z_u_pct},
        _overview=(fr.in_part(-zl[::step, ::step] * 1e3),
                   (float(ext[:, 0].min()), float(ext[:, 0].max()),
                    float(ext[:, 1].min()), float(ext[:, 1].max()))),
    )
