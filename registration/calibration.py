"""Printer calibration sheet: two orthogonal scale bars with verniers for a steel rule.

Printers and films are off by 0.1 to 0.5 %. Print this sheet at 100 % on the same printer
and film as the mask, then measure each bar with a steel rule: rule zero on tick 0, and at
the far end read the rule graduation just before the end tick plus 0.05 mm times the number
of the vernier line that meets a rule graduation (vernier lines at 0.95 mm pitch, 21 of them,
read 0.00 to 1.00 mm)::

    tick 0                                   end tick
      |''''|''''|''''| ... |''''|''''|''''|''''|  mm ticks (drawn 1:1)
      +---------------------------------------+||||||||||||||||||||| vernier: line k at
                                               0   .2  .4  .6  .8  1   end + 0.95 k mm
    ===== steel rule, graduated edge on the baseline ====================

The printer's factor is ``measured / drawn`` times the factor the sheet was drawn with
(``--scale-x``), and goes to ``substrate mask --scale-x`` / ``substrate build --scale-x``.
Finer still, the part itself is a reference: the mask's verniers read its scale to 5 um over
the distance between ``V1x`` and ``V2x`` (see ``registration.mask``).
"""

from __future__ import annotations

import math
from typing import Any

from substrate.errors import OptionError
from substrate.model.design import parse_wxh

from .artwork import Artwork, Layer, PageTransform, Piece, rect_piece, text_pieces, text_size
from .mask import check_printer_factors

__all__ = ["SHEETS", "parse_sheet", "calibration_artwork", "RULE_VERNIER_PITCH_MM"]

#: paper sizes (mm, portrait)
SHEETS = {"a4": (210.0, 297.0), "a3": (297.0, 420.0), "letter": (215.9, 279.4),
          "legal": (215.9, 355.6)}
#: the widest roll a wide-format printer takes is 1.6 m; a longer sheet is not printed at once
MAX_SHEET_MM = 2000.0
#: distance of the bars from the sheet edges (mm); printers do not print the outer 5 mm
SHEET_MARGIN_MM = 15.0
#: bars are a multiple of this long (mm), as long as the sheet allows
BAR_STEP_MM = 10
#: vernier for a steel rule with mm graduations: 21 lines at 0.95 mm read 0.05 mm
RULE_VERNIER_PITCH_MM = 0.95
RULE_VERNIER_LINES = 21
#: line widths and lengths (mm)
LINE_MM = 0.1
TICKS_MM = (1.0, 1.8, 2.6)
VERNIER_TICKS_MM = (1.6, 2.6)
LABEL_MM = 1.6
TITLE_MM = 3.0
TEXT_MM = 2.0


def parse_sheet(text: str) -> tuple[float, float]:
    """``A4``, ``A3``, ``letter``, ``legal`` or ``WxH`` in mm."""
    t = text.strip().lower()
    if t in SHEETS:
        return SHEETS[t]
    try:
        w, h = parse_wxh(t)
    except ValueError:
        raise OptionError(f"sheet={text!r} must be one of {', '.join(SHEETS)} or WIDTHxHEIGHT "
                          "in mm") from None
    if not (math.isfinite(w) and math.isfinite(h) and 60 <= w <= MAX_SHEET_MM
            and 60 <= h <= MAX_SHEET_MM):
        raise OptionError(f"sheet={text[:40]!r} must be 60 .. {MAX_SHEET_MM:g} mm on each side")
    return (w, h)


def _bar(length: int, origin: tuple[float, float], horizontal: bool) -> list[Piece]:
    """A bar from ``origin`` along +x (or +y): mm ticks on one side, rule vernier past the end."""
    x0, y0 = origin
    hw = LINE_MM / 2

    def rect(a0: float, a1: float, b0: float, b1: float) -> Piece:
        # a along the bar, b across it (b > 0: the tick side)
        if horizontal:
            return rect_piece(x0 + a0, y0 + b0, x0 + a1, y0 + b1)
        return rect_piece(x0 - b1, y0 + a0, x0 - b0, y0 + a1)

    def label(text: str, a: float, b: float) -> list[Piece]:
        xy = (x0 + a, y0 + b) if horizontal else (x0 - b, y0 + a)
        return text_pieces(text, LABEL_MM, *xy, angle_deg=0.0 if horizontal else 90.0)

    vend = length + (RULE_VERNIER_LINES - 1) * RULE_VERNIER_PITCH_MM
    out = [rect(-hw, vend + hw, -hw, hw)]
    for j in range(length + 1):
        t = TICKS_MM[2] if j % 10 == 0 else TICKS_MM[1] if j % 5 == 0 else TICKS_MM[0]
        out.append(rect(j - hw, j + hw, 0.0, t))
        if j % 10 == 0:
            out += label(str(j), j, TICKS_MM[2] + 0.5 + LABEL_MM / 2)
    for k in range(RULE_VERNIER_LINES):
        a = length + k * RULE_VERNIER_PITCH_MM
        t = VERNIER_TICKS_MM[1] if k % 4 == 0 else VERNIER_TICKS_MM[0]
        out.append(rect(a - hw, a + hw, -t, 0.0))
        if k % 4 == 0:
            out += label("1" if k == 20 else f".{k // 2}" if k else "0", a,
                         -(VERNIER_TICKS_MM[1] + 0.5 + LABEL_MM / 2))
    return out


