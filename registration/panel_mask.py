"""The mask artwork of a panel: the whole sheet, and each part alone.

Each part's artwork is the artwork of the part alone (:func:`registration.mask.mask_artwork`
on the part, with its own windows, verniers, scale bars, read-outs and print lines, inside
the part's outline), drawn for a part design named by the part's *serial*: the first print
line along the part's top edge starts with the serial, so every part carries its printed
serial label in its own margin and a film cut along the part's outline still says which part
it belongs to. The panel page (the sheet) holds every part's artwork moved to its place, the
sheet outline, the windows of the panel marks ``PF1`` .. ``PF4`` and the panel's print line in
the bottom border. Mirror and printer scale are the same for the panel and for each part, so
moving a part's finished artwork onto the panel page is a translation:
``page = part_page - b_part + a * offset + b_panel`` (``a``, ``b`` of each page transform).

(This is not in ``mask.py`` because ``fiducials.py`` calls ``panel.py``; the artwork needs
``mask.py``, which needs ``fiducials.py``.)
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from typing import Any

import numpy as np

from .artwork import Artwork, Layer, PageTransform, Piece, text_pieces, text_size
from .fiducials import FRAME_OUTER, place_fiducials
from .mask import (
    MaskOptions,
    artwork_meta,
    mark_pieces,
    mask_artwork,
    mask_text,
    page_transform,
)
from .panel import PANEL_GAP_MM, PANEL_MARK_IDS

log = logging.getLogger(__name__)

__all__ = ["artwork_for", "check_artwork", "panel_mask_artwork", "part_artwork", "part_artworks",
           "part_design"]

#: the sheet outline's printed line (mm, centred on the outline) and its chordal tolerance
SHEET_LINE_MM = 0.06
SHEET_TOL_MM = 0.01
#: the panel print line's cap height at most, and the least that is drawn (mm)
PANEL_TEXT_MM = 1.0
PANEL_TEXT_MIN_MM = 0.2
TEXT_PITCH = 1.6


def artwork_for(design: Any, fids: list | None = None, opts: MaskOptions | None = None
                ) -> tuple[Artwork, PageTransform, dict[str, Any]]:
    """:func:`panel_mask_artwork` for a panel, :func:`mask_artwork` for a part."""
    if design.panel is None:
        return mask_artwork(design, fids, opts)
    return panel_mask_artwork(design, fids, opts)


def part_design(design: Any, part: Any) -> Any:
    """The part design whose mask is drawn for ``part`` (a placement): named by its serial."""
    return design.part.replace(name=part.serial)


def part_artwork(design: Any, part: Any, opts: MaskOptions | None = None
                 ) -> tuple[Artwork, PageTransform, dict[str, Any]]:
    """The artwork of one part of a panel alone, in its own part coordinates (its page is
    the part), its print line starting with the part's serial."""
    d = part_design(design, part)
    return mask_artwork(d, place_fiducials(design.part), opts)


def part_artworks(design: Any, opts: MaskOptions | None = None
                  ) -> Iterator[tuple[Any, Artwork, PageTransform, dict[str, Any]]]:
    """(placement, artwork, transform, facts) of every part of the panel, as
    :func:`part_artwork` draws them, in the panel's order. The parts are one part under
    different serials: the first is drawn whole, the others are its artwork with their own
    text layer (print lines and read-outs), so a 999-part panel draws the marks, verniers
    and scale bars once, not 999 times."""
    parts, opts = design.panel.parts, MaskOptions() if opts is None else opts
    first, t, info = part_artwork(design, parts[0], opts)
    yield parts[0], first, t, info
    fids = place_fiducials(design.part)
    bars = info["scale_bars_mm"]
    own = mask_text(part_design(design, parts[0]), fids, bars, opts)[2]  # the text's notes
    ahead = [d for d in info.get("mask_dropped", []) if d not in own]  # the scale bars'
    for p in parts[1:]:
        text, th, dropped, top = mask_text(part_design(design, p), fids, bars, opts)
        art = Artwork(first.page_mm, [text if lay.name == "text" else lay
                                      for lay in first.layers],
                      first.title.replace(parts[0].serial, p.serial, 1),
                      {**first.meta, "subject": "; ".join(top), "design": p.serial})
        facts = {k: v for k, v in info.items() if k != "mask_dropped"}
        facts["text_height_mm"] = th
        if ahead or dropped:
            facts["mask_dropped"] = ahead + dropped
        yield p, art, t, facts


def _moved(lay: Layer, d: np.ndarray) -> Layer:
    new = Layer(lay.name, [Piece(p.outer + d, tuple(h + d for h in p.holes))
                           for p in lay.pieces])
    if lay.dots is not None:
        new.dots, new.dot_r = lay.dots + d, lay.dot_r
    if lay.rings is not None:
        new.rings, new.ring_r, new.ring_w = lay.rings + d, lay.ring_r, lay.ring_w
    return new


def _stroke(poly: np.ndarray, w: float) -> list[Piece]:
    """A closed polyline drawn as a line ``w`` wide: one quadrilateral per edge."""
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None] * (w / 2)
    e = d / np.hypot(d[:, 0], d[:, 1])[:, None] * (w / 2)  # overlap the corners
    return [Piece(np.array([p - q - t, r + t - q, r + t + q, p - t + q]))
            for p, r, q, t in zip(a, b, n, e, strict=True)]


