r"""Registration features on the part: where they go, what they look like, what they need.

Every feature lies in the margin, outside the dimple field, in part coordinates (mm, origin
at the plate's lower-left corner, x right, y up, seen from above; see ``substrate.model.design``).
Three marks stand in an L in the corners, as far apart as the plate allows, and a fourth
("key") mark sits on the left edge just above the corner station, so that no reflection maps
the set onto itself: a part or a mask that is turned over shows at once::

      y
      ^   F3 +--V3x--   text, x scale bar  ...................
      |   V3y                                                :
      |    |                                                 :
      |    |           dimple field                       y scale bar
      |   F4                                                 :
      |   V1y                                              V2y
      |   F1 +--V1x--     (P1 pin hole    P2 pin slot)  --V2x--+ F2
      +--------------------------------------------------------------> x

Marks (``cross`` or ``dot``, of ``fiducial_size_mm``) and the vernier main scales (``vernier_x``,
``vernier_y``: combs of bars, one per axis at each corner station) stand
``fiducial_height_mm`` on a master, and so are recessed on a substrate moulded from it.
Optional pins are a round hole and a slot through the plate on one line, the slot's long axis
along that line (the hole locates, the slot stops the rotation and lets the spacing float).

Each vernier reads the mask's offset at its place along its axis: the part carries the main
scale (``2 VERNIER_HALF + 1`` bars at ``VERNIER_PITCH_MM``), the mask the vernier (as many bars
at ``VERNIER_PITCH_MM - VERNIER_STEP_MM``), abutting it across the interface line. Where
bar ``k`` of the mask continues bar ``k`` of the part, the mask lies ``k * VERNIER_STEP_MM``
(5 um) towards +x (or +y) of its nominal place::

        part bars |   |   |   |   |   |   |   (pitch P, index bar k = 0 longer)
      ---------------------------------------- interface (x_mm, y_mm of the feature)
        mask bars |  |  |  |  |  |  |         (pitch P - r; coincidence at k reads k r)

Clearance rules (``fiducial_size_mm`` = s for marks and verniers, ``pin_diameter_mm`` = d for
pins): a part feature keeps one size from the nearest dimple rim and half a size from the
plate edge; every mask element keeps ``FIELD_GAP_MM`` from every rim and ``PAGE_GAP_MM`` from
the plate outline (the mask page is the plate's bounding box); edge and page distances are
measured against :attr:`Design.plate_outline` (:mod:`registration.rules`). A mark's mask
window (clear radius s, dark frame to 1.5 s) therefore never covers a dimple.

The set adapts to the plate (:func:`fiducial_plan`): the full set above where it fits (the
presets' files are unchanged), otherwise a *reduced* set that is still chiral, the first of
:data:`TIERS` that fits: shorter verniers (+-50 um, +-25 um), then three, two or no
verniers, always F1, F2, F3 and the key F4. A plate that is not an axis rectangle (round,
wafer, polygon, rounded corners) that the corner layout does not fit gets its marks and
verniers from a search of the free zone between field and edge
(:mod:`registration.freezone`). The plan says which set was laid and what was dropped, and
why. Only a plate that holds no chiral set is refused (:class:`~substrate.errors.DesignError`
naming the rule and the smallest plate that holds one, or the margin that would); pins,
asked for explicitly, are refused when they do not fit.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from substrate.errors import DesignError
from substrate.model.design import Design

from . import geometry as _g
from .freezone import FreeMap, search_marks, search_verniers
from .geometry import *  # noqa: F403  (the feature geometry, re-exported)
from .geometry import (
    EDGE_CLEARANCE,
    FEATURE_GAP_MM,
    FRAME_OUTER,
    MASK_LINE_MM,
    PAGE_GAP_MM,
    SLOT_TRAVEL,
    VERNIER_BAR_MM,
    VERNIER_HALF,
    VERNIER_INDEX_MM,
    VERNIER_LABEL_GAP_MM,
    VERNIER_LABEL_HALF_WIDTH_MM,
    VERNIER_LABEL_MM,
    VERNIER_LENGTH_MM,
    VERNIER_PITCH_MM,
    VERNIER_STEP_MM,
    Fiducial,
    extent_bbox,
)
from .panel import panel_fiducials
from .rules import Misfit, check

__all__ = [*_g.__all__, "place_fiducials", "fiducial_plan", "FiducialPlan", "TIERS",
           "fit_margin", "smallest_plate"]

ALL_VERNIERS = ("V1x", "V2x", "V1y", "V3y", "V2y", "V3x")
#: the corner layout's sets, fullest first: (vernier half-range in bars, verniers kept);
#: the first is the full set
TIERS: tuple[tuple[int, tuple[str, ...]], ...] = (
    (VERNIER_HALF, ALL_VERNIERS),
    (10, ALL_VERNIERS),
    (5, ALL_VERNIERS),
    (5, ("V1x", "V1y", "V2y")),
    (5, ("V1x", "V1y")),
    (0, ()),
)
#: margins tried (mm, in this step, up to this many) to tell the user which margin would fit
_MARGIN_STEP_MM = 0.1
_MARGIN_TRIES = 300
#: plate sizes tried (mm, on this grid, at most this much larger) to name the smallest that
#: holds a set
_SIZE_STEP_MM = 0.5
_SIZE_SPAN_MM = 256.0


@dataclass(frozen=True)
class FiducialPlan:
    """The features laid on a design, and what the plate made the layout leave out.

    ``set``: ``"full"`` (the four marks and all six verniers at +-100 um) or ``"reduced"``
    (fewer or shorter verniers); ``layout``:
    ``"corners"`` (the L in the plate's corners) or ``"outline search"`` (the free zone of a
    non-rectangular plate); ``dropped``: ``{"what", "why"}`` of each thing left out or cut
    short."""

    fiducials: list[Fiducial]
    set: str = "full"
    layout: str = "corners"
    dropped: list[dict[str, str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The manifest's note (JSON-ready)."""
        vern = {f.id: f"+-{(f.count - 1) // 2 * VERNIER_STEP_MM * 1e3:g} um"
                for f in self.fiducials if f.kind in _g.VERNIER_KINDS}
        return {"set": self.set, "layout": self.layout,
                "marks": [f.id for f in self.fiducials if f.kind in _g.MARK_KINDS],
                "verniers": vern, "dropped": list(self.dropped)}

    def summary(self) -> str:
        """One console line: the set, its marks and verniers, what was dropped."""
        d = self.to_dict()
        ranges = sorted(set(d["verniers"].values()), key=lambda r: -float(r[2:-3]))
        v = f"{len(d['verniers'])} verniers ({', '.join(ranges)})" if ranges else "no verniers"
        line = f"registration: {self.set} set, {'/'.join(d['marks']) or 'no marks'}, {v}"
        if self.dropped:
            line += "; dropped: " + "; ".join(f"{x['what']} ({x['why']})" for x in self.dropped)
        return line


