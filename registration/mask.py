"""The mask's registration artwork and its fiducial table.

The page is the plate: ``size_mm`` wide and high, so a film cut along the printed outline
lies on the part edge to edge, and part coordinates are page coordinates before mirror and
scale. Everything this module draws lies in the margin and keeps ``FIELD_GAP_MM`` from every
dimple rim, so the image printed over the dimples is never covered:

* a window over each mark (clear to ``s``, a dark frame to ``1.5 s``) with a cross-hair whose
  four pointers stop short of the mark, so the mark is centred between them;
* the vernier half of each part comb (41 bars at 0.195 mm, labels in um, see
  ``registration.fiducials``), read as mask minus part along +x / +y;
* a read-out line: rotation from the two verniers farthest apart along each axis
  (``V1y``-``V2y`` and ``V1x``-``V3x``), and the scale from the others;
* two orthogonal scale bars meeting at the upper-right corner, as long as the edge allows
  (1 mm ticks), and the print line: design, polarity, mirror mode, printer scale and
  "PRINT AT 100 % / ACTUAL SIZE";
* pin hole and slot outlines (when the design has pins), the plate outline, and optionally
  the dimple lattice (a centre dot or the rim circle of each dimple).

Mirror modes: toner side *down* (on the dimples, no parallax) draws the artwork mirrored in
x about the sheet centre, text included, so it reads right through the film; toner side *up*
draws it as seen. ``scale_x``/``scale_y`` are the printer's measured factors (printed /
drawn, see ``substrate calibration``): the artwork is drawn ``1/scale`` about the sheet centre.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Literal, get_args

from substrate.errors import OptionError
from substrate.model.design import Design
from substrate.model.polarity import Polarity

from .artwork import (
    Artwork,
    Layer,
    PageTransform,
    Piece,
    rect_piece,
    ring_piece,
    text_pieces,
    text_size,
)
from .fiducials import (
    FEATURE_GAP_MM,
    FIELD_GAP_MM,
    FRAME_INNER,
    FRAME_OUTER,
    MARK_KINDS,
    MASK_LINE_MM,
    PAGE_GAP_MM,
    VERNIER_BAR_MM,
    VERNIER_INDEX_MM,
    VERNIER_KINDS,
    VERNIER_LABEL_EVERY,
    VERNIER_LABEL_GAP_MM,
    VERNIER_LABEL_MM,
    VERNIER_STEP_MM,
    Fiducial,
    Stadium,
    extent_bbox,
    local_box,
    outline,
    place_fiducials,
    stadium_polygon,
)
from .mask_fit import band_inside, outline_ring, text_box

log = logging.getLogger(__name__)

__all__ = ["MaskOptions", "TonerSide", "LatticeMode", "artwork_meta", "mask_artwork",
           "fiducials_csv", "TONER_SIDES", "LATTICE_MODES",
           "MAX_SCALE_ERROR", "check_mask_options", "CSV_COLUMNS", "mark_pieces",
           "page_transform", "mask_text"]

#: which side of the film the toner is on: "down" (on the dimples, the artwork mirrored)
#: or "up" (drawn as seen)
TonerSide = Literal["down", "up"]
TONER_SIDES: tuple[TonerSide, ...] = get_args(TonerSide)
#: the artwork's extra layer: nothing, a dot at each dimple centre, or each rim circle
LatticeMode = Literal["none", "dots", "rims"]
LATTICE_MODES: tuple[LatticeMode, ...] = get_args(LatticeMode)
#: printer factors further than this from 1 are refused (printers are off 0.1 to 0.5 %)
MAX_SCALE_ERROR = 0.05
CSV_COLUMNS = ("id", "kind", "size_mm", "part_x_mm", "part_y_mm", "mask_x_mm", "mask_y_mm")

LINE_MM = MASK_LINE_MM
#: cross-hair pointers run from this radius (x mark size) to the frame; the mark ends at 0.5
POINTER_FROM = 0.6
#: circles of the artwork as polygons within this chordal tolerance (mm)
CIRCLE_TOL_MM = 2e-4
#: printed outline of the plate (mm, inside the page edge)
BORDER_MM = 0.03
#: scale bars: baseline centre from the page edge, widths, tick lengths at 1/5/10 mm (mm)
BAR_EDGE_MM = 0.3
BAR_LINE_MM = 0.08
TICK_LINE_MM = 0.05
TICKS_MM = (0.25, 0.4, 0.55)
BAR_LABEL_MM = 0.35
#: a bar shorter than this is left out (mm)
MIN_BAR_MM = 10
#: print line cap height: at most, at least (mm), and line pitch in cap heights
TEXT_MM = 0.5
TEXT_MIN_MM = 0.2
TEXT_PITCH = 1.6
#: lattice layer: centre dot diameter in dimple diameters (two 32-per-dimple samples)
LATTICE_DOT = 1 / 16


def mark_pieces(f: Fiducial) -> list[Piece]:
    """Window over a mark: dark frame ring, clear inside, four pointers towards the centre."""
    s, x, y = f.size_mm, f.x_mm, f.y_mm
    ring = ring_piece(x, y, FRAME_OUTER * s, FRAME_INNER * s, CIRCLE_TOL_MM)
    a, b, w = POINTER_FROM * s, FRAME_INNER * s + LINE_MM, LINE_MM / 2
    return [ring, rect_piece(x + a, y - w, x + b, y + w), rect_piece(x - b, y - w, x - a, y + w),
            rect_piece(x - w, y + a, x + w, y + b), rect_piece(x - w, y - b, x + w, y - a)]


def _vernier_pieces(f: Fiducial) -> tuple[list[Piece], list[Piece]]:
    """Mask bars (pitch P - step) beyond the interface, and their labels in um."""
    u, v = f.frame()
    bars, labels = [], []
    k0 = (f.count - 1) // 2
    for k, p in zip(range(-k0, k0 + 1), f.bar_positions(mask=True), strict=True):
        major = k % VERNIER_LABEL_EVERY == 0
        depth = f.size_mm + (VERNIER_INDEX_MM if major else 0.0)
        bar = (p - VERNIER_BAR_MM / 2, p + VERNIER_BAR_MM / 2)
        bars.append(rect_piece(*local_box(f.xy, u, v, bar, (0.0, depth))))
        if major or abs(k) == k0:  # a short comb (a coupon's) is labelled at its ends too
            um = round(k * VERNIER_STEP_MM * 1e3)
            c = f.xy + p * u + v * (f.size_mm + VERNIER_INDEX_MM + VERNIER_LABEL_GAP_MM
                                    + VERNIER_LABEL_MM / 2)
            labels += text_pieces(f"{um:+d}" if um else "0", VERNIER_LABEL_MM, *c,
                                  angle_deg=0.0 if f.kind == "vernier_x" else 90.0)
    return bars, labels


def _stadium_ring(st: Stadium, r_out: float, r_in: float) -> Piece:
    outer = stadium_polygon(st._replace(r=r_out), CIRCLE_TOL_MM)
    inner = stadium_polygon(st._replace(r=r_in), CIRCLE_TOL_MM)[::-1]
    return Piece(outer, (inner,))


def _pin_pieces(f: Fiducial) -> list[Piece]:
    """Outline of a pin hole or slot (to punch the film) and a cross at its centre."""
    r, w = f.size_mm / 2, LINE_MM / 2
    (shape,) = outline(f)
    if f.kind == "pin_hole":
        ring = ring_piece(f.x_mm, f.y_mm, r + w, r - w, CIRCLE_TOL_MM)
    else:
        ring = _stadium_ring(shape, r + w, r - w)
    x, y = f.x_mm, f.y_mm
    return [ring, rect_piece(x - r / 2, y - w, x + r / 2, y + w),
            rect_piece(x - w, y - r / 2, x + w, y + r / 2)]


def _field_box(design: Design) -> tuple[float, float, float, float]:
    design.require_dimples()
    c = design.lattice.centers
    r = design.cap.rim_radius_mm
    lo, hi = c.min(axis=0) - r, c.max(axis=0) + r
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def _bar_pieces(length: int, corner: float, edge_line: float, horizontal: bool,
                inward: float) -> tuple[list[Piece], list[Piece]]:
    """A scale bar ending at ``corner``, ``length`` mm long, ticks every mm towards ``inward``
    (+1 or -1 across the bar); labels every 10 mm counted from the far end."""
    pieces, labels = [], []
    hb, ht = BAR_LINE_MM / 2, TICK_LINE_MM / 2
    start = corner - length

    def rect(a0: float, a1: float, b0: float, b1: float) -> Piece:
        return rect_piece(a0, b0, a1, b1) if horizontal else rect_piece(b0, a0, b1, a1)

    pieces.append(rect(start - ht, corner + hb, edge_line - hb, edge_line + hb))
    for j in range(length + 1):
        t = (TICKS_MM[2] if j % 10 == 0 or j == length
             else TICKS_MM[1] if j % 5 == 0 else TICKS_MM[0])
        a = start + j
        pieces.append(rect(a - ht, a + ht, *sorted((edge_line, edge_line + inward * t))))
        if j % 10 == 0 and 0 < j < length:
            c = edge_line + inward * (TICKS_MM[2] + FEATURE_GAP_MM / 2 + BAR_LABEL_MM / 2)
            xy = (a, c) if horizontal else (c, a)
            labels += text_pieces(str(j), BAR_LABEL_MM, *xy, angle_deg=0.0 if horizontal else 90.0)
    return pieces, labels


def _bar_depth() -> float:
    """Depth of a scale bar band from the page edge (mm)."""
    return BAR_EDGE_MM + TICKS_MM[2] + FEATURE_GAP_MM / 2 + BAR_LABEL_MM


def _fit_lines(lines: list[str], length: float, height: float) -> float | None:
    """The cap height at which ``lines`` fill a box ``length`` x ``height`` (at most
    ``TEXT_MM``), or None below ``TEXT_MIN_MM``."""
    widths = [text_size(t, 1.0)[0] for t in lines]
    th = min(TEXT_MM, height / (len(lines) * TEXT_PITCH), length / max(widths))
    return th if th >= TEXT_MIN_MM else None


def _text_block(lines: list[str], box: tuple[float, float, float, float], horizontal: bool,
                th: float) -> list[Piece]:
    """Lines left-aligned in ``box`` (x0, y0, x1, y1); vertical text reads upwards."""
    x0, y0, _, y1 = box
    pitch = th * TEXT_PITCH
    out = []
    for i, t in enumerate(lines):
        w, _ = text_size(t, th)
        if horizontal:
            out += text_pieces(t, th, x0 + w / 2, y1 - (i + 0.5) * pitch)
        else:
            out += text_pieces(t, th, x0 + (i + 0.5) * pitch, y0 + w / 2, angle_deg=90.0)
    return out


def check_printer_factors(scale_x: float, scale_y: float) -> None:
    """Refuse printer factors that are not measured ones: not a finite number, or further
    than ``MAX_SCALE_ERROR`` from 1.

    Raises
    ------
    OptionError
        Naming the option and its value, e.g. ``scale-x=1.2 must be a measured printer
        factor within 0.95 .. 1.05``.

    Examples
    --------
    >>> check_printer_factors(1.003, 0.997)
    >>> check_printer_factors(1.0, float("nan"))
    Traceback (most recent call last):
    ...
    substrate.errors.OptionError: scale-y=nan must be a measured printer factor within 0.95 .. 1.05
    """
    lo, hi = 1 - MAX_SCALE_ERROR, 1 + MAX_SCALE_ERROR  # the bounds as printed, both allowed
    for name, v in (("scale-x", scale_x), ("scale-y", scale_y)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            raise OptionError(f"{name}={v!r} must be a measured printer factor within "
                              f"{1 - MAX_SCALE_ERROR:g} .. {1 + MAX_SCALE_ERROR:g}")


def check_mask_options(toner_side: str, scale_x: float, scale_y: float,
                       lattice: LatticeMode = "none") -> None:
    """Refuse bad mask options (the message names the value and the rule)."""
    if toner_side not in TONER_SIDES:
        raise OptionError(f"toner-side={toner_side!r} must be one of {', '.join(TONER_SIDES)}")
    check_printer_factors(scale_x, scale_y)
    if lattice not in LATTICE_MODES:
        raise OptionError(f"mask-lattice={lattice!r} must be one of {', '.join(LATTICE_MODES)}")


@dataclass(frozen=True, kw_only=True)
class MaskOptions:
    """How the mask artwork is drawn; validated on construction."""

    #: "down": toner on the dimples, artwork mirrored; "up": drawn as seen
    toner_side: TonerSide = "down"
    #: the printer's measured factors, printed / drawn length (``substrate calibration``)
    scale_x: float = 1.0
    scale_y: float = 1.0
    #: extra layer: "none", "dots" (a dot at each dimple centre) or "rims" (each rim circle)
    lattice: LatticeMode = "none"
    #: the part the mask is laid on
    polarity: Polarity = Polarity.SUBSTRATE
    #: also write GDSII
    gds: bool = False
    #: list every dimple centre in the fiducials CSV
    csv_dimples: bool = False

    def __post_init__(self) -> None:
        check_mask_options(self.toner_side, self.scale_x, self.scale_y, self.lattice)
        object.__setattr__(self, "polarity", Polarity.parse(self.polarity))

    @property
    def mirrored(self) -> bool:
        """True when the artwork is drawn mirrored in x (toner side down)."""
        return self.toner_side == "down"


def _feature_artwork(design: Design, fids: list[Fiducial]) -> Artwork:
    """The page with its layers: the plate outline, and the windows, verniers and pin
    outlines of ``fids``; scale bars and text are added to the empty layers later."""
    W, H = design.size_mm
    names = ("outline", "marks", "verniers", "pins", "scale", "text")
    art = Artwork((W, H), [Layer(n) for n in names])
    plate = design.plate_outline
    if plate.is_axis_rectangle:
        inner = rect_piece(BORDER_MM, BORDER_MM, W - BORDER_MM, H - BORDER_MM).outer[::-1]
        art.layer("outline").add([Piece(rect_piece(0, 0, W, H).outer, (inner,))])
    else:  # the part's own shape on its bounding-box page
        art.layer("outline").add([outline_ring(plate, BORDER_MM, CIRCLE_TOL_MM)])
    for f in fids:
        if f.kind in MARK_KINDS:
            art.layer("marks").add(mark_pieces(f))
        elif f.kind in VERNIER_KINDS:
            bars, labels = _vernier_pieces(f)
            art.layer("verniers").add(bars + labels)
        else:
            art.layer("pins").add(_pin_pieces(f))
    return art


def _reach(by_id: dict[str, Fiducial], ids: tuple[str, ...], axis: int) -> float:
    """Where free space starts past the features ``ids`` along ``axis`` (0: x, 1: y), in mm."""
    ends = [max(extent_bbox(by_id[i].mask_extent())[axis + 2],
                extent_bbox(by_id[i].part_extent())[axis + 2]) for i in ids if i in by_id]
    return max(ends) + FEATURE_GAP_MM if ends else PAGE_GAP_MM


def _clear_of(fids: list[Fiducial], box: tuple[float, float, float, float]) -> bool:
    """Whether ``box`` keeps ``FEATURE_GAP_MM`` from every feature's part and mask boxes."""
    for f in fids:
        for e in (f.part_extent(), f.mask_extent()):
            b = extent_bbox(e)
            if max(b[0] - box[2], box[0] - b[2], b[1] - box[3], box[1] - b[3]) < FEATURE_GAP_MM:
                return False
    return True


