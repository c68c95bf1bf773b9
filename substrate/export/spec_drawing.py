"""The drawings of the spec sheet's first page, on axes placed in page points:

* :func:`plan_view`: the deliverable face up (part coordinates; mirrored when the master is
  the deliverable), plate outline with its orientation chamfer (a rectangle) or its real
  outline (round, flat, notch, polygon; :mod:`substrate.export.spec_outline`), the field
  outline (dashed) and the keep-outs (tinted, labelled with their positions), the dimple
  field, marks and verniers (distinct symbols) labelled outside the plate, datum line B,
  overall dimensions (a round part: its diameter and flat-to-top height, the flat's length);
* :func:`section_view`: a true-scale section of the master through one cap along a row, with
  d, pitch, land, R, sag and theta dimensioned so that no line crosses a label;
* :func:`lattice_view`: the seven cells around one dimple with the lattice vectors.

Labels are placed from their measured widths (:func:`substrate.export.spec_layout.width_pt`)
in a frame whose scale is known before anything is drawn, so the layout never depends on
matplotlib's autoscaling.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.design import Design
from ..model.polarity import Polarity
from ..model.surface import surface_height
from . import spec_outline
from .spec_layout import MIN_PT, PAGE_PT, reside, spread, width_pt

__all__ = ["plan_view", "section_view", "lattice_view", "elevation_view", "projection_symbol",
           "plan_scale", "section_scale", "section_cap", "MAX_PLAN_CAPS", "add_axes_pt",
           "SECTION_LETTER",
           "PLAN_BOX_PT", "PLAN_PAD_PT"]

#: above this many caps the plan view draws the field outline instead of every cap
MAX_PLAN_CAPS = 12_000
#: label font size in the drawings (pt), the gap kept around labels, and between them (pt)
LABEL_PT = MIN_PT
GAP_PT = 2.5
SPACE_PT = 6.0
#: the plan view's box (width, height, pt) and its margin for labels and dimensions
PLAN_BOX_PT = (290.0, 272.0)
PLAN_PAD_PT = 10.0 + 24.0 + 14.0
#: ISO 5455 scales (paper : part), largest first
_SCALES = (50.0, 20.0, 10.0, 5.0, 2.0, 1.0, 1 / 2, 1 / 5, 1 / 10, 1 / 20, 1 / 50, 1 / 100)
#: the section's letter (A, B and C are the datums)
SECTION_LETTER = "E"
MARK_COLOUR, VERNIER_COLOUR, DATUM_COLOUR = "tab:green", "tab:purple", "tab:blue"


def add_axes_pt(fig, x0: float, y0: float, w: float, h: float):
    """Axes at a rectangle given in page points."""
    W, H = PAGE_PT
    return fig.add_axes((x0 / W, y0 / H, w / W, h / H))


def _text(ax, x, y, s, **kw):
    kw.setdefault("fontsize", LABEL_PT)
    return ax.text(x, y, s, parse_math=False, **kw)


def _standard(fit_pt_per_mm: float) -> tuple[float, str]:
    """The largest ISO 5455 scale not above ``fit`` (pt per mm): (pt per mm, "1:2")."""
    r = fit_pt_per_mm * 25.4 / 72
    k = next((v for v in _SCALES if v <= r * (1 + 1e-9)), _SCALES[-1])
    return k * 72 / 25.4, (f"{k:g}:1" if k >= 1 else f"1:{1 / k:g}")


def plan_scale(design: Design) -> tuple[float, str]:
    """The plan view's scale: (pt per mm, "1:1")."""
    w, h = design.size_mm  # type: ignore[misc]
    return _standard(min((PLAN_BOX_PT[0] - 2 * PLAN_PAD_PT) / w,
                         (PLAN_BOX_PT[1] - 2 * PLAN_PAD_PT) / h))


def section_cap(design: Design) -> int:
    """The cap the section runs through: the one nearest the plate centre."""
    c = design.lattice.centers
    w, h = design.size_mm  # type: ignore[misc]
    return int(np.argmin(np.hypot(c[:, 0] - w / 2, c[:, 1] - h / 2))) if len(c) else 0