# -- placement -----------------------------------------------------------------------------
def place_fiducials(design: Design) -> list[Fiducial]:
    """The registration features of ``design``, in part coordinates (see
    :func:`fiducial_plan`, which also says what a reduced set left out).

    Marks ``F1`` (lower left, the origin of the L), ``F2`` (lower right, the x arm), ``F3``
    (upper left, the y arm), ``F4`` (key, left edge); verniers ``V1x V1y V2x V2y V3x V3y``
    (station and axis); pins ``P1`` (hole) and ``P2`` (slot) when ``design.pin_holes``.
    ``fiducial_kind="none"`` gives no marks and no verniers (pins may still exist).

    Raises
    ------
    DesignError
        When the plate (or its margin) cannot hold a chiral set with the clearance rules;
        the message names ``size_mm`` or ``margin_mm``, the rule and a plate size or a
        margin that would work.

    Examples
    --------
    >>> from substrate.model import preset
    >>> [f.id for f in place_fiducials(preset("1.0mm"))]
    ['F1', 'F2', 'F3', 'F4', 'V1x', 'V2x', 'V1y', 'V3y', 'V2y', 'V3x']
    """
    return list(fiducial_plan(design).fiducials)


def fiducial_plan(design: Design) -> FiducialPlan:
    """The fullest registration set the plate holds, and what was dropped and why.

    Examples
    --------
    >>> from substrate.model import preset
    >>> p = fiducial_plan(preset("1.0mm").replace(size_mm=(20.0, 20.0), margin_mm=3.2))
    >>> p.set, p.to_dict()["marks"]
    ('reduced', ['F1', 'F2', 'F3', 'F4'])
    """
    hit = _CACHE.get(id(design))
    if hit is not None and hit[0]() is design:
        return hit[1]
    if design.panel is not None:  # a panel: each part's own, moved (registration/panel.py)
        part = fiducial_plan(design.part)
        return FiducialPlan(panel_fiducials(design, list(part.fiducials)), part.set,
                            part.layout, part.dropped)
    try:
        plan = _plan(design)
    except Misfit as e:
        if e.final:
            raise DesignError(f"{e.what}: {e.rule}") from None
        need = _margin_needed(design) if e.margin else None
        if need is not None:
            raise DesignError(f"margin_mm={design.margin_mm:g} is too small for {e.what}: "
                              f"{e.rule}; margin_mm >= {need:g} would hold them") from None
        if design.keep_outs:  # a larger plate would not move them: name them
            raise DesignError(f"{_plate_is(design)} outside its keep-outs has no room for "
                              f"{e.what}: {e.rule}; move or shrink the keep-outs or use a "
                              "larger plate") from None
        size = smallest_plate(design)  # no margin helps: the plate itself is too small
        hint = (f"; the smallest plate that holds a chiral set (F1-F3 and the key F4) is "
                f"{size}" if size else "; use a larger plate or smaller features")
        raise DesignError(f"{_plate_is(design)} is too small for {e.what}: "
                          f"{e.rule}{hint}") from None
    key = id(design)
    _CACHE[key] = (weakref.ref(design, lambda _: _CACHE.pop(key, None)), plan)
    return plan