def _draw_scale_bars(art: Artwork, design: Design, field: tuple[float, float, float, float],
                     top_x0: float, right_y0: float, fids: list[Fiducial],
                     dropped: list[dict[str, str]]) -> dict[str, int]:
    """Scale bars along the top edge (from ``top_x0``) and the right edge (from ``right_y0``),
    meeting at the upper-right corner; returns the length (mm) of each bar drawn. A bar
    left out is noted in ``dropped``."""
    W, H = design.size_mm
    _, _, fx1, fy1 = field
    lx = int(math.floor(W - BAR_EDGE_MM - top_x0))
    ly = int(math.floor(H - BAR_EDGE_MM - right_y0))
    bars_mm: dict[str, int] = {}
    plate = design.plate_outline
    if min(H - fy1, W - fx1) - FIELD_GAP_MM < _bar_depth():
        log.warning("margin too narrow for scale bars; none drawn")
        dropped.append({"what": "scale bars", "why": f"the margin strip is narrower than the "
                        f"{_bar_depth():.3g} mm a bar needs"})
        return bars_mm
    depth = _bar_depth() - BAR_EDGE_MM
    for key, n, horizontal, corner, line in (
            ("x", lx, True, W - BAR_EDGE_MM, H - BAR_EDGE_MM),
            ("y", ly, False, H - BAR_EDGE_MM, W - BAR_EDGE_MM)):
        if n < MIN_BAR_MM:
            log.warning("only %d mm free for the %s scale bar; none drawn", n, key)
            dropped.append({"what": f"{key} scale bar", "why": f"only {max(n, 0)} mm free "
                            f"along the edge, a bar needs {MIN_BAR_MM} mm"})
            continue
        a0, b0, b1 = corner - n - TICK_LINE_MM, line - depth, line + BAR_LINE_MM / 2
        a1 = corner + BAR_LINE_MM
        box = (a0, b0, a1, b1) if horizontal else (b0, a0, b1, a1)
        if not plate.is_axis_rectangle and not (band_inside(plate, box) and _clear_of(fids, box)):
            dropped.append({"what": f"{key} scale bar", "why": "its band along the bounding "
                            "box edge leaves the plate outline or meets a feature"})
            continue
        pieces, labels = _bar_pieces(n, corner, line, horizontal, -1.0)
        art.layer("scale").add(pieces + labels)
        bars_mm[key] = n
    return bars_mm


