"""Text layout of the spec sheet: measured, wrapped and flowed, so that nothing overlaps and
nothing is cut.

Every string is measured with the font the PDF embeds (matplotlib's own text-to-path
metrics), wrapped at word boundaries to its column (a token longer than the column, such
as a sha256, is broken between characters), and placed by :class:`Flow` top to bottom into
rectangular frames; a block that does not fit the rest of a frame starts the next one, and
the next page when the frames run out. Coordinates are PDF points (1/72 inch), origin at
the lower left of the A4 page.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

__all__ = ["PAGE_PT", "FONT", "MONO", "width_pt", "wrap", "Block", "heading", "rows", "para",
           "Frame", "Flow", "page_axes", "LINE", "MIN_PT", "NullAxes", "spread", "reside"]

#: A4 portrait (points)
PAGE_PT = (595.28, 841.89)
FONT = "DejaVu Sans"
MONO = "DejaVu Sans Mono"
#: line pitch, in font sizes (DejaVu's glyph box is 1.17 em high: lines never touch)
LINE = 1.28
#: the smallest text on the sheet (pt): a vendor reads a printed A4 page
MIN_PT = 7.0
#: spaces a line must not break at: inside a number group ("50, 50", "50 x 50"), between a
#: number and its unit ("100 nm"), after a comparison ("+/- 5", "<= 2")
_KEEP = re.compile(r"(?<=\d),? (?=[-(]?\d)|(?<=\d) x (?=[-(]?\d)"
                   r"|(?<=\d) (?=(?:mm|um|nm|deg|%|bytes|kB|MB|pt|parts|dimples|caps)\b)"
                   r"|(?<=\+/-) (?=\d)|(?<=[<>]=) (?=\d)|(?<=\b[xyz]) = (?=-?\d)"
                   r"|(?<=\b[xyz]) (?=-?\d)")
_NB = "\x00"


@lru_cache(maxsize=8)
def _prop(mono: bool, bold: bool, size: float):
    from matplotlib.font_manager import FontProperties

    return FontProperties(family=MONO if mono else FONT, weight="bold" if bold else "normal",
                          size=size)


@lru_cache(maxsize=20_000)
def width_pt(text: str, size: float, *, mono: bool = False, bold: bool = False) -> float:
    """Advance width of ``text`` (points) at ``size`` points, as the PDF will set it."""
    from matplotlib.textpath import text_to_path

    if not text:
        return 0.0
    w, _, _ = text_to_path.get_text_width_height_descent(text, _prop(mono, bold, size),
                                                         ismath=False)
    return float(w)


def _break_token(tok: str, width: float, size: float, mono: bool, bold: bool) -> list[str]:
    out, cur = [], ""
    for ch in tok:
        if cur and width_pt(cur + ch, size, mono=mono, bold=bold) > width:
            out.append(cur)
            cur = ch
        else:
            cur += ch
    return out + [cur] if cur else out


def _protect(text: str) -> str:
    return _KEEP.sub(lambda m: m.group(0).replace(" ", _NB), text)


def _fitting(cur: str, words: list[str], width: float, size: float, mono: bool,
             bold: bool) -> tuple[int, str]:
    """How many of ``words`` join ``cur`` on its line, one by one as they come, and the
    line they make. A line's width grows with every word (each glyph only widens the inked
    box), so the boundary is found by measuring a few trial lines, not every one: from a
    guess at the characters that fit, stepped one word at a time."""
    trials, line = [], cur
    for w in words:
        plain = w.replace(_NB, " ")
        line = f"{line} {plain}" if line else plain
        trials.append(line)

    def fits(k: int) -> bool:  # the first k words join the line
        return k == 0 or width_pt(trials[k - 1], size, mono=mono, bold=bold) <= width

    n = len(trials)
    if fits(n):
        return n, trials[-1]
    w_all = width_pt(trials[-1], size, mono=mono, bold=bold)
    chars = width / w_all * len(trials[-1]) if w_all > 0 else 0.0
    k = sum(1 for t in trials if len(t) <= chars)  # the guess
    if fits(k):
        while k + 1 < n and fits(k + 1):
            k += 1
    else:
        k -= 1
        while k > 0 and not fits(k):
            k -= 1
    return k, trials[k - 1] if k else cur


def wrap(text: str, width: float, size: float, *, mono: bool = False,
         bold: bool = False) -> list[str]:
    """Lines of ``text`` no wider than ``width`` points (every character kept). A number
    keeps its group and its unit on one line where the line is wide enough."""
    lines: list[str] = []
    for para_ in text.split("\n"):
        cur = ""
        words = _protect(para_).split(" ")
        while words:
            k, cur = _fitting(cur, words, width, size, mono, bold)
            del words[:k]
            if not words:
                break
            word = words.pop(0)  # it does not fit after cur
            plain = word.replace(_NB, " ")
            if _NB in word and width_pt(plain, size, mono=mono, bold=bold) > width:
                words[:0] = word.split(_NB)  # a group wider than the line: its own words
                continue
            if cur:
                lines.append(cur)
            if width_pt(plain, size, mono=mono, bold=bold) <= width:
                cur = plain
            else:
                parts = _break_token(plain, width, size, mono, bold)
                lines += parts[:-1]
                cur = parts[-1] if parts else ""
        lines.append(cur)
    return lines


@dataclass
class Block:
    """Lines of text placed together (never split over two frames): each line is
    ``(dx, text, size, style, right_text)``; ``style``: "h" bold, "m" mono, "n" grey. A
    right-hand text starts at ``value_frac`` of the frame width, in ``right_style``."""

    lines: list[tuple[float, str, float, str, str]] = field(default_factory=list)
    gap_before: float = 0.0
    value_frac: float = 0.42
    right_style: str = ""

    def height(self) -> float:
        return self.gap_before + sum(LINE * ln[2] for ln in self.lines)


def heading(text: str, size: float = 9.0) -> Block:
    return Block([(0.0, text, size, "h", "")], gap_before=0.5 * size)


def rows(items: list[tuple[str, str]], width: float, *, size: float = 7.0,
         label_frac: float = 0.42, mono_values: bool = False) -> list[Block]:
    """Label/value rows: the label on the left (wrapped to its share), the value in the
    rest (wrapped); a row is one block."""
    lw = width * label_frac - 4.0
    vw = width * (1 - label_frac)
    out = []
    for label, value in items:
        indent = 3.0 * (len(label) - len(label.lstrip(" ")))
        label = label.strip()
        ll = wrap(label, lw - indent, size)
        vl = wrap(value, vw, size, mono=mono_values) if value else []
        n = max(len(ll), len(vl))
        lines = []
        for i in range(n):
            lab = ll[i] if i < len(ll) else ""
            val = vl[i] if i < len(vl) else ""
            lines.append((indent, lab, size, "", val))
        out.append(Block(lines, value_frac=label_frac, right_style="m" if mono_values else ""))
    return out


def para(text: str, width: float, *, size: float = 7.0, style: str = "",
         indent: float = 0.0) -> Block:
    mono = style == "m"
    return Block([(indent, t, size, style, "") for t in wrap(text, width - indent, size,
                                                             mono=mono)])


@dataclass(frozen=True)
class Frame:
    """A column on a page: left edge, top, bottom (points) and width."""

    x: float
    top: float
    bottom: float
    width: float


def page_axes(fig):
    """An invisible axes over the whole page in points."""
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.axis("off")
    ax.set_xlim(0, PAGE_PT[0])
    ax.set_ylim(0, PAGE_PT[1])
    return ax


class Flow:
    """Places blocks into frames in order; ``new_page()`` returns the next page's axes and
    frames once the current page's frames are full."""

    def __init__(self, frames: list[Frame], ax, new_page: Callable[[], tuple[Any, list[Frame]]]):
        self.frames, self.ax, self._new_page = list(frames), ax, new_page
        self.i = 0
        self.y = self.frames[0].top
        self.pages = 1

    def next_frame(self) -> None:
        self.i += 1
        if self.i >= len(self.frames):
            self.ax, frames = self._new_page()
            self.frames, self.i = list(frames), 0
            self.pages += 1
        self.y = self.frames[self.i].top

    def add(self, block: Block) -> None:
        fr = self.frames[self.i]
        gap = block.gap_before if self.y < fr.top else 0.0
        if self.y - gap - (block.height() - block.gap_before) < fr.bottom:
            self.next_frame()
            fr = self.frames[self.i]
            gap = 0.0
        self.y -= gap
        for dx, text, size, style, right in block.lines:
            kw: dict[str, Any] = dict(fontsize=size, va="top", parse_math=False)
            if style == "h":
                kw["fontweight"] = "bold"
            elif style == "m":
                kw["family"] = MONO
            elif style == "n":
                kw["color"] = "0.3"
            if text:
                self.ax.text(fr.x + dx, self.y, text, **kw)
            if right:
                self.ax.text(fr.x + fr.width * block.value_frac, self.y, right, fontsize=size,
                             va="top", parse_math=False,
                             family=MONO if block.right_style == "m" else FONT)
            self.y -= LINE * size

    def extend(self, blocks: list[Block]) -> None:
        for b in blocks:
            self.add(b)


