"""The named matrix of cases (for the tests) and random realistic scans (for the bench).

Every case is a plate made by :mod:`.physics` from the design's public facts, scanned by a
stylus along a lattice row or by an optical profiler over a patch of the field, and written
as the instrument writes it. Truth is what was made: "pass" when every dimple, the land and
the lattice are inside the design's tolerances (and the order's land flatness), "fail" when
one is not.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from . import physics as ph
from . import scenes as sc


def _row_caps(part: ph.Part, f: sc.Facts, row=0, n=None):
    """The caps a row line crosses, in order along it."""
    (x0, y0), length = sc.row_line(f, row, n=n)
    on = [i for i, c in enumerate(part.caps)
          if abs(c.site[1] - y0) < 1e-6 and x0 < c.site[0] < x0 + length]
    return sorted(on, key=lambda i: part.caps[i].site[0]), (x0, y0), length


def line_bow(f: sc.Facts, pv_um: float, row=0, n=None) -> ph.Form:
    """A plate bow whose section along the row line has peak-to-valley ``pv_um``."""
    (x0, y0), length = sc.row_line(f, row, n=n)
    return ph.bow(pv_um, (x0 + length / 2, y0), (length / 2, 1e-3))


def map_box(f: sc.Facts, cols=3, rows=3, lead=0.3):
    """A patch of the field around ``rows`` x ``cols`` sites near its middle (part mm)."""
    mid = np.asarray(f.sites).mean(0)
    w = (cols - 1) * f.pitch_mm + f.d_mm + 2 * lead
    h = (rows - 1) * f.pitch_mm * math.sqrt(3) / 2 + f.d_mm + 2 * lead
    c = f.sites[np.argmin(np.hypot(*(f.sites - mid).T))]
    return (c[0] - w / 2, c[1] - h / 2, c[0] + w / 2, c[1] + h / 2)


def nominal(f: sc.Facts, polarity="substrate", **kw) -> ph.Part:
    return ph.make_part(f.sites, f.d_mm, f.theta_deg, polarity=polarity, **kw)


def _with_cap(part, i, cap):
    caps = list(part.caps)
    caps[i] = cap
    return replace(part, caps=caps)


def _middle(part, f, n=3):
    idx, _, _ = _row_caps(part, f, n=n)
    return idx[len(idx) // 2]


def line_matrix(f: sc.Facts) -> dict[str, sc.Case]:
    """The line scans of the test matrix: 3 dimples of the middle row, Dektak CSV."""
    cases: dict[str, sc.Case] = {}
    bow = lambda pv: line_bow(f, pv, n=3)  # noqa: E731
    good = [
        ("bow +1 um", dict(form=bow(1.0)), {}),
        ("bow +3 um, tilt 1 deg", dict(form=bow(3.0)), dict(tilt_deg=1.0)),
        ("bow +2 um, tip 12.5 um, tilt 0.5 deg", dict(form=bow(2.0)),
         dict(tip_um=12.5, tilt_deg=0.5)),
        ("bow -3 um, spikes, noise", dict(form=bow(-3.0)),
         dict(spikes=4, spike_um=40.0, noise_um=0.02)),
        ("drift 0.5 um/mm, bow +2 um", dict(form=bow(2.0)),
         dict(drift_um_per_mm=0.5, drift2_um_per_mm2=0.05, noise_um=0.01)),
    ]
    for name, pk, sk in good:
        part = nominal(f, **pk)
        cases["good: " + name] = sc.line_case("good: " + name, "pass", part, f,
                                              f"g{len(cases)}.csv", n=3, **sk)
    k = "good: bow -5 um (domed) along a full row"
    cases[k] = sc.line_case(k, "pass", nominal(f, form=line_bow(f, -5.0)), f, "g5.csv",
                            step_um=1.0, noise_um=0.01)
    base = nominal(f, form=bow(2.0))
    mid = _middle(base, f)
    c = base.caps[mid]
    bad = [
        ("sag -4 um (rim held)", _with_cap(base, mid, ph.bad_cap(c, dsag_um=-4, hold="rim")),
         "sag", (c.x, c.y)),
        ("radius +3 % (sag held)", _with_cap(base, mid, ph.bad_cap(c, r_factor=1.03)),
         "radius", (c.x, c.y)),
        ("bump +20 um 0.1 mm on the apex",
         replace(base, defects=[ph.Defect("bump", c.x, c.y, 20.0, 0.1)]), "bump", (c.x, c.y)),
        ("pit 10 um 50 um wide 0.15 mm off the apex",
         replace(base, defects=[ph.Defect("pit", c.x + 0.15, c.y, -10.0, 0.05)]),
         "pit|dip|depression", (c.x, c.y)),
        ("scratch 3 um deep 20 um wide across the cap",
         replace(base, defects=[ph.Defect("scratch", c.x - 0.1, c.y, -3.0, 0.02, 0.3, 70.0)]),
         "scratch|groove|pit", (c.x, c.y)),
    ]
    for name, part, named, at in bad:
        k = "bad: " + name
        cases[k] = sc.line_case(k, "fail", part, f, f"b{len(cases)}.csv", n=3)
        cases[k].named, cases[k].bad_at = named, at
    (x0, y0), _ = sc.row_line(f, n=3)
    land = [("debris 20 um ball on the land", ph.Defect("debris", x0 + 0.2, y0, 0, 0.02,
                                                         where="land")),
            ("bump +3 um 0.1 mm on the land", ph.Defect("bump", x0 + 0.2, y0, 3.0, 0.1,
                                                         where="land"))]
    for name, dft in land:
        k = "bad: " + name
        part = replace(base, defects=[dft])
        cases[k] = sc.line_case(k, "fail", part, f, f"l{len(cases)}.csv", n=3)
        cases[k].named = "land"
    shrunk = nominal(f, shrink_pct=0.5, about=tuple(np.asarray(f.sites).mean(0)))
    k = "bad: uniform 0.5 % shrinkage, full row"
    cases[k] = sc.line_case(k, "fail", shrunk, f, "s.csv", step_um=1.0)
    cases[k].named = "pitch|position|scale"
    return cases


def map_matrix(f: sc.Facts, px_um=5.0) -> dict[str, sc.Case]:
    """Optical areal maps (X3P) of a 3 x 3 patch: NaN on steep walls (NA 0.42, 25 deg)."""
    box = map_box(f)
    half = ((box[2] - box[0]) / 2, (box[3] - box[1]) / 2)
    centre = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
    opt = dict(box=box, px_um=px_um, accept_deg=25.0, noise_um=0.005)
    cases: dict[str, sc.Case] = {}
    good = [
        ("bow +3 um, tilt 0.5/0.3 deg, spikes",
         ph.bow(3.0, centre, half), dict(tilt_x_deg=0.5, tilt_y_deg=0.3, spikes=20)),
        ("saddle 2 um, tilt 1 deg, a block unmeasured", ph.saddle(2.0, centre, half),
         dict(tilt_x_deg=1.0, blocks=[(10, 10, 40, 60)])),
    ]
    for name, form, sk in good:
        k = "good map: " + name
        cases[k] = sc.map_case(k, "pass", nominal(f, form=form), f, f"m{len(cases)}.x3p",
                               **opt, **sk)
    base = nominal(f, form=ph.bow(-2.0, centre, half))
    i = int(np.argmin(np.hypot(*(f.sites - np.array(centre)).T)))
    c = base.caps[i]
    s3 = np.sqrt(3)
    bad = [
        ("bump +20 um 0.1 mm on an apex", [ph.Defect("bump", c.x, c.y, 20.0, 0.1)], "bump"),
        ("pit 5 um 50 um wide on an apex", [ph.Defect("pit", c.x, c.y, -5.0, 0.05)], "pit"),
        ("bump +5 um 0.1 mm on the land",
         [ph.Defect("bump", c.x + f.pitch_mm / 2, c.y + f.pitch_mm / (2 * s3), 5.0, 0.1,
                    where="land")], "land"),
    ]
    for name, dfts, named in bad:
        k = "bad map: " + name
        cases[k] = sc.map_case(k, "fail", replace(base, defects=dfts), f,
                               f"n{len(cases)}.x3p", **opt)
        cases[k].named = named
        if named != "land":
            cases[k].bad_at = (c.x, c.y)
    k = "bad map: sag +4 um on one dimple"
    cases[k] = sc.map_case(k, "fail", _with_cap(base, i, ph.bad_cap(c, dsag_um=4.0)), f,
                           "d.x3p", **opt)
    cases[k].named, cases[k].bad_at = "sag", (c.x, c.y)
    return cases


# -- random realistic scans (the bench) -------------------------------------------------
def _random_form(rng, pv, centre, half):
    kind = rng.choice(["bow", "cylinder", "saddle"], p=[0.5, 0.3, 0.2])
    if kind == "bow":
        return ph.bow(pv * rng.choice([-1, 1]), centre, half)
    if kind == "cylinder":
        return ph.cylinder(pv * rng.choice([-1, 1]), centre, half, rng.uniform(0, 180))
    return ph.saddle(pv, centre, half)


def _random_defect(rng, part: ph.Part, f: sc.Facts, on: list[int], kind: str):
    """(part, named, bad_at) with one defect of ``kind`` on a cap or the land the scan sees
    (``on``: the caps in view, in order; a line runs through their apexes along x)."""
    i = on[rng.integers(1, len(on) - 1)] if len(on) > 2 else on[0]
    c = part.caps[i]
    at = (c.x, c.y)
    a = c.rim
    if kind in ("shallow", "deep"):
        ds = rng.uniform(3.5, 6.0) * (-1 if kind == "shallow" else 1)
        cap = ph.bad_cap(c, dsag_um=ds, hold=rng.choice(["R", "rim"]), label=kind)
        return _with_cap(part, i, cap), "sag", at
    if kind == "radius":
        cap = ph.bad_cap(c, r_factor=1 + rng.choice([-1, 1]) * rng.uniform(0.025, 0.04),
                         label="radius")
        return _with_cap(part, i, cap), "radius", at
    if kind == "astigmatic":
        cap = replace(c, R2=c.R * rng.uniform(1.04, 1.08), axis_deg=rng.uniform(0, 180),
                      label="astigmatic")
        return _with_cap(part, i, cap), "form|radius|sag", at
    if kind == "displaced":
        cap = replace(c, x=c.x + rng.uniform(10, 15) * 1e-3, label="displaced")
        return _with_cap(part, i, cap), "position|lattice|centre", at
    r = rng.uniform(0, 0.5) * a  # where on the cap (on the line: along x)
    if kind == "bump":
        d = ph.Defect("bump", c.x + r, c.y, rng.uniform(5, 20), rng.uniform(0.05, 0.1))
    elif kind == "pit":
        d = ph.Defect("pit", c.x + r, c.y, -rng.uniform(5, 10), rng.uniform(0.03, 0.06))
    elif kind == "scratch":
        d = ph.Defect("scratch", c.x + r, c.y, -rng.uniform(2, 5), rng.uniform(0.01, 0.03),
                      rng.uniform(0.2, 0.4), rng.uniform(30, 150))
    else:  # land: a bump or debris where the land is widest near this cap
        lx, ly = c.x + f.pitch_mm / 2, c.y + f.pitch_mm / (2 * math.sqrt(3))
        if kind == "land-debris":
            # big enough that an objective sees its top (w sin(acceptance) >= 3 pixels): a
            # smaller ball leaves a pixel or two amid NaN, which no one can tell from a spike
            d = ph.Defect("debris", lx, ly, 0.0, rng.uniform(0.05, 0.08), where="land")
        else:
            d = ph.Defect("bump", lx, ly, rng.uniform(3, 5), 0.1, where="land")
        return replace(part, defects=[d]), "land", None
    return replace(part, defects=[d]), {"bump": "bump", "pit": "pit", "scratch":
                                        "scratch|groove|pit"}[kind], at


#: standard deviation of the random scans' lateral scale error (a calibrated instrument)
LATERAL_SIGMA = 1e-4

LINE_DEFECTS = ["shallow", "deep", "radius", "bump", "pit", "scratch", "shrink"]
MAP_DEFECTS = [*LINE_DEFECTS, "astigmatic", "displaced", "land-bump", "land-debris"]


def random_line(rng, f: sc.Facts, name: str, bad: str | None,
                lateral_err: float | None = None, polarity: str = "substrate") -> sc.Case:
    """A stylus line along a lattice row of a random plate and set-up (``lateral_err``: the
    instrument's scale error in place of the one drawn, the draws staying the same; of a
    substrate's dimples or a master's caps)."""
    rows = len(np.unique(np.round(f.sites[:, 1], 6)))
    row = int(rng.integers(-(rows // 2) + 1, rows // 2))
    n = int(rng.choice([3, 4, 5, 0]))  # 0: the whole row
    pv = rng.uniform(1, 5) if rng.random() < 0.75 else 0.0
    (x0, y0), length = sc.row_line(f, row, n=n or None)
    form = _random_form(rng, pv, (x0 + length / 2, y0 + rng.uniform(-2, 2)),
                        (length / 2, length / 2)) if pv else ph.Form()
    part = nominal(f, polarity, form=form)
    named = at = None
    if bad == "shrink":
        part = nominal(f, polarity, form=form, shrink_pct=rng.uniform(0.5, 1.0),
                       about=tuple(f.sites.mean(0)))
        named, n = "pitch|position|scale", 0
    elif bad:
        on, _, _ = _row_caps(part, f, row, n or None)
        part, named, at = _random_defect(rng, part, f, on, bad)
    kw = dict(tip_um=float(rng.choice([2.0, 12.5])), tilt_deg=rng.uniform(-1, 1),
              noise_um=rng.uniform(0.003, 0.03), spikes=int(rng.integers(0, 6)),
              spike_um=rng.uniform(10, 60), drift_um_per_mm=rng.uniform(-0.3, 0.3),
              lateral_err=rng.normal(0, LATERAL_SIGMA), seed=int(rng.integers(1 << 30)))
    if lateral_err is not None:
        kw["lateral_err"] = lateral_err
    fmt = "dektak" if rng.random() < 0.7 else "text"
    case = sc.line_case(name, "fail" if bad else "pass", part, f, f"{name}.csv", row=row,
                        n=n or None, step_um=float(rng.choice([0.5, 1.0])), fmt=fmt, **kw)
    case.named, case.bad_at = named, at
    case.tags = (f"line {bad or 'good'}", f"bow {pv:.1f} um {form.kind}",
                 f"tilt {kw['tilt_deg']:+.2f} deg", f"tip {kw['tip_um']:g} um", fmt)
    return case


def random_map(rng, f: sc.Facts, name: str, bad: str | None,
               polarity: str = "substrate", lateral_err: float | None = None) -> sc.Case:
    """An optical areal map of a patch of a random plate and set-up (of a substrate's
    dimples, or of a master's caps standing up; ``lateral_err`` as for a line)."""
    box = map_box(f, cols=int(rng.integers(3, 5)), rows=int(rng.integers(3, 5)))
    shift = rng.uniform(-0.5, 0.5, 2) * f.pitch_mm
    box = (box[0] + shift[0], box[1] + shift[1], box[2] + shift[0], box[3] + shift[1])
    centre = ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)
    half = ((box[2] - box[0]) / 2, (box[3] - box[1]) / 2)
    pv = rng.uniform(1, 5) if rng.random() < 0.75 else 0.0
    form = _random_form(rng, pv, centre, half) if pv else ph.Form()
    rot = rng.uniform(-0.05, 0.05)
    part = nominal(f, polarity, form=form, rotate_deg=rot, about=centre)
    named = at = None
    if bad == "shrink":
        part = nominal(f, polarity, form=form, shrink_pct=rng.uniform(0.5, 1.0),
                       about=centre)
        box = (f.field_min[0] - 0.3, f.field_min[1] - 0.3, f.field_max[0] + 0.3,
               f.field_max[1] + 0.3)
        named = "pitch|position|scale"
    elif bad:
        inside = [i for i, c in enumerate(part.caps)
                  if box[0] + c.rim + 0.05 < c.x < box[2] - c.rim - 0.05
                  and box[1] + c.rim + 0.05 < c.y < box[3] - c.rim - 0.05]
        part, named, at = _random_defect(rng, part, f, inside, bad)
    px = float(rng.choice([4.0, 5.0, 6.0]))
    blocks = []
    if not bad and rng.random() < 0.3:
        i0, j0 = rng.integers(0, 100, 2)
        blocks = [(int(i0), int(j0), int(i0 + rng.integers(10, 60)),
                   int(j0 + rng.integers(10, 60)))]
    kw = dict(tilt_x_deg=rng.uniform(-1, 1), tilt_y_deg=rng.uniform(-1, 1),
              noise_um=rng.uniform(0.002, 0.02), spikes=int(rng.integers(0, 40)),
              spike_um=rng.uniform(5, 40), lateral_err=rng.normal(0, LATERAL_SIGMA),
              seed=int(rng.integers(1 << 30)))
    if lateral_err is not None:
        kw["lateral_err"] = lateral_err
    acc = float(rng.uniform(20, 32))
    fmt = "x3p" if rng.random() < 0.8 else "gwyddion"
    case = sc.map_case(name, "fail" if bad else "pass", part, f,
                       f"{name}.{'x3p' if fmt == 'x3p' else 'txt'}", box=box, px_um=px,
                       accept_deg=acc, blocks=blocks, fmt=fmt, **kw)
    case.named, case.bad_at = named, at
    if blocks:
        case.may_be_inconclusive = "an unmeasured block over part of a dimple"
    case.tags = (f"map {bad or 'good'}", f"bow {pv:.1f} um {form.kind}",
                 f"tilt {kw['tilt_x_deg']:+.2f}/{kw['tilt_y_deg']:+.2f} deg",
                 f"NA-angle {acc:.0f} deg", fmt)
    return case