def _print_lines(design: Design, fids: list[Fiducial], opts: MaskOptions,
                 bars_mm: dict[str, int]) -> list[str]:
    """The print line along the top edge: design, polarity, mirror mode, printer scale and
    how to print."""
    relief = "recessed" if opts.polarity == Polarity.SUBSTRATE else "standing"
    marks = [f for f in fids if f.kind in MARK_KINDS]
    sx, sy = opts.scale_x, opts.scale_y
    return [
        f"{design.name} | for the {opts.polarity}"
        + (f": {marks[0].kind} marks {relief}" if marks else "")
        + f" | {design.dimple_count} dimples of {design.dimple_diameter_mm:g} mm, pitch "
        f"{design.pitch_mm:g} mm",
        f"TONER SIDE {opts.toner_side.upper()}: artwork "
        f"{'MIRRORED' if opts.mirrored else 'not mirrored'}"
        f" | printer scale x {sx:.4f} y {sy:.4f}"
        + (" compensated" if (sx, sy) != (1.0, 1.0) else ""),
        "PRINT AT 100 % / ACTUAL SIZE (no fit to page)"
        + (" | bars " + " x ".join(f"{v} mm" for v in bars_mm.values()) if bars_mm else ""),
    ]


def _readouts(by_id: dict[str, Fiducial], scale_x: float,
              scale_y: float) -> tuple[dict[str, str], list[str]]:
    """How to read rotation and scale off the six verniers: the formulas for the manifest
    and the read-out lines along the right edge (both empty without the verniers)."""
    if not all(i in by_id for i in ("V1x", "V2x", "V3x", "V1y", "V2y", "V3y")):
        return {}, []
    bx = by_id["V2y"].x_mm - by_id["V1y"].x_mm
    by = by_id["V3x"].y_mm - by_id["V1x"].y_mm
    sx_b = (by_id["V2x"].x_mm - by_id["V1x"].x_mm) * 1e3
    sy_b = (by_id["V3y"].y_mm - by_id["V1y"].y_mm) * 1e3
    readouts = {
        "vernier": f"reading at the coinciding bar = mask - part (um) along +x (Vnx) or +y "
                   f"(Vny), {VERNIER_STEP_MM * 1e3:g} um per bar",
        "rotation_mrad_ccw": f"(V2y - V1y) / {bx:.2f} = (V1x - V3x) / {by:.2f}",
        "scale_x": f"{scale_x:.5f} * (1 + (V2x - V1x) / {sx_b:.0f})",
        "scale_y": f"{scale_y:.5f} * (1 + (V3y - V1y) / {sy_b:.0f})",
    }
    right = [
        f"VERNIERS: mask - part (um) along +x / +y, {VERNIER_STEP_MM * 1e3:g} um per bar",
        f"ROTATION (mrad, ccw) = (V2y - V1y) / {bx:.2f} = (V1x - V3x) / {by:.2f}",
        f"PRINTER SCALE x = {scale_x:.4f} (1 + (V2x - V1x) / {sx_b:.0f}), "
        f"y = {scale_y:.4f} (1 + (V3y - V1y) / {sy_b:.0f})",
    ]
    return readouts, right