class NullAxes:
    """Axes that draw nothing: a dry layout pass measures and places, but sets no text."""

    def __getattr__(self, name: str):
        return lambda *a, **k: None


def spread(items: list[tuple[float, float]], lo: float, hi: float, gap: float) -> list[float]:
    """Centres for labels of half widths ``hw`` wanted at ``c`` ((c, hw) pairs), kept in
    [lo, hi] and apart by ``gap``; order kept."""
    order = sorted(range(len(items)), key=lambda i: items[i][0])
    pos = [0.0] * len(items)
    prev = lo - gap
    for i in order:
        c, hw = items[i]
        pos[i] = max(c, prev + gap + hw, lo + hw)
        prev = pos[i] + hw
    nxt = hi + gap
    for i in reversed(order):
        c, hw = items[i]
        pos[i] = min(pos[i], nxt - gap - hw, hi - hw)
        nxt = pos[i] - hw
    if sum(2 * hw for _, hw in items) + gap * (len(items) - 1) > hi - lo:
        return pos  # they do not fit: spread evenly over both ends rather than past hi
    prev = lo - gap
    for i in order:  # the backward pass may have pushed the first below lo: lift again
        c, hw = items[i]
        pos[i] = max(pos[i], prev + gap + hw, lo + hw)
        prev = pos[i] + hw
    return pos


def reside(labels: list[tuple], movable: set[str], lo: float, hi: float, space: float,
           width) -> list[tuple]:
    """Labels (text, x, y, side, datum letter) around a plate, with those of ``movable``
    texts moved from a bottom or top band whose labels (``width(text, letter)`` each, apart
    by ``space``) need more than ``hi - lo`` to the left or right band, the outermost first:
    otherwise the band runs past the plate's corners, across the witness lines of its width
    and the origin's label (a wafer at 1:5)."""
    out = list(labels)

    def used(side: str) -> float:
        mine = [lb for lb in out if lb[3] == side]
        return sum(width(t, dl) for t, _, _, _, dl in mine) + space * max(len(mine) - 1, 0)

    mid = (lo + hi) / 2
    for side in ("bottom", "top"):
        order = sorted((i for i, lb in enumerate(out) if lb[3] == side and lb[0] in movable),
                       key=lambda i: -abs(out[i][1] - mid))
        for i in order:
            if used(side) <= hi - lo:
                break
            t, x, y, _, dl = out[i]
            out[i] = (t, x, y, "left" if x < mid else "right", dl)
    return out