#: id(design) -> (a weak reference to it, its plan): a build asks for the plan of one design
#: many times (options check, CAD features, mask, previews), and an outline search takes seconds
_CACHE: dict[int, tuple[weakref.ref, FiducialPlan]] = {}


def _wxh(design: Design) -> str:
    w, h = design.size_mm
    return f"{w:g}x{h:g}"


def _plate_is(design: Design) -> str:
    """The plate as a message names it: ``size_mm=WxH`` or the outline's diameter."""
    spec = design.outline.spec if design.outline is not None else {}
    if "diameter_mm" in spec:
        return f"{spec['shape']} outline diameter_mm={spec['diameter_mm']:g}"
    return f"size_mm={_wxh(design)}"


def _plan(design: Design) -> FiducialPlan:
    """The plan, or :class:`Misfit` with the rule the leanest chiral set breaks."""
    if design.fiducial_kind == "none":
        fids = _pins(design, []) if design.pin_holes else []
        check(design, fids)
        return FiducialPlan(fids)
    misfits: list[Misfit] = []
    for i, (half, keep) in enumerate(TIERS):
        fids = _layout(design, half, keep)
        try:
            check(design, fids)
        except Misfit as e:
            misfits.append(e)
            continue
        return FiducialPlan(fids, "full" if i == 0 else "reduced", "corners",
                            _dropped(i, misfits))
    if not design.plate_outline.is_axis_rectangle or design.keep_outs:
        return _outline_plan(design)  # keep-outs where the corner layout's marks would go
    raise misfits[-1]


def _dropped(tier: int, misfits: list[Misfit]) -> list[dict[str, str]]:
    """What the corner layout's ``TIERS[tier]`` leaves out of the full set, and why: the
    rule the full set broke (for the shorter range) and the rule the last set that still
    had them broke (for verniers left out)."""
    half, keep = TIERS[tier]
    out = []
    if keep and half != VERNIER_HALF:
        out.append({"what": f"vernier range +-{VERNIER_HALF * 5} um -> +-{half * 5} um "
                            f"({2 * half + 1} bars)", "why": str(misfits[0])})
    gone = [v for v in ALL_VERNIERS if v not in keep]
    if gone:
        out.append({"what": "verniers " + " ".join(gone),
                    "why": f"with them, {misfits[-1]}"})
    return out


def _outline_plan(design: Design) -> FiducialPlan:
    """Marks and verniers from the free zone of a non-rectangular plate (:class:`Misfit`
    when the marks do not fit)."""
    fm = FreeMap(design)
    marks = search_marks(design, fm)
    if marks is None:
        raise Misfit(f"fiducial_kind={design.fiducial_kind!r} with fiducial_size_mm="
                     f"{design.fiducial_size_mm:g} (F1-F4)", "the free zone between the field "
                     "and the plate outline has no room for four marks that no reflection "
                     "maps onto themselves, each keeping its clearances", margin=False)
    verniers, dropped = search_verniers(design, fm, marks)
    fids = marks + verniers
    if design.pin_holes:
        pins = _pins(design, fids)
        try:
            check(design, fids + pins)
        except Misfit as e:
            raise Misfit(e.what, f"{e.rule} (pins are laid along the bottom edge of the "
                         "plate's bounding box; on this outline give them as keep-outs and "
                         "leave pin_holes false)", margin=False, final=True) from None
        fids += pins
    full = len(verniers) == len(ALL_VERNIERS) and all(
        f.count == 2 * VERNIER_HALF + 1 for f in verniers)
    return FiducialPlan(fids, "full" if full else "reduced", "outline search", dropped)