def _frame(ax, box_pt: tuple[float, float], data: tuple[float, float, float, float],
           scale: float | None = None) -> float:
    """Fix the limits so that ``data`` (x0, y0, x1, y1) fits the axes box at one scale
    (``scale``, pt per data unit, when given); returns the scale."""
    wpt, hpt = box_pt
    x0, y0, x1, y1 = data
    s = scale or min(wpt / (x1 - x0), hpt / (y1 - y0))
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    ax.set_xlim(cx - wpt / s / 2, cx + wpt / s / 2)
    ax.set_ylim(cy - hpt / s / 2, cy + hpt / s / 2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_autoscale_on(False)
    return s


# -- plan view --------------------------------------------------------------------------------
def _side_of(x: float, y: float, w: float, h: float) -> str:
    d = {"bottom": y, "top": h - y, "left": x, "right": w - x}
    return min(d, key=d.get)  # type: ignore[arg-type]


def _vernier_marker(axis_x: bool):
    from matplotlib.path import Path as MPath

    verts, codes = [], []
    for k in (-2, -1, 0, 1, 2):
        a, b = ((k * 0.4, -1.0), (k * 0.4, 1.0 if k else 1.6))
        if not axis_x:
            a, b = (a[1], a[0]), (b[1], b[0])
        verts += [a, b]
        codes += [MPath.MOVETO, MPath.LINETO]
    return MPath(verts, codes)


def _symbol_pt(feats: list[dict[str, Any]], s: float) -> float:
    """Symbol size (pt): 6 pt, or less where marks lie closer on the drawing, so that no
    two symbols overlap (an A4 sheet at 1:2 puts F1 and V1x 4 pt apart)."""
    if len(feats) < 2:
        return 6.0
    p = np.array([(float(f["x_mm"]), float(f["y_mm"])) for f in feats]) * s
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    d[np.diag_indices(len(p))] = np.inf
    return float(np.clip(0.8 * d.min(), 2.0, 6.0))


def _symbols(ax, feats: list[dict[str, Any]], to_x, s: float) -> None:
    ms = _symbol_pt(feats, s)
    for f in feats:
        x, y = to_x(float(f["x_mm"])), float(f["y_mm"])
        k = f["kind"]
        if k in ("cross", "dot"):
            ax.plot([x], [y], marker="+" if k == "cross" else "o", ms=ms, mew=1.0,
                    color=MARK_COLOUR, mfc="none")
        elif k.startswith("vernier"):
            ax.plot([x], [y], marker=_vernier_marker(k == "vernier_x"), ms=ms + 1, mew=0.7,
                    color=VERNIER_COLOUR, fillstyle="none")
        else:
            ax.plot([x], [y], marker="o" if k == "pin_hole" else "D", ms=ms - 1, mew=0.8,
                    color="0.2", mfc="none")


def _datum_of(f: dict[str, Any], datums: dict[str, Any]) -> str:
    """The datum letter a mark carries (ISO 5459 datum feature symbol), or ''."""
    if datums.get("scheme") == "fiducials":
        return {"F1": "C", "F2": "B"}.get(str(f["id"]), "")
    return ""


def _box_w(letter: str) -> float:
    return width_pt(letter, LABEL_PT) + 5.0


def _datum_box(ax, x_left: float, y_mid: float, letter: str, s: float) -> None:
    """A datum letter in its square frame, left edge ``x_left`` (data units)."""
    bw, bh = _box_w(letter) / s, (LABEL_PT + 3.0) / s
    ax.plot([x_left, x_left + bw, x_left + bw, x_left, x_left],
            [y_mid - bh / 2, y_mid - bh / 2, y_mid + bh / 2, y_mid + bh / 2, y_mid - bh / 2],
            color="k", lw=0.6)
    _text(ax, x_left + bw / 2, y_mid, letter, ha="center", va="center")


def _place_labels(ax, labels: list[tuple], w: float, h: float, s: float,
                  band: float, movable: set[str] | None = None) -> None:
    """Labels (text, x, y, side[, datum letter]) outside the plate on their side, spread
    apart, each with a leader from its feature to the label's near edge; a datum letter
    goes in its frame after the text, with the datum triangle on the feature. Labels of
    ``movable`` texts leave a band too full for the plate (:func:`spec_layout.reside`)."""
    gap, space = GAP_PT / s, SPACE_PT / s
    hh = (LABEL_PT + 3.0) * 1.15 / s  # label height in mm (a datum frame's)
    labels = reside([(lb + ("",))[:5] for lb in labels], movable or set(), gap, w - gap, space,
                    lambda t, dl: (width_pt(t, LABEL_PT) + (_box_w(dl) + GAP_PT if dl else 0.0))
                    / s)
    for side in ("bottom", "top", "left", "right"):
        mine = [lb for lb in labels if lb[3] == side]
        if not mine:
            continue
        along_x = side in ("bottom", "top")
        tw = [width_pt(t, LABEL_PT) / s for t, *_ in mine]
        bw = [(_box_w(dl) / s + gap if dl else 0.0) for *_, dl in mine]
        half = [((a + b) / 2 if along_x else hh / 2) for a, b in zip(tw, bw, strict=True)]
        want = [(x if along_x else y) for _, x, y, _, _ in mine]
        # the left band has no witness lines: its labels may run past the plate's height
        ext = 24.0 / s if side == "left" else 0.0
        pos = spread(list(zip(want, half, strict=True)), gap - ext,
                      (w if along_x else h) - gap + ext, space)
        for (t, x, y, _, dl), p, a, b in zip(mine, pos, tw, bw, strict=True):
            if side in ("bottom", "top"):
                left = p - (a + b) / 2
                ty = -band if side == "bottom" else h + band
                va = "top" if side == "bottom" else "bottom"
                _text(ax, left, ty, t, ha="left", va=va)
                mid = ty - hh / 2.3 if side == "bottom" else ty + hh / 2.3
                end = (p, ty + gap / 2 if side == "bottom" else ty - gap / 2)
                box_x = left + a + gap
            elif side == "left":
                right = -band
                _text(ax, right - b, p, t, ha="right", va="center")
                mid, end, box_x = p, (right + gap / 2, p), right - b + gap
            else:
                left = w + band
                _text(ax, left, p, t, ha="left", va="center")
                mid, end, box_x = p, (left - gap / 2, p), left + a + gap
            if dl:
                _datum_box(ax, box_x, mid, dl, s)
                ax.plot([x], [y], marker="^", ms=3.5, color="k", mew=0)
            ax.plot([x, end[0]], [y, end[1]], color="0.55", lw=0.35)


def _dimension(ax, p0, p1, text: str, s: float, *, vertical: bool = False) -> None:
    """A dimension line with arrows and its value beside it (outside the line)."""
    ax.annotate("", xy=p1, xytext=p0, arrowprops=dict(arrowstyle="<|-|>", lw=0.6, color="k",
                                                      shrinkA=0, shrinkB=0, mutation_scale=5))
    mx, my = (p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2
    g = GAP_PT / s
    if vertical:
        _text(ax, mx + g, my, text, ha="left", va="center", rotation=90)
    else:
        _text(ax, mx, my - g, text, ha="center", va="top")


def _outline(design: Design, chamfer: float, to_x) -> np.ndarray:
    w, h = design.size_mm  # type: ignore[misc]
    c = min(chamfer, 0.45 * min(w, h))
    pts = [(0, 0), (w, 0), (w, h - c), (w - c, h), (0, h)] if c > 0 else [(0, 0), (w, 0),
                                                                          (w, h), (0, h)]
    return np.array([(to_x(x), y) for x, y in pts] + [(to_x(pts[0][0]), pts[0][1])])


def _field_fill(ax, design: Design, c: np.ndarray) -> None:
    """Too many caps to draw: the area they cover, filled (a clipped field as its shape,
    keep-outs left open), from a raster of the sites at one pitch."""
    p = design.pitch_mm
    lo = c.min(axis=0) - p
    n = np.ceil((c.max(axis=0) + p - lo) / p * 2).astype(int) + 1
    occ = np.zeros((n[1], n[0]))
    ij = np.rint((c - lo) / (p / 2)).astype(int)
    occ[ij[:, 1], ij[:, 0]] = 1.0
    from scipy.ndimage import binary_closing

    occ = binary_closing(occ, np.ones((5, 5)), border_value=0).astype(float)
    xs, ys = lo[0] + np.arange(n[0]) * p / 2, lo[1] + np.arange(n[1]) * p / 2
    ax.contourf(xs, ys, occ, levels=[0.5, 1.5], colors=["0.85"], antialiased=False)


def _outline_labels(ax, design: Design, to_x, mirrored: bool) -> list:
    """Draw the real plate outline, the field outline (dashed) and the keep-outs (tinted);
    return the labels of the flat or notch and of each keep-out."""
    w, h = design.size_mm  # type: ignore[misc]
    tol = max(1e-3, 2e-4 * max(w, h))
    o = design.plate_outline
    ol = spec_outline.ring(o, to_x, tol)
    ax.plot(ol[:, 0], ol[:, 1], color="k", lw=1.0)
    if design.field_outline is not None:
        fo = spec_outline.ring(design.field_outline, to_x, tol)
        ax.plot(fo[:, 0], fo[:, 1], color=DATUM_COLOUR, lw=0.5, ls="--")
    labels = []
    feat = spec_outline.flat_of(o)
    if feat:
        what = (f"flat {feat[1]:.4g} mm" if feat[0] == "flat"
                else f"notch 90\u00b0, {feat[1]:g} mm deep")
        if o.kind is not None and o.kind.standard:
            what = f"{o.kind.standard} " + what
        labels.append((what, to_x(feat[2][0]), feat[2][1], "bottom"))
    for j, k in enumerate(design.keep_outs, 1):
        ring = spec_outline.ring(k, to_x, tol)
        ax.fill(ring[:, 0], ring[:, 1], color="#f4d6d6", lw=0)
        ax.plot(ring[:, 0], ring[:, 1], color="tab:red", lw=0.5)
        x0, y0, x1, y1 = k.bbox
        x, y = to_x((x0 + x1) / 2), (y0 + y1) / 2
        # above or below the plate: the side bands hold only short labels beside the
        # dimensions
        labels.append((spec_outline.keep_out_label(j, k), x, y,
                       "top" if y >= h / 2 else "bottom"))
    return labels


def _round_dimensions(ax, design: Design, s: float, band_pt: float) -> None:
    """A round part or wafer: its diameter below, the flat-to-top height on the right."""
    w, h = design.size_mm  # type: ignore[misc]
    _, y0, _, y1 = design.plate_outline.bbox
    yd = -(band_pt + LABEL_PT * 1.3 + 8.0) / s
    for x in (0.0, w):
        ax.plot([x, x], [h / 2, yd - 3.0 / s], color="0.4", lw=0.3)
    _dimension(ax, (0, yd), (w, yd), f"\u00d8 {w:g} mm", s)
    xd = w + (band_pt + 24.0) / s
    for y in (y0, y1):
        ax.plot([w / 2, xd + 3.0 / s], [y, y], color="0.4", lw=0.3)
    _dimension(ax, (xd, y0), (xd, y1), f"H = {y1 - y0:.4g} mm", s, vertical=True)


def _edge_datums(design: Design, to_x) -> list[tuple]:
    """Datum feature symbols of the edge scheme: B on the bottom edge (or the flat), C on
    the left edge (a round part: its tangent)."""
    w, h = design.size_mm  # type: ignore[misc]
    feat = spec_outline.flat_of(design.plate_outline)
    yb = feat[2][1] if feat and feat[0] == "flat" else 0.0
    xb = feat[2][0] + 0.3 * feat[1] if feat and feat[0] == "flat" else 0.7 * w
    xc = 0.0
    yc = h / 2 if spec_outline.is_round(design.plate_outline) else 0.7 * h
    return [("", to_x(xb), yb, "bottom", "B"), ("", to_x(xc), yc,
                                                "left" if to_x(xc) < w / 2 else "right", "C")]


def _section_line(ax, design: Design, to_x, s: float, w: float) -> list[tuple]:
    """The section's cutting plane: a chain line along the row through the section cap,
    thick at its ends (ISO 128), lettered at both ends outside the plate."""
    c = design.lattice.centers
    if not len(c):
        return []
    y = float(c[section_cap(design)][1])
    over = 4.0 / s
    ax.plot([-over, w + over], [y, y], color="k", lw=0.4, ls=(0, (8, 2, 1, 2)))
    for x0, x1 in ((-over, 4.0 / s), (w - 4.0 / s, w + over)):
        ax.plot([x0, x1], [y, y], color="k", lw=1.4, solid_capstyle="butt")
    for xe in (-over + 1.0 / s, w + over - 1.0 / s):  # the arrows: looking along +y
        ax.annotate("", xy=(xe, y + 7.0 / s), xytext=(xe, y), arrowprops=dict(
            arrowstyle="-|>", lw=0.6, color="k", shrinkA=0, shrinkB=0, mutation_scale=5))
    return [(SECTION_LETTER, -over, y, "left"), (SECTION_LETTER, w + over, y, "right")]


def _origin(ax, to_x, s: float, w: float, side: str = "bottom") -> list[tuple]:
    """The part origin O and its axes x, y (arrows along the plate's edges)."""
    x0 = to_x(0.0)
    sx = 1.0 if x0 < w / 2 else -1.0
    L = 16.0 / s
    for dx, dy in ((sx * L, 0.0), (0.0, L)):
        ax.annotate("", xy=(x0 + dx, dy), xytext=(x0, 0.0), arrowprops=dict(
            arrowstyle="-|>", lw=1.0, color="tab:red", shrinkA=0, shrinkB=0,
            mutation_scale=6))
    ax.plot([x0], [0.0], marker="o", ms=4, mfc="white", mec="tab:red", mew=0.8)
    g = GAP_PT / s  # the axis letters at the arrow tips, inside the plate's corner
    _text(ax, x0 + sx * (L + g), g, "x", color="tab:red", ha="left" if sx > 0 else "right",
          va="bottom")
    _text(ax, x0 + sx * g, L + g, "y", color="tab:red", ha="left" if sx > 0 else "right",
          va="bottom")
    return [("O (0, 0)", x0, 0.0, side)]


def plan_view(fig, box: tuple[float, float, float, float], design: Design,
              fiducials: list[dict[str, Any]], order: dict[str, Any],
              drawing: dict[str, Any] | None = None) -> float:
    """The deliverable face up in its frame, labelled and dimensioned, in ``box`` (pt), at
    the ISO 5455 scale of :func:`plan_scale`; returns that scale (pt per mm)."""
    from matplotlib.collections import EllipseCollection

    w, h = design.size_mm  # type: ignore[misc]
    mirrored = order["values"]["deliverable"] == "master"
    to_x = (lambda x: w - x) if mirrored else (lambda x: x)  # noqa: E731
    band_pt = 10.0
    ax = add_axes_pt(fig, *box)
    ax.axis("off")
    s, _ = plan_scale(design)
    _frame(ax, (box[2], box[3]), (0.0, 0.0, w, h), scale=s)
    plain = spec_outline.is_rectangle(design)
    if plain:
        ol = _outline(design, order["values"]["orientation_chamfer_mm"], to_x)
        ax.plot(ol[:, 0], ol[:, 1], color="k", lw=1.0)
    c = design.lattice.centers.copy()
    c[:, 0] = [to_x(x) for x in c[:, 0]]
    d = design.dimple_diameter_mm
    if 0 < len(c) <= MAX_PLAN_CAPS:
        ax.add_collection(EllipseCollection(
            np.full(len(c), d), np.full(len(c), d), np.zeros(len(c)), units="xy",
            offsets=c, offset_transform=ax.transData, facecolors="0.82",
            edgecolors="0.5", linewidths=0.12))
    fe = design.derived().get("field_extent_mm")
    if fe and len(c) > MAX_PLAN_CAPS and not design.clipped:
        xs = sorted((to_x(fe["x_min"]), to_x(fe["x_max"])))
        ax.fill([xs[0], xs[1], xs[1], xs[0]], [fe["y_min"]] * 2 + [fe["y_max"]] * 2,
                color="0.85", lw=0)
    elif len(c) > MAX_PLAN_CAPS:
        _field_fill(ax, design, c)
    outline_labels = [] if plain and not design.clipped else _outline_labels(
        ax, design, to_x, mirrored)
    dat = order["datums"]
    if dat["scheme"] == "fiducials":
        (x1, y1), (x2, y2) = dat["b_line_part_mm"]
        ax.plot([to_x(x1), to_x(x2)], [y1, y2], color=DATUM_COLOUR, lw=0.6, ls="-.")
    _symbols(ax, fiducials, to_x, s)
    # a panel labels its own marks; the parts' marks are listed in the fiducial table
    named = [f for f in fiducials if "." not in str(f["id"])] if len(fiducials) > 24 \
        else fiducials
    labels = [(str(f["id"]), to_x(float(f["x_mm"])), float(f["y_mm"]),
               _side_of(to_x(float(f["x_mm"])), float(f["y_mm"]), w, h), _datum_of(f, dat))
              for f in named]
    if dat["scheme"] != "fiducials":
        labels += _edge_datums(design, to_x)
    ch = order["values"]["orientation_chamfer_mm"]
    if ch > 0 and plain:
        labels.append((f"orientation chamfer {ch:g} mm", to_x(w - ch / 2), h - ch / 4, "top"))
    labels += _section_line(ax, design, to_x, s, w) + _origin(
        ax, to_x, s, w, "bottom" if plain else ("left" if to_x(0.0) < w / 2 else "right"))
    _place_labels(ax, labels + outline_labels, w, h, s, band_pt / s,
                  movable={str(f["id"]) for f in named})
    if spec_outline.flat_of(design.plate_outline) or spec_outline.is_round(design.plate_outline):
        _round_dimensions(ax, design, s, band_pt)
        return s
    yd = -(band_pt + LABEL_PT * 1.3 + 8.0) / s
    for x in (0.0, w):
        ax.plot([x, x], [0, yd - 3.0 / s], color="0.4", lw=0.3)
    _dimension(ax, (0, yd), (w, yd), f"W = {w:g} mm", s)
    xd = w + (band_pt + 24.0) / s
    for y in (0.0, h):
        ax.plot([w, xd + 3.0 / s], [y, y], color="0.4", lw=0.3)
    _dimension(ax, (xd, 0), (xd, h), f"H = {h:g} mm", s, vertical=True)
    return s


def elevation_view(fig, box: tuple[float, float, float, float], design: Design,
                   order: dict[str, Any], s: float, drawing: dict[str, Any] | None = None
                   ) -> None:
    """The front view under the plan (third angle), at the plan's scale along x: the
    plate's thickness dimensioned, datum A (the back face) and its flatness."""
    w, _ = design.size_mm  # type: ignore[misc]
    t = design.base_thickness_mm
    val = order["values"]
    ax = add_axes_pt(fig, *box)
    ax.axis("off")
    cx = w / 2
    ax.set_xlim(cx - box[2] / s / 2, cx + box[2] / s / 2)
    ax.set_ylim(0, box[3])
    t_pt = min(max(t * s, 4.0), 12.0)
    top = box[3] - 12.0
    bot = top - t_pt
    x0, x1 = 0.0, w
    ax.fill([x0, x1, x1, x0], [bot, bot, top, top], color="0.9", lw=0)
    ax.plot([x0, x1, x1, x0, x0], [bot, bot, top, top, bot], color="k", lw=0.9)
    note = "" if abs(t_pt - t * s) < 1e-6 else ", thickness not to scale"
    _text(ax, x0, box[3] - 1.0, f"Front view (from -y){note}", va="top")
    xd = w + 34.0 / s
    for y in (bot, top):
        ax.plot([x1, xd + 3.0 / s], [y, y], color="0.4", lw=0.3)
    for y0, y1 in ((bot - 8.0, bot), (top + 8.0, top)):
        ax.annotate("", xy=(xd, y1), xytext=(xd, y0), arrowprops=dict(
            arrowstyle="-|>", lw=0.6, color="k", shrinkA=0, shrinkB=0, mutation_scale=5))
    ax.plot([xd, xd], [bot, top], color="k", lw=0.6)
    _text(ax, xd + 5.0 / s, (bot + top) / 2, f"t = {t:g} \u00b1 {val['thickness_tol_mm']:g}",
          ha="left", va="center")
    xa = 0.25 * w
    ax.plot([xa], [bot], marker="^", ms=4, color="k", mew=0)
    ax.plot([xa, xa], [bot, bot - 4.0], color="k", lw=0.5)
    bw = width_pt("A", LABEL_PT) + 5.0
    yb = bot - 4.0 - (LABEL_PT + 3.0) / 2
    ax.plot([xa - bw / 2 / s, xa + bw / 2 / s, xa + bw / 2 / s, xa - bw / 2 / s,
             xa - bw / 2 / s], [yb - 5.0, yb - 5.0, yb + 5.0, yb + 5.0, yb - 5.0],
            color="k", lw=0.6)
    _text(ax, xa, yb, "A", ha="center", va="center")
    cells = ["\u23e5", f"{val['flatness_um'] / 1000:g}"]
    xf = xa + bw / 2 / s + 10.0 / s
    for txt in cells:  # the flatness frame of A, ISO 1101
        cw = width_pt(txt, LABEL_PT) + 6.0
        ax.plot([xf, xf + cw / s, xf + cw / s, xf, xf], [yb - 5.0, yb - 5.0, yb + 5.0,
                                                         yb + 5.0, yb - 5.0], color="k",
                lw=0.6)
        _text(ax, xf + cw / 2 / s, yb, txt, ha="center", va="center")
        xf += cw / s


def projection_symbol(ax, x: float, y: float, size: float) -> None:
    """The ISO 5456-2 third-angle symbol at (x, y) (its centre, in the axes' points): the
    truncated cone's view on the left, its end view (two circles) on the right."""
    from matplotlib.patches import Circle

    r1, r0 = size / 2, size / 4
    xl, xr = x - 1.6 * size, x - 0.4 * size
    ax.plot([xl, xr, xr, xl, xl], [y - r0, y - r1, y + r1, y + r0, y - r0], color="k",
            lw=0.6)
    ax.plot([xl - 2, xr + 2], [y, y], color="k", lw=0.3, ls=(0, (4, 1, 1, 1)))
    xc = x + 0.8 * size
    for r in (r1, r0):
        ax.add_patch(Circle((xc, y), r, fill=False, color="k", lw=0.6))
    ax.plot([xc - r1 - 2, xc + r1 + 2], [y, y], color="k", lw=0.3, ls=(0, (4, 1, 1, 1)))
    ax.plot([xc, xc], [y - r1 - 2, y + r1 + 2], color="k", lw=0.3, ls=(0, (4, 1, 1, 1)))


# -- section --------------------------------------------------------------------------------
def _section_extent(design: Design) -> tuple[float, float, float, float]:
    p, r_s, sag = design.pitch_mm, design.cap.radius_mm, design.cap.sag_mm
    zc = sag - r_s
    return (-1.55 * p, zc - 0.15 * r_s, 1.55 * p, sag + 0.58 * p)


def section_scale(design: Design, box_pt: tuple[float, float]) -> tuple[float, str]:
    """The section's scale in a box of ``box_pt`` (w, h): (pt per mm, "21.5:1")."""
    x0, y0, x1, y1 = _section_extent(design)
    s = min(box_pt[0] / (x1 - x0), box_pt[1] / (y1 - y0))
    k = float(f"{s * 25.4 / 72:.3g}")  # a stated scale, true shape (no ISO 5455 step: the
    return k * 72 / 25.4, f"{k:g}:1"   # section's labels need the room)


def _hdim(ax, x0, x1, z, text, s):
    ax.annotate("", xy=(x1, z), xytext=(x0, z), arrowprops=dict(
        arrowstyle="<|-|>", lw=0.6, color="k", shrinkA=0, shrinkB=0, mutation_scale=5))
    _text(ax, (x0 + x1) / 2, z + GAP_PT / s, text, ha="center", va="bottom")


def section_view(fig, box: tuple[float, float, float, float], design: Design,
                 drawing: dict[str, Any] | None = None) -> None:
    """True-scale section of the master through the cap nearest the plate centre (the
    plan's section line), at an ISO 5455 scale."""
    from matplotlib.patches import Arc

    cap = design.cap
    p, d, r_s, sag = design.pitch_mm, design.dimple_diameter_mm, cap.radius_mm, cap.sag_mm
    rim = d / 2
    t = design.base_thickness_mm
    half = math.radians(design.subtended_angle_deg) / 2
    c = design.lattice.centers
    w, h = design.size_mm  # type: ignore[misc]
    k = section_cap(design)
    centre = c[k] if len(c) else np.array([w / 2, h / 2])
    u = np.linspace(-1.55 * p, 1.55 * p, 1601)
    pts = centre[None, :] + u[:, None] * design.lattice.directions()[0][None, :]
    z = surface_height(design, pts[:, 0], pts[:, 1], Polarity.MASTER) - t
    zc = sag - r_s
    below = zc - 0.15 * r_s
    ax = add_axes_pt(fig, *box)
    top2 = sag + 0.42 * p
    ext = _section_extent(design)
    s = _frame(ax, (box[2], box[3]), ext, scale=section_scale(design, box[2:])[0])
    ax.fill_between(u, z, below, color="0.9", lw=0)
    ax.plot(u, z, color="black", lw=1.0)
    ax.axhline(0, color="0.5", lw=0.4, ls=":")
    for sgn in (-1, 1):  # the subtended angle: rays from the sphere centre to the rims
        ax.plot([0, sgn * rim], [zc, 0], color="tab:red", lw=0.6, ls="--")
    ax.add_patch(Arc((0, zc), 0.5 * r_s, 0.5 * r_s, theta1=90 - math.degrees(half),
                     theta2=90 + math.degrees(half), color="tab:red", lw=0.8))
    ax.plot([0], [zc], "+", color="tab:red", ms=5)
    _text(ax, 0, zc + 0.62 * (-zc), f"\u03b8 = {design.subtended_angle_deg:g}\u00b0",
          color="tab:red", ha="center", va="center")
    _text(ax, -rim / 2 - 3 * GAP_PT / s, zc / 2, f"R = {r_s:.4f} mm", color="tab:red",
          ha="right", va="center")
    # d over the cap, pitch from its left rim to the next left rim, sag on the right cap
    top = sag + 0.14 * p
    for x in (-rim, rim):
        ax.plot([x, x], [0, top + 0.03 * p], color="0.5", lw=0.4)
    _hdim(ax, -rim, rim, top, f"d = {d:g} mm", s)
    ax.plot([p - rim, p - rim], [0, top2 + 0.03 * p], color="0.5", lw=0.4)
    ax.plot([-rim, -rim], [top + 0.03 * p, top2 + 0.03 * p], color="0.5", lw=0.4)
    _hdim(ax, -rim, p - rim, top2, f"pitch p = {p:g} mm", s)
    ax.annotate("", xy=(p, sag), xytext=(p, 0), arrowprops=dict(
        arrowstyle="<|-|>", lw=0.6, color="k", shrinkA=0, shrinkB=0, mutation_scale=5))
    _text(ax, p + 2 * GAP_PT / s, sag + 3 * GAP_PT / s, f"sag h\n{sag * 1e3:.1f} um", ha="left",
          va="bottom", linespacing=1.3)
    land = design.land_mm
    if land > 0:
        ax.annotate("", xy=(rim + land / 2, 0.0), xytext=(rim + 0.04 * p, -0.28 * r_s),
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.3", shrinkA=0, shrinkB=0))
        _text(ax, rim + 0.04 * p, -0.28 * r_s - GAP_PT / s, f"land = {land * 1e3:.4g} um",
              ha="left", va="top")
    ax.set_xlabel("along a row (mm)", fontsize=MIN_PT)
    ax.set_ylabel("z above the plate top (mm)", fontsize=MIN_PT)
    ax.tick_params(labelsize=MIN_PT, length=2)
    for k, sp in ax.spines.items():
        sp.set_linewidth(0.4)
        sp.set_visible(k in ("left", "bottom"))


# -- lattice --------------------------------------------------------------------------------
def lattice_view(fig, box: tuple[float, float, float, float], design: Design) -> None:
    """The seven cells around one dimple and the lattice vectors a and b."""
    from matplotlib.patches import Circle

    ax = add_axes_pt(fig, *box)
    ax.axis("off")
    p, r = design.pitch_mm, design.dimple_diameter_mm / 2
    a, b = design.lattice.basis
    s = _frame(ax, (box[2], box[3]), (-1.9 * p, -1.9 * p, 1.9 * p, 1.9 * p))
    for v in [(0.0, 0.0)] + [tuple(x) for x in design.lattice.directions() * p]:
        ax.add_patch(Circle(v, r, fc="0.88", ec="0.5", lw=0.3))
    for vec, name in ((a, "a"), (b, "b")):
        ax.annotate("", xy=tuple(vec), xytext=(0, 0), arrowprops=dict(
            arrowstyle="-|>", lw=0.9, color="tab:red", shrinkA=0, shrinkB=0, mutation_scale=6))
        nrm = np.array([-vec[1], vec[0]]) / np.hypot(*vec)
        q = vec * 0.55 + nrm * (-1 if name == "a" else 1) * (LABEL_PT + GAP_PT) / s
        _text(ax, q[0], q[1], name, color="tab:red", ha="center", va="center", fontsize=7)