def _draw_text(art: Artwork, design: Design, field: tuple[float, float, float, float],
               top: list[str], right: list[str], top_x0: float, right_y0: float,
               fids: list[Fiducial], bars_mm: dict[str, int],
               dropped: list[dict[str, str]]) -> float:
    """The print line between the field and the top scale bar (from ``top_x0``) and the
    read-outs up the right edge (from ``right_y0``); returns the print line's cap height.

    Where the strip above the field is too short (a coupon, a round plate) the print line
    goes to the widest free box on the plate, shortened if need be, and the read-out lines
    are left to the manifest; what is left out is noted in ``dropped``."""
    W, H = design.size_mm
    _, _, fx1, fy1 = field
    dx = _bar_depth() if "y" in bars_mm else PAGE_GAP_MM  # the right edge's bar band
    dy = _bar_depth() if "x" in bars_mm else PAGE_GAP_MM  # the top edge's bar band
    top_box = (top_x0, fy1 + FIELD_GAP_MM, W - dx - FEATURE_GAP_MM, H - dy - FEATURE_GAP_MM)
    strip = design.plate_outline.is_axis_rectangle
    th = _fit_lines(top, top_box[2] - top_box[0], top_box[3] - top_box[1]) if strip else None
    if th is not None:
        art.layer("text").add(_text_block(top, top_box, True, th))
    else:
        th = _free_text(art, design, fids, top, dropped)
    if not right:
        return th
    right_box = (fx1 + FIELD_GAP_MM, right_y0, W - dx - FEATURE_GAP_MM,
                 top_box[1] - FEATURE_GAP_MM)
    th_r = (_fit_lines(right, right_box[3] - right_box[1], right_box[2] - right_box[0])
            if strip and art.layer("text").pieces else None)
    if th_r is None:
        dropped.append({"what": "read-out lines", "why": "no room along the right edge; "
                        "the formulas are in the manifest's registration readouts"})
    else:
        art.layer("text").add(_text_block(right, right_box, False, th_r))
    return th