def _layout(design: Design, half_bars: int = VERNIER_HALF,
            keep: tuple[str, ...] = ALL_VERNIERS) -> list[Fiducial]:
    """The corner layout with verniers of ``half_bars`` bars each side, only those in
    ``keep``; the full set (the default) is the presets' layout."""
    W, H = design.size_mm
    s = design.fiducial_size_mm
    g = FEATURE_GAP_MM
    out: list[Fiducial] = []
    if design.fiducial_kind != "none":
        kind = design.fiducial_kind
        # corner marks as far out as their mask frame allows (the part mark then keeps more
        # than the edge clearance: FRAME_OUTER s > (1/2 + EDGE_CLEARANCE) s)
        a = max(FRAME_OUTER * s + PAGE_GAP_MM, (0.5 + EDGE_CLEARANCE) * s)
        f1, f2, f3 = (Fiducial("F1", kind, a, a, s), Fiducial("F2", kind, W - a, a, s),
                      Fiducial("F3", kind, a, H - a, s))
        # verniers: the interface line lies bar + index inside the edge clearance; the comb
        # starts past the corner mark's frame and past the other axis' vernier
        bar = VERNIER_LENGTH_MM
        vi = EDGE_CLEARANCE * s + bar + VERNIER_INDEX_MM
        depth = bar + VERNIER_INDEX_MM + VERNIER_LABEL_GAP_MM + VERNIER_LABEL_MM
        count = 2 * half_bars + 1
        half = max(half_bars * VERNIER_PITCH_MM + VERNIER_BAR_MM / 2,
                   half_bars * (VERNIER_PITCH_MM - VERNIER_STEP_MM)
                   + VERNIER_LABEL_HALF_WIDTH_MM)
        length = 2 * half_bars * VERNIER_PITCH_MM + VERNIER_BAR_MM
        c = max(a + FRAME_OUTER * s, vi + depth) + g + half  # comb centre, from the corner

        def vern(id_: str, kind_: str, x: float, y: float, axis: float) -> Fiducial:
            return Fiducial(id_, kind_, x, y, bar, length_mm=length, axis_deg=axis,
                            pitch_mm=VERNIER_PITCH_MM, count=count)

        v1x, v2x = vern("V1x", "vernier_x", c, vi, 90.0), vern("V2x", "vernier_x", W - c, vi, 90.0)
        v3x = vern("V3x", "vernier_x", c, H - vi, 270.0)
        v1y, v3y = vern("V1y", "vernier_y", vi, c, 0.0), vern("V3y", "vernier_y", vi, H - c, 0.0)
        v2y = vern("V2y", "vernier_y", W - vi, c, 180.0)
        # key mark: on the left edge just above V1y (or, without it, a third of the way up
        # from F1, clear of its frame); no reflection maps F1..F4 onto itself
        if "V1y" in keep:
            y4 = c + half + g + FRAME_OUTER * s
        else:
            y4 = max(a + (H - 2 * a) / 3, a + 2 * FRAME_OUTER * s + g)
        f4 = Fiducial("F4", kind, a, y4, s)
        verniers = [v for v in (v1x, v2x, v1y, v3y, v2y, v3x) if v.id in keep]
        out += [f1, f2, f3, f4, *verniers]
    if design.pin_holes:
        out += _pins(design, out)
    return out


def _pins(design: Design, others: list[Fiducial]) -> list[Fiducial]:
    """Hole and slot on the bottom edge, as far apart as the features there allow."""
    W, _ = design.size_mm
    d = design.pin_diameter_mm
    g = FEATURE_GAP_MM + MASK_LINE_MM / 2  # the mask's outline reaches past the hole
    lo, hi = 0.0, W
    for f in others:
        if f.id in ("F1", "V1x"):
            lo = max(lo, extent_bbox(f.mask_extent())[2], extent_bbox(f.part_extent())[2])
        elif f.id in ("F2", "V2x"):
            hi = min(hi, extent_bbox(f.mask_extent())[0], extent_bbox(f.part_extent())[0])
    edge = EDGE_CLEARANCE * d
    y = edge + d / 2
    length = d * (1 + SLOT_TRAVEL)
    hole = Fiducial("P1", "pin_hole", max(lo + g, edge) + d / 2, y, d)
    slot = Fiducial("P2", "pin_slot", min(hi - g, W - edge) - length / 2, y, d,
                    length_mm=length, axis_deg=0.0)
    return [hole, slot]


# -- what would fit ------------------------------------------------------------------------
def _holds(design: Design) -> FiducialPlan | None:
    try:
        return _plan(design)
    except Misfit:
        return None