def _panel_text(design: Any, lines: list[str]) -> list[Piece]:
    """The panel's print lines in the bottom border, under the block of parts (part
    coordinates of the sheet); none where the border cannot hold them."""
    panel = design.panel
    b, g = panel.border_mm, PANEL_GAP_MM
    x0, y0, x1, _ = panel.block_bbox
    lo, hi = y0 - b + g, y0 - g
    xs = np.linspace(x0, x1, 400)
    ok = np.ones(len(xs), bool)
    for y in (lo, hi):
        ok &= panel.sheet.signed_distance(np.column_stack([xs, np.full(len(xs), y)])) <= -g
    if not ok.any() or hi <= lo:
        log.warning("panel border too narrow for the panel print line; none drawn")
        return []
    xa, xb = float(xs[ok].min()), float(xs[ok].max())
    widths = [text_size(t, 1.0)[0] for t in lines]
    th = min(PANEL_TEXT_MM, (hi - lo) / (len(lines) * TEXT_PITCH), (xb - xa) / max(widths))
    if th < PANEL_TEXT_MIN_MM:
        log.warning("panel border too narrow for the panel print line; none drawn")
        return []
    out = []
    top = (lo + hi) / 2 + len(lines) * th * TEXT_PITCH / 2
    for i, t in enumerate(lines):
        out += text_pieces(t, th, xa, top - (i + 0.5) * th * TEXT_PITCH - th / 2, anchor="left")
    return out


def _panel_page(design: Any, fids: list, opts: MaskOptions
                ) -> tuple[Artwork, PageTransform, list[str]]:
    """The panel's own artwork (page coordinates): the sheet outline, the panel marks'
    windows and the panel print line; its transform and print lines."""
    panel = design.panel
    t = page_transform(design, opts)
    own = Artwork(design.size_mm, [Layer(n) for n in ("outline", "marks", "text")])
    own.layer("outline").add(_stroke(panel.sheet.polyline(SHEET_TOL_MM), SHEET_LINE_MM))
    for f in fids:
        if f.id in PANEL_MARK_IDS:
            own.layer("marks").add(mark_pieces(f))
    w, h = panel.part.size_mm
    lines = [f"{design.name} | panel of {panel.rows} x {panel.columns} parts {w:g} x {h:g} mm, "
             f"step {panel.step_mm[0]:.4g} x {panel.step_mm[1]:.4g} mm | marks PF1 PF2 PF3, "
             f"key PF4 | for the {opts.polarity}",
             f"TONER SIDE {opts.toner_side.upper()}: artwork "
             f"{'MIRRORED' if opts.mirrored else 'not mirrored'} | printer scale x "
             f"{opts.scale_x:.4f} y {opts.scale_y:.4f} | PRINT AT 100 % / ACTUAL SIZE (no fit "
             "to page)"]
    own.layer("text").add(_panel_text(design, lines))
    return own.transformed(t), t, lines


def check_artwork(design: Any, fids: list | None = None, opts: MaskOptions | None = None
                  ) -> None:
    """Refuse what :func:`artwork_for` refuses, without drawing it all: for a panel, its own
    page and its first part (every other part is that part's artwork with its own text,
    which is fitted or left out, never refused), so a build of 999 parts starts at once."""
    if design.panel is None:
        mask_artwork(design, fids, opts)
        return
    opts = MaskOptions() if opts is None else opts
    _panel_page(design, place_fiducials(design) if fids is None else fids, opts)
    part_artwork(design, design.panel.parts[0], opts)


def panel_mask_artwork(design: Any, fiducials: list | None = None,
                       opts: MaskOptions | None = None
                       ) -> tuple[Artwork, PageTransform, dict[str, Any]]:
    """The whole panel's artwork (page = the sheet), its transform and its facts; the same
    return as :func:`registration.mask.mask_artwork`."""
    opts = MaskOptions() if opts is None else opts
    fids = place_fiducials(design) if fiducials is None else fiducials
    art, t, lines = _panel_page(design, fids, opts)
    info: dict[str, Any] = {}
    for p, part_art, tk, part_info in part_artworks(design, opts):
        info = part_info  # the facts of a part: the last one's
        d = np.array([t.bx - tk.bx + t.ax * p.offset[0], t.by - tk.by + t.ay * p.offset[1]])
        for lay in part_art.layers:
            moved = _moved(lay, d)
            mine = art.layer(lay.name)
            mine.add(moved.pieces)
            if moved.dots is not None:
                mine.dots = moved.dots if mine.dots is None else np.vstack([mine.dots,
                                                                            moved.dots])
                mine.dot_r = moved.dot_r
            if moved.rings is not None:
                mine.rings = moved.rings if mine.rings is None else np.vstack([mine.rings,
                                                                               moved.rings])
                mine.ring_r, mine.ring_w = moved.ring_r, moved.ring_w
    art.title = f"{design.name} panel mask artwork ({opts.toner_side} toner side)"
    art.meta = artwork_meta(design, opts, lines)
    return art, t, _panel_info(design, info, t, lines)


def _panel_info(design: Any, part_info: dict[str, Any], t: PageTransform,
                lines: list[str]) -> dict[str, Any]:
    W, H = design.size_mm
    info = dict(part_info)
    info.update({
        "page_mm": [W, H],
        "page": ("the sheet: every part's own artwork at its place (each inside its part "
                 "outline, its first print line starting with its serial), the sheet outline, "
                 "the panel marks' windows and the panel print line in the bottom border"),
        "transform": {"ax": t.ax, "bx": t.bx, "ay": t.ay, "by": t.by},
        "artwork_factor": {"x": t.ax, "y": t.ay},
        "part_readouts": part_info.get("readouts", {}),
        "readouts": {"per_part": "each part's verniers Pk.V1x .. Pk.V3y read its own "
                                 "rotation and scale, with the formulas in part_readouts"},
        "panel_print_lines": lines,
        "panel_mark_window_mm": FRAME_OUTER * design.part.fiducial_size_mm,
    })
    return info