def _free_text(art: Artwork, design: Design, fids: list[Fiducial], top: list[str],
               dropped: list[dict[str, str]]) -> float:
    """The print line in the widest free box (shortened if need be); its cap height, or 0
    when even the short line does not fit."""
    short = [design.name, "PRINT AT 100 % / ACTUAL SIZE", top[1].split(" | ")[0]]
    for lines in (top, short):
        got = text_box(design, fids, lines, TEXT_PITCH)
        if got is None:
            continue
        box, th = got
        art.layer("text").add(_text_block(lines, box, True, th))
        if lines is short:
            dropped.append({"what": "print line shortened to the design, how to print and "
                            "the toner side", "why": "no free box on the plate for all three "
                            f"lines at {TEXT_MIN_MM:g} mm"})
        return th
    dropped.append({"what": "print line", "why": "no free box on the plate holds even the "
                    f"short line at {TEXT_MIN_MM:g} mm"})
    return 0.0


def _lattice_layer(design: Design, lattice: LatticeMode) -> Layer:
    """A dot at each dimple centre (``"dots"``) or each rim circle (``"rims"``)."""
    lay = Layer("lattice")
    c = design.lattice.centers
    if lattice == "dots":
        r = design.dimple_diameter_mm * LATTICE_DOT / 2
        lay.dots, lay.dot_r = c.copy(), (r, r)
    else:
        r = design.cap.rim_radius_mm
        lay.rings, lay.ring_r, lay.ring_w = c.copy(), (r, r), LINE_MM / 2
    return lay