def _margin_needed(design: Design) -> float | None:
    # an outline search takes a second or more: a plate of another shape tries 4 mm more
    tries = _MARGIN_TRIES if design.plate_outline.is_axis_rectangle else 40
    for i in range(1, tries + 1):
        m = round(design.margin_mm + i * _MARGIN_STEP_MM, 6)
        try:
            trial = design.replace(margin_mm=m)
        except DesignError:
            return None  # the field vanished: no margin works on this plate
        if _holds(trial) is not None:
            return m
    return None


def _resized(design: Design, n: float) -> Design:
    """``design`` on a plate whose shorter side (or diameter) is at least ``n`` mm."""
    spec = design.outline.spec if design.outline is not None else None
    if spec and "diameter_mm" in spec:
        return design.replace(outline={**spec, "diameter_mm": max(n, spec["diameter_mm"])})
    w, h = design.size_mm
    return design.replace(size_mm=(max(w, n), max(h, n)))


def smallest_plate(design: Design) -> str | None:
    """The smallest plate like ``design`` (same margin and features; a rectangle's short
    sides, or a round plate's diameter, grown on a 0.5 mm grid) that holds a chiral set, as
    text (``"12 x 12 mm"``, ``"diameter 30 mm"``), or None within 256 mm more. Steps of 0.5,
    1, 2, ... mm find a plate that holds, then halving finds the smallest (a larger plate
    holds whatever a smaller one does)."""
    w, h = design.size_mm
    base = min(w, h)

    def holds(k: int) -> Design | None:  # the plate k grid steps larger
        try:
            trial = _resized(design, round(base + k * _SIZE_STEP_MM, 6))
        except DesignError:
            return None  # no field yet, or the shape refuses this size
        return trial if _holds(trial) is not None else None

    lo, k, found = 0, 1, None
    while k * _SIZE_STEP_MM <= _SIZE_SPAN_MM:
        found = holds(k)
        if found is not None:
            break
        lo, k = k, 2 * k
    if found is None:
        return None
    hi = k
    while hi - lo > 1:
        mid = (lo + hi) // 2
        t = holds(mid)
        if t is not None:
            hi, found = mid, t
        else:
            lo = mid
    spec = found.outline.spec if found.outline is not None else {}
    if "diameter_mm" in spec:
        return f"diameter {spec['diameter_mm']:g} mm"
    tw, th = found.size_mm
    return f"{tw:g} x {th:g} mm"


def fit_margin(make: Callable[[float | None], Design], largest: float
               ) -> tuple[Design, str | None]:
    """The design ``make(None)`` (its own margin, ``largest``) if it holds the full set;
    otherwise ``make(m)`` with the smallest margin ``m`` (0.1 mm steps, at most ``largest``)
    that holds the fullest set any such margin holds, and a note saying so. ``make``
    raises :class:`DesignError` for a margin that leaves no field.

    This is the coupon rule of ``substrate build --preset P --size WxH`` without
    ``--margin``: a preset's margin (4 mm) is a large-plate value."""
    try:
        base = make(None)
        plan = _holds(base)
        if plan is not None and plan.set == "full":
            return base, None
    except DesignError:
        base, plan = None, None
    best: tuple[tuple[int, int], float, Design, FiducialPlan] | None = None
    steps = round(largest / _MARGIN_STEP_MM)
    for k in range(1, steps + 1):
        m = round(k * _MARGIN_STEP_MM, 6)
        try:
            trial = make(m)
        except DesignError:
            continue
        p = _holds(trial)
        if p is None:
            continue
        rank = (len([f for f in p.fiducials if f.kind in _g.VERNIER_KINDS]),
                min((f.count for f in p.fiducials if f.kind in _g.VERNIER_KINDS), default=0))
        if best is None or rank > best[0]:
            best = (rank, m, trial, p)
    if best is None:  # no margin holds a chiral set: place_fiducials names the rule and a size
        if base is not None:
            return base, None
        for k in range(steps, 0, -1):  # the preset's margin leaves no field: the widest that does
            try:
                return make(round(k * _MARGIN_STEP_MM, 6)), None
            except DesignError:
                continue
        return make(None), None  # raises: not even one dimple fits
    _, m, trial, p = best
    note = (f"margin_mm={largest:g} (the preset's) -> {m:g} on this {_wxh(trial)} mm plate: "
            f"the smallest margin that holds the fullest registration set ({p.set}: "
            f"{len(p.to_dict()['verniers'])} verniers); pass --margin to choose")
    return trial, note
