"""One dimple of an areal map, measured against its own land.

The map's heights less the plate's form (a polynomial through the land, :mod:`.reference`)
find the cap; the sphere is then fitted with the form's tangent plane at the dimple left in
(the map as the instrument saw it, tilt and all: a sphere turned rigidly is the same
sphere, so tilt enters no shape), and its sag is the sphere's radius less the distance of
its centre from the dimple's own reference plane (the form's tangent plus a plane through
the land annulus around the rim, fitted on the land points clear of every neighbour). The
rim's centre, the position, is the foot of that distance. Residuals beyond the order's form
PV on the cap, or its land flatness on the annulus, are defects (:mod:`.defects`).

Memory: every array is a window of the map about one dimple (at most ``_FULL_PX`` pixels,
sampled every k-th row and column beyond that), whatever the map's size.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...model.design import Design
from ..scan import AreaMap
from .areal_fit import algebraic_sphere, own_region, sphere_fit
from .defects import Spikes, find_patches
from .fitting import on_apex_run_width
from .params import FIT
from .reference import (
    MAX_UNSEEN_RUN,
    SECTORS,
    diff_sigma,
    local_reference,
    model_terms,
    sectors_seen,
)

__all__ = ["Features", "Win", "fit_dimple", "why_not"]

#: most points a sphere is fitted to (a denser aperture is sampled evenly)
_FIT_POINTS = 24_000
#: most pixels of the window judged point by point (residuals, land, defects)
_FULL_PX = 600_000
#: most land points a dimple's reference plane is fitted to
_LAND_POINTS = 10_000
#: a dimple measured over less of its aperture than this is not measured (inconclusive)
_MIN_APERTURE = 0.25
#: residual map of a dimple kept for the report, pixels a side at most
_RESMAP_PX = 160


class Features:
    """The coarse map's deep regions (the features found), to keep every other feature's
    rim out of a dimple's land annulus: a distance transform over the blocks about it."""

    def __init__(self, zl: np.ndarray, XY: np.ndarray, b: int, fr: Any, design: Design):
        from scipy import ndimage

        cap = design.cap
        a, h = cap.rim_radius_mm, cap.sag_mm
        lab, _ = ndimage.label(np.nan_to_num(zl, nan=0.0) < -FIT.detect_depth_frac * h)
        self.bx = abs(float(XY[0, 1, 0] - XY[0, 0, 0])) if zl.shape[0] > 1 else a
        self.by = abs(float(XY[1, 0, 1] - XY[1, 0, 0])) if zl.shape[1] > 1 else self.bx
        self.lab = self._dimple_sized(lab, on_apex_run_width(cap.radius_mm, h) / 2)
        self.b, self.fr = b, fr
        self.grow = (a - on_apex_run_width(cap.radius_mm, h) / 2 + FIT.land_guard_frac * a
                     + max(self.bx, self.by))
        self.cut = self._cut_centres(XY, on_apex_run_width(cap.radius_mm, h) / 2)

    def _dimple_sized(self, lab: np.ndarray, r_deep: float) -> np.ndarray:
        """The labels less the interior deep regions too small to be a dimple (under a tenth
        of a cap's deep disc: debris on a master's land, a pit): those are the land's to
        judge, not features whose surroundings are kept out of it. Regions at the map's
        edge stay (a cut dimple shows any sliver of itself)."""
        from scipy import ndimage

        if not lab.any():
            return lab
        least = 0.1 * math.pi * r_deep * r_deep / (self.bx * self.by)
        area = np.bincount(lab.ravel())
        edge = np.unique(np.concatenate([lab[[0, -1], :].ravel(), lab[:, [0, -1]].ravel()]))
        small = np.nonzero(area < least)[0]
        small = small[(small > 0) & ~np.isin(small, edge)]
        if small.size:
            lab = np.where(np.isin(lab, small), 0, lab)
            lab, _ = ndimage.label(lab > 0)
        return lab

    def _cut_centres(self, XY: np.ndarray, r_deep: float) -> list[tuple[float, ...]]:
        """Centres (map mm) of the features cut by the map's edge: a circle through their
        deep region's boundary off the edge (their centroid is not their centre)."""
        from scipy import ndimage

        from .fitting import kasa

        lab = self.lab
        out = []
        inner = ndimage.binary_erosion(lab > 0)
        edge = np.zeros(lab.shape, bool)
        edge[[0, -1], :] = edge[:, [0, -1]] = True
        for k, sl in enumerate(ndimage.find_objects(lab), start=1):
            reg = lab[sl] == k
            if not (reg & edge[sl]).any():
                continue
            rim = reg & ~inner[sl] & ~edge[sl]
            ii, jj = np.nonzero(rim)
            if len(ii) < 5:
                continue
            xs, ys = XY[0][sl][ii, jj], XY[1][sl][ii, jj]
            c = kasa(xs, ys)
            if c is not None and c[2] < 2 * r_deep:  # known to about two blocks
                out.append((float(c[0]), float(c[1]), 2 * max(self.bx, self.by)))
        return out

    def near_others(self, cx: float, cy: float, xw: np.ndarray, yw: np.ndarray) -> np.ndarray:
        """Pixels (xw column by yw row, map mm) within a rim's reach of a feature other
        than the one at (cx, cy)."""
        from scipy import ndimage

        fr, b = self.fr, self.b
        bi = np.clip(np.rint((xw[:, 0] - fr.x0) / fr.dx).astype(int) // b, 0,
                     self.lab.shape[0] - 1)
        bj = np.clip(np.rint((yw[0] - fr.y0) / fr.dy).astype(int) // b, 0,
                     self.lab.shape[1] - 1)
        g = int(math.ceil(self.grow / min(self.bx, self.by))) + 1
        i0, i1 = max(0, bi.min() - g), min(self.lab.shape[0], bi.max() + g + 1)
        j0, j1 = max(0, bj.min() - g), min(self.lab.shape[1], bj.max() + g + 1)
        lab = self.lab[i0:i1, j0:j1]
        ci = int(np.clip(round((cx - fr.x0) / fr.dx) // b, 0, self.lab.shape[0] - 1))
        cj = int(np.clip(round((cy - fr.y0) / fr.dy) // b, 0, self.lab.shape[1] - 1))
        own = self.lab[ci, cj]
        other = (lab > 0) & (lab != own)
        if not other.any():
            return np.zeros((len(bi), len(bj)), bool)
        near = ndimage.distance_transform_edt(~other, sampling=(self.bx, self.by)) <= self.grow
        return near[np.ix_(bi - i0, bj - j0)]


def _window(m: AreaMap, fr: Any, x: float, y: float, half: float) -> tuple[slice, slice]:
    i = (x - fr.x0) / fr.dx
    j = (y - fr.y0) / fr.dy
    hi, hj = half / abs(fr.dx), half / abs(fr.dy)
    return (slice(max(0, int(i - hi)), min(m.shape[0], int(i + hi) + 2)),
            slice(max(0, int(j - hj)), min(m.shape[1], int(j + hj) + 2)))


class Win:
    """A window of the map about (x, y): its coordinates and heights less the plate's form
    (< 0 in a feature, mm), sampled every k-th row and column."""

    def __init__(self, m: AreaMap, fr: Any, x: float, y: float, half: float,
                 form: Any, sign: float) -> None:
        self.m, self.form, self.sign = m, form, sign
        self.si, self.sj = _window(m, fr, x, y, half)
        self.xa = np.asarray(fr.x(np.arange(self.si.start, self.si.stop)), float)
        self.ya = np.asarray(fr.y(np.arange(self.sj.start, self.sj.stop)), float)

    def border(self, k: int) -> np.ndarray:
        """Pixels (every k-th) on the map's own edge: what touches them is cut by it."""
        n, m = len(self.xa[::k]), len(self.ya[::k])
        b = np.zeros((n, m), bool)
        if self.si.start == 0:
            b[0] = True
        if self.si.stop >= self.m.shape[0]:
            b[-1] = True
        if self.sj.start == 0:
            b[:, 0] = True
        if self.sj.stop >= self.m.shape[1]:
            b[:, -1] = True
        return b

    @property
    def pixels(self) -> int:
        return len(self.xa) * len(self.ya)

    def levelled(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        xw, yw = self.xa[::k, None], self.ya[None, ::k]
        z = self.m.z_um[self.si, self.sj][::k, ::k] * 1e-3
        return -self.sign * (z - self.form(xw, yw)), xw, yw


def _centre(m: AreaMap, fr: Any, x: float, y: float, form: Any, sign: float,
            design: Design, most: int) -> tuple[Any, Win] | str:
    """A first sphere on the points inside the cap (deeper than a tenth of its sag), the
    window re-centred on it until it stays: a candidate cut by unmeasured points (a NaN
    band, a block) has its centroid off the cap's centre. A reason (str) when none fits."""
    a, h = design.cap.rim_radius_mm, design.cap.sag_mm
    cx, cy = x, y
    fit = None
    for _ in range(4):
        w = Win(m, fr, cx, cy, 1.1 * a, form, sign)
        k = max(1, int(math.ceil(math.sqrt(w.pixels / most))))
        zd, xw, yw = w.levelled(k)
        with np.errstate(invalid="ignore"):
            use = own_region((zd < -0.1 * h) & ((xw - cx) ** 2 + (yw - cy) ** 2
                                                  < (1.1 * a) ** 2), xw, yw, cx, cy)
        ii, jj = np.nonzero(use)
        if len(ii) < FIT.min_fit_points:
            return "unmeasured" if np.isnan(zd).mean() > 0.3 else "no cap"
        xs, ys, zs = xw[ii, 0], yw[0, jj], zd[ii, jj]
        p0 = algebraic_sphere(xs, ys, zs) if fit is None else (fit.x0, fit.y0, fit.zc, fit.R)
        if p0 is None or not (0 < p0[2] < p0[3] < 20 * design.cap.radius_mm):
            return "no cap"
        fit, _ = sphere_fit(xs, ys, zs, p0)
        moved = math.hypot(fit.x0 - cx, fit.y0 - cy)
        cx, cy = fit.x0, fit.y0
        if moved < 0.02 * a:
            break
    return fit, Win(m, fr, cx, cy, 1.1 * a, form, sign)


def why_not(m: AreaMap, fr: Any, x: float, y: float, form: Any, sign: float, a: float) -> str:
    """Why no cap was fitted at a candidate: "unmeasured" when much of the map about it is
    not measured (beyond what an objective's aperture loses at the rims), else "no cap"."""
    zk, _, _ = Win(m, fr, x, y, 1.1 * a, form, sign).levelled(
        max(1, int(a / 40 / max(abs(fr.dx), abs(fr.dy)))))
    return "unmeasured" if np.isnan(zk).mean() > 0.3 else "no cap"


def measured_edge(border: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Where the map's measurement ends: its own edge, the unmeasured pixels joined to it
    (the steep wall of a dimple beyond the edge drops out along it), and one pixel more. A
    land patch touching this is cut by the edge of what was measured, like a partial dimple,
    and is not judged; unmeasured patches inside the map do not widen it."""
    from scipy import ndimage

    nan = ~np.isfinite(z)
    edge = border.copy()
    if (border & nan).any():  # (labelling the whole window only when it matters)
        lab, _ = ndimage.label(nan)
        joined = np.unique(lab[border & nan])
        edge |= np.isin(lab, joined[joined > 0])
    return _grow_one(edge)


def _grow_one(mask: np.ndarray) -> np.ndarray:
    """``mask`` dilated by one pixel in every direction (a 3 x 3 square, nothing beyond the
    array: ``ndimage.binary_dilation`` with that structure), by shifted ORs along each axis."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    rows = out.copy()
    out[:, 1:] |= rows[:, :-1]
    out[:, :-1] |= rows[:, 1:]
    return out


def _land_ref(zd: np.ndarray, xw: np.ndarray, yw: np.ndarray, cx: float, cy: float,
              design: Design, others: list[tuple[float, ...]], px: float, reach: float,
              sign: float, border: np.ndarray, feats: Any) -> dict[str, Any]:
    """The dimple's own reference plane through the land annulus (clear of its rim and of
    every neighbour's), the land's defects and spikes there, or why there is no reference."""
    a = design.cap.rim_radius_mm
    guard = FIT.land_guard_frac * a + 2 * px
    rho2 = (xw - cx) ** 2 + (yw - cy) ** 2
    with np.errstate(invalid="ignore"):
        # of any height or depth: the neighbours' rims and every dimple-sized feature are
        # kept out below; what is left standing up or sunk into the land (debris, a pit) is
        # the land's, and judged
        ann = np.isfinite(zd) & (rho2 >= (a + guard) ** 2) & (rho2 <= (a + reach) ** 2)
    judged = np.ones(ann.shape, bool)  # the land judged: clear of a neighbour's rim zone
    zone = max(3 * px, FIT.land_guard_frac * a)  # (its centre is known to no better)
    for o in others:  # (x, y[, how far its centre may be off: a cut one's])
        ox, oy, off = (*o, 0.0)[:3]
        if math.hypot(ox - cx, oy - cy) < 2 * a + reach + guard + off + zone:
            # only the box about it: beyond, both radii are cleared anyway
            rad = a + guard + off + zone
            ri = np.nonzero(np.abs(xw[:, 0] - ox) < rad)[0]
            ci = np.nonzero(np.abs(yw[0] - oy) < rad)[0]
            if ri.size and ci.size:
                si, sj = slice(ri[0], ri[-1] + 1), slice(ci[0], ci[-1] + 1)
                r2 = (xw[si] - ox) ** 2 + (yw[:, sj] - oy) ** 2
                ann[si, sj] &= r2 >= (a + guard + off) ** 2
                judged[si, sj] &= r2 >= rad**2
    if feats is not None:
        ann &= ~feats.near_others(cx, cy, xw, yw)
    ii, jj = np.nonzero(ann)
    out: dict[str, Any] = {"ref": None, "why": None, "defects": [], "spikes": Spikes()}
    seen, gap = sectors_seen(xw[ii, 0] - cx, yw[0, jj] - cy)
    if gap >= MAX_UNSEEN_RUN:
        out["why"] = (f"land seen on {seen} of {SECTORS} sides of its rim (an arc of "
                      f"{gap * 360 // SECTORS} deg without): no reference of its own for the "
                      "sag")
        return out
    both = ann[1:] & ann[:-1]
    noise = diff_sigma(np.diff(zd, axis=0)[both])
    step = max(1, len(ii) // _LAND_POINTS)
    ref = local_reference(xw[ii[::step], 0], zd[ii[::step], jj[::step]], cx, noise,
                          yw[0, jj[::step]], cy)
    rl = np.where(ann & judged, -sign * (zd - ref.at(xw, cx, yw, cy)) * 1e3, np.nan)
    lim = float(design.order.land_flatness_um)
    found, drop, sp = find_patches(rl, xw[:, 0], yw[0], noise * 1e3, lim,
                                   measured_edge(border, zd))
    if found:  # refit without them and their feet
        keep = ann & ~drop
        for dft in found:
            keep &= (xw - dft.x_mm) ** 2 + (yw - dft.y_mm) ** 2 > (dft.length_mm + 2 * px) ** 2
            dft.on = "land"
        ii, jj = np.nonzero(keep)
        if len(ii) > 8:
            step = max(1, len(ii) // _LAND_POINTS)
            ref = local_reference(xw[ii[::step], 0], zd[ii[::step], jj[::step]], cx, noise,
                                  yw[0, jj[::step]], cy)
    out.update(ref=ref if not ref.why else None, why=ref.why, defects=found, spikes=sp,
               noise=noise)
    return out


def _cap_residual(zt: np.ndarray, xw: np.ndarray, yw: np.ndarray, fit: Any, r_in: float,
                  noise: float, design: Design, sign: float) -> dict[str, Any]:
    """Residuals of the sphere inside the rim band: form RMS and PV over what is neither a
    spike nor a defect, the defects (beyond the order's form PV) and spikes."""
    rho2 = (xw - fit.x0) ** 2 + (yw - fit.y0) ** 2
    inside = np.isfinite(zt) & (rho2 < r_in * r_in)
    res = np.where(inside, zt - (fit.zc - np.sqrt(np.clip(fit.R**2 - rho2, 0, None))), np.nan)
    found, drop, sp = find_patches(-sign * res * 1e3, xw[:, 0], yw[0], noise * 1e3,
                                   float(design.order.form_pv_um))
    r = res[inside & ~drop]
    for dft in found:
        dft.from_centre_mm = math.hypot(dft.x_mm - fit.x0, dft.y_mm - fit.y0)
    kk = max(1, int(math.ceil(res.shape[0] / _RESMAP_PX)))
    rms = float(np.sqrt(np.mean(r * r))) if r.size else math.nan
    return {"rms": rms, "smooth": math.sqrt(max(rms * rms - noise * noise, 0.0)) if r.size
            else 0.0,
            "pv": float(np.ptp(r)) if r.size else math.nan, "defects": found, "spikes": sp,
            "resmap": (res[::kk, ::kk] * 1e3, kk * abs(float(xw[1, 0] - xw[0, 0]))
                       if xw.shape[0] > 1 else 0.0)}


def _tilted_fit(w: Win, fit: Any, g: tuple[float, float], t0: float, band: float,
                design: Design, n_ap: float) -> Any:
    """The sphere on the cap's points with the form's tangent plane left in (zd + t)."""
    a = design.cap.rim_radius_mm
    sgn = -w.sign
    k = max(1, int(math.ceil(math.sqrt(n_ap / _FIT_POINTS))))
    zd, xw, yw = w.levelled(k)
    cx, cy = fit.x0, fit.y0
    use = np.isfinite(zd) & ((xw - cx) ** 2 + (yw - cy) ** 2 < (a - band) ** 2)
    ii, jj = np.nonzero(use)
    if len(ii) < FIT.min_fit_points:
        return None
    xs, ys = xw[ii, 0], yw[0, jj]
    zt = zd[ii, jj] + sgn * (t0 + g[0] * (xs - cx) + g[1] * (ys - cy))
    got, _ = sphere_fit(xs, ys, zt, (cx, cy, fit.zc + sgn * t0, fit.R))
    return got


def fit_dimple(m: AreaMap, fr: Any, x: float, y: float, form: Any, sign: float,
               design: Design, others: list[tuple[float, ...]], feats: Any = None
               ) -> tuple[Any, dict[str, Any]] | str:
    """The sphere of one dimple, its own reference, form and defects; or why not
    ("unmeasured": too few measured points; "no cap": measured, but no cap fits)."""
    a, h = design.cap.rim_radius_mm, design.cap.sag_mm
    px = max(abs(fr.dx), abs(fr.dy))
    band = max(FIT.rim_band_frac * a, 3 * px)
    n_ap = math.pi * (a - band) ** 2 / abs(fr.dx * fr.dy)
    got = _centre(m, fr, x, y, form, sign, design, _FIT_POINTS // 6)
    if isinstance(got, str):
        return why_not(m, fr, x, y, form, sign, a)
    fit, w = got
    cx, cy = fit.x0, fit.y0
    t0, g = float(form(cx, cy)), form.gradient(cx, cy)  # the tangent plane, map frame
    tfit = _tilted_fit(w, fit, g, t0, band, design, n_ap)
    if tfit is None:
        return why_not(m, fr, x, y, form, sign, a)
    reach = max(0.5 * a, 6 * px)
    big = Win(m, fr, cx, cy, a + reach, form, sign)
    kf = max(1, int(math.ceil(math.sqrt(big.pixels / _FULL_PX))))
    zd, xw, yw = big.levelled(kf)
    land = _land_ref(zd, xw, yw, cx, cy, design, others, px * kf, reach, sign,
                     big.border(kf), feats)
    sgn = -sign
    zd += sgn * (t0 + g[0] * (xw - cx) + g[1] * (yw - cy))  # now zt: the tilted frame
    noise = land.get("noise") or diff_sigma(np.diff(zd, axis=0))
    cap = _cap_residual(zd, xw, yw, tfit, a - band, noise, design, sign)
    rho2 = (xw - tfit.x0) ** 2 + (yw - tfit.y0) ** 2
    ap = rho2 < a * a
    aperture = float(np.count_nonzero(np.isfinite(zd) & ap) / max(np.count_nonzero(ap), 1))
    rim_f = math.sqrt(max(tfit.R**2 - (tfit.zc - sgn * t0) ** 2, 0.0))
    inner = np.isfinite(zd) & (rho2 < (0.8 * rim_f) ** 2)
    lev = zd - sgn * (t0 + g[0] * (xw - cx) + g[1] * (yw - cy))
    deep = float(np.mean(lev[inner] < -0.1 * h)) if inner.any() else 0.0
    if deep < 0.9 or aperture < _MIN_APERTURE:
        return why_not(m, fr, x, y, form, sign, a)
    return tfit, _reference_geometry(tfit, land, cap, aperture, g, t0, cx, cy, sgn,
                                     form.linear())


def _reference_geometry(fit: Any, land: dict[str, Any], cap: dict[str, Any], aperture: float,
                        g: tuple[float, float], t0: float, cx: float, cy: float, sgn: float,
                        rigid: tuple[float, ...]) -> dict[str, Any]:
    """The sphere centre's height above the dimple's reference plane (c = R - sag) and the
    foot of it on the part's rigid tilt (the rim's centre, map mm), with what else the
    quantities need; the plate's own bow there (``rigid``: the form's plane) enters as the
    model terms of :func:`.reference.model_terms`."""
    ref = land["ref"]
    h0 = sgn * (t0 + g[0] * (fit.x0 - cx) + g[1] * (fit.y0 - cy))
    gx, gy = sgn * g[0], sgn * g[1]
    if ref is not None:
        h0 += float(ref.at(fit.x0, cx, fit.y0, cy))
        gx, gy = gx + ref.slope[0], gy + ref.slope[1]
    N = math.sqrt(1 + gx * gx + gy * gy)
    c = (fit.zc - h0) / N
    sp = Spikes()
    sp.add(cap["spikes"])
    rx, ry = sgn * rigid[0], sgn * rigid[1]
    u_pos, u_sag = model_terms(c, math.hypot(gx - rx, gy - ry))
    return {"rms": cap["rms"], "pv": cap["pv"], "aperture": aperture, "resmap": cap["resmap"],
            "c": c, "foot": (fit.x0 + c * rx / N, fit.y0 + c * ry / N),
            "u_model": (u_pos, u_sag), "u_form": cap["smooth"],
            "u_level": ref.u if ref is not None else None, "why_ref": land["why"],
            "defects": cap["defects"], "land_defects": land["defects"], "spikes": sp,
            "land_spikes": land["spikes"]}