def page_transform(design: Design, opts: MaskOptions) -> PageTransform:
    """Part coordinates -> page coordinates: the toner mirror, the printer factors and, on a
    master, its mirrored frame (x -> W - x; see the manifest's 'frames'), so a mask laid on
    the master mirrors once more."""
    frame_mirror = opts.polarity == Polarity.MASTER
    return PageTransform(design.size_mm, mirror=opts.mirrored != frame_mirror,
                         scale_x=opts.scale_x, scale_y=opts.scale_y)


def _mask_info(design: Design, opts: MaskOptions, t: PageTransform, bars_mm: dict[str, int],
               readouts: dict[str, str], th: float) -> dict[str, Any]:
    """The JSON-ready facts of :func:`mask_artwork`."""
    W, H = design.size_mm
    mirrored = opts.mirrored
    on_master = opts.polarity == Polarity.MASTER
    return {
        "page_mm": [W, H],
        "page": "the plate: a film cut along the printed outline lies on the part edge to edge",
        "toner_side": opts.toner_side,
        "mirrored": mirrored,
        "mirror": ("x -> W - x about the sheet centre (toner side down: the film is turned over "
                   "onto the part)" if mirrored else "none (toner side up)"),
        "printer_scale": {"x": opts.scale_x, "y": opts.scale_y},
        "artwork_factor": {"x": t.ax, "y": t.ay},
        "mask_coordinates": "mm from the lower-left page corner, x right, y up, after mirror "
                            "and scale: mask = (ax x + bx, ay y + by)",
        "transform": {"ax": t.ax, "bx": t.bx, "ay": t.ay, "by": t.by},
        "polarity": opts.polarity,
        "part_frame": ("the master's mirrored frame (x -> W - x), composed with the toner mirror"
                       if on_master else "part coordinates (the substrate, face up)"),
        "scale_bars_mm": bars_mm,
        "readouts": readouts,
        "lattice_layer": opts.lattice,
        "text_height_mm": th,
    }