def calibration_artwork(sheet_mm: tuple[float, float], *, scale_x: float = 1.0,
                        scale_y: float = 1.0) -> tuple[Artwork, dict[str, Any]]:
    """The calibration sheet (page = ``sheet_mm``), drawn ``1/scale`` about its centre."""
    check_printer_factors(scale_x, scale_y)
    W, H = sheet_mm
    m = SHEET_MARGIN_MM
    vern = (RULE_VERNIER_LINES - 1) * RULE_VERNIER_PITCH_MM + LABEL_MM
    # the x bar along the bottom, the y bar up the left side, both starting near the corner
    ox, oy = m + 12.0, m + 10.0
    lx = int((W - ox - m - vern) // BAR_STEP_MM * BAR_STEP_MM)
    ly = int((H - oy - m - vern - 40.0) // BAR_STEP_MM * BAR_STEP_MM)
    if min(lx, ly) < BAR_STEP_MM:
        raise OptionError(f"sheet {W:g} x {H:g} mm is too small for calibration bars")
    layer = Layer("scale")
    layer.add(_bar(lx, (ox, oy), True))
    layer.add(_bar(ly, (ox - 4.0, oy + 8.0), False))
    text = Layer("text")
    lines = [
        (TITLE_MM, "CALIBRATION SHEET - PRINT AT 100 % / ACTUAL SIZE (no fit to page)"),
        (TEXT_MM, f"drawn for printer scale x {scale_x:.5f}, y {scale_y:.5f} (artwork x 1/scale)"),
        (TEXT_MM, f"bar X {lx} mm, bar Y {ly} mm between tick 0 and the end tick"),
        (TEXT_MM, "1. Steel rule along a bar, its zero on tick 0. At the end tick read the rule"),
        (TEXT_MM, "   graduation just before it, plus 0.05 mm x the vernier line meeting a "
                  "graduation."),
        (TEXT_MM, f"2. scale-x = {scale_x:.5f} x reading X / {lx};  scale-y = {scale_y:.5f} x "
                  f"reading Y / {ly}"),
        (TEXT_MM, "3. substrate mask --design DIR/manifest.json --scale-x .. --scale-y .. "
                  "--out DIR2"),
        (TEXT_MM, "Finer: lay a mask printed at scale 1 on the part; scale-x = 1 + (V2x - V1x) /"),
        (TEXT_MM, "   baseline (um), as printed on the mask's read-out line."),
    ]
    x = ox + 8.0
    fit = min(1.0, *((W - m - x) / text_size(t, h)[0] for h, t in lines))
    y = H - m - TITLE_MM * fit
    for h, t in lines:
        text.add(text_pieces(t, h * fit, x, y, anchor="left"))
        y -= h * fit * 1.8
    art = Artwork((W, H), [layer, text], title="substrate printer calibration sheet",
                  meta={"subject": "printer scale calibration", "scale_x": scale_x,
                        "scale_y": scale_y, "print": "100 % / actual size"})
    t = PageTransform((W, H), mirror=False, scale_x=scale_x, scale_y=scale_y)
    info = {
        "sheet_mm": [W, H],
        "bars_mm": {"x": lx, "y": ly},
        "bar_x_start_mm": [ox, oy], "bar_y_start_mm": [ox - 4.0, oy + 8.0],
        "rule_vernier": {"pitch_mm": RULE_VERNIER_PITCH_MM, "lines": RULE_VERNIER_LINES,
                         "resolution_mm": round(1 - RULE_VERNIER_PITCH_MM, 6)},
        "printer_scale": {"x": scale_x, "y": scale_y},
        "how": "scale = (applied scale) x measured / drawn length, per axis",
    }
    return art.transformed(t), info