def mask_artwork(design: Design, fiducials: list[Fiducial] | None = None,
                 opts: MaskOptions | None = None
                 ) -> tuple[Artwork, PageTransform, dict[str, Any]]:
    """The mask's registration artwork for ``design``, drawn as ``opts`` say (default:
    :class:`MaskOptions`).

    Returns
    -------
    art
        The artwork in page millimetres (after mirror and scale), ready for the writers.
    transform
        Part coordinates -> page coordinates (``transform.points(xy)``).
    info
        JSON-ready facts: page, mirror mode, factors, bar lengths, read-out formulas.
    """
    opts = MaskOptions() if opts is None else opts
    fids = place_fiducials(design) if fiducials is None else fiducials
    by_id = {f.id: f for f in fids}
    art = _feature_artwork(design, fids)
    dropped: list[dict[str, str]] = []
    bars_mm = _draw_scale_bars(art, design, _field_box(design), _reach(by_id, ("F3", "V3x"), 0),
                               _reach(by_id, ("F2", "V2y"), 1), fids, dropped)
    readouts, _ = _readouts(by_id, opts.scale_x, opts.scale_y)
    top, th = _add_text(art, design, fids, opts, bars_mm, dropped)
    if opts.lattice != "none":
        art.layers.append(_lattice_layer(design, opts.lattice))
    t = page_transform(design, opts)
    art.title = f"{design.name} mask registration artwork ({opts.toner_side} toner side)"
    art.meta = artwork_meta(design, opts, top)
    info = _mask_info(design, opts, t, bars_mm, readouts, th)
    if dropped:
        info["mask_dropped"] = dropped
    return art.transformed(t), t, info


def _add_text(art: Artwork, design: Design, fids: list[Fiducial], opts: MaskOptions,
              bars_mm: dict[str, int], dropped: list[dict[str, str]]
              ) -> tuple[list[str], float]:
    """The print lines and read-outs into ``art``'s text layer (part coordinates); the print
    lines and their cap height."""
    by_id = {f.id: f for f in fids}
    top = _print_lines(design, fids, opts, bars_mm)
    _, right = _readouts(by_id, opts.scale_x, opts.scale_y)
    th = _draw_text(art, design, _field_box(design), top, right,
                    _reach(by_id, ("F3", "V3x"), 0), _reach(by_id, ("F2", "V2y"), 1), fids,
                    bars_mm, dropped)
    return top, th


def artwork_meta(design: Design, opts: MaskOptions, top: list[str]) -> dict[str, Any]:
    """The artwork's document facts (PDF metadata): its print lines and how it is drawn."""
    return {"subject": "; ".join(top), "design": design.name, "polarity": opts.polarity,
            "toner_side": opts.toner_side, "mirrored": opts.mirrored, "scale_x": opts.scale_x,
            "scale_y": opts.scale_y, "print": "100 % / actual size"}


def mask_text(design: Design, fids: list[Fiducial], bars_mm: dict[str, int],
              opts: MaskOptions) -> tuple[Layer, float, list[dict[str, str]], list[str]]:
    """The text layer :func:`mask_artwork` draws for ``design`` (page coordinates), its cap
    height, what it left out and the print lines, without the rest of the artwork: a
    panel's parts differ only in it (the serial)."""
    art = Artwork(design.size_mm, [Layer("text")])
    dropped: list[dict[str, str]] = []
    top, th = _add_text(art, design, fids, opts, bars_mm, dropped)
    return art.transformed(page_transform(design, opts)).layers[0], th, dropped, top


def fiducials_csv(design: Design, fids: list[Fiducial], t: PageTransform,
                  dimples: bool = False) -> str:
    """CSV: ``id,kind,size_mm,part_x_mm,part_y_mm,mask_x_mm,mask_y_mm`` (and every dimple)."""
    rows = [",".join(CSV_COLUMNS)]
    for f in fids:
        mx, my = t.points(f.xy)
        rows.append(f"{f.id},{f.kind},{f.size_mm:.6f},{f.x_mm:.6f},{f.y_mm:.6f},{mx:.6f},{my:.6f}")
    if dimples:
        c = design.lattice.centers
        m = t.points(c)
        d = design.dimple_diameter_mm
        rows += [f"D{i},dimple,{d:.6f},{x:.6f},{y:.6f},{u:.6f},{v:.6f}"
                 for i, ((x, y), (u, v)) in enumerate(zip(c.tolist(), m.tolist(), strict=True))]
    return "\n".join(rows) + "\n"
