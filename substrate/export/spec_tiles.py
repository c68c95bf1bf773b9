"""The spec sheet of a set of tiles (``substrate tiles``): one A4 PDF for the whole set, from
the tile index (:func:`substrate.pipeline.tile_jobs.index_dict`) and the tile outlines.

Sheet 1 draws the sheet with every tile's outline, the seams and the tile ids, the sheet's
marks; then the seam and join rule with its tolerances, and per tile its id, sheet offset,
size, dimple count, its own datum features (dimples D1 and D2 of its lowest row: every tile
carries a whole A|B|C frame, marks or not) and the sheet's marks it holds. Every page carries
a reduced title block with the status (DRAFT until the order is released). Text is flowed
and measured like the part's sheet (:mod:`substrate.export.spec_layout`), never below 7 pt.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write_bytes
from ..model.design import Design
from ..model.route import default_part_number
from ..version import __version__
from .spec_layout import (
    FONT,
    MIN_PT,
    PAGE_PT,
    Flow,
    Frame,
    heading,
    page_axes,
    para,
    rows,
    width_pt,
)

__all__ = ["write_tiles_sheet", "part_number"]

_X0, _X1 = 36.0, PAGE_PT[0] - 30.0
_FOOT = (_X0, 18.0, _X1 - _X0, 26.0)


def part_number(sheet: Design) -> str:
    """The set's part number: the order's, else the sheet's name and the first digits of its
    geometry hash (as the part's sheet): different geometry, different part number."""
    return sheet.order.part_number or default_part_number(sheet)


def _status(sheet: Design) -> str:
    return str(getattr(sheet.order, "status", "draft") or "draft")


def _footer(fig, sheet: Design, page: int, pages: int) -> None:
    x, y, w, h = _FOOT
    ax = fig.add_axes((x / PAGE_PT[0], y / PAGE_PT[1], w / PAGE_PT[0], h / PAGE_PT[1]))
    ax.axis("off")
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    o = sheet.order
    cells = [("Part number", part_number(sheet), 0.30), ("Revision", o.revision, 0.10),
             ("Status", "DRAFT" if _status(sheet) == "draft" else "RELEASED", 0.14),
             ("Design", f"{sheet.name} (tiles)", 0.32), ("Sheet", f"{page} of {pages}", 0.14)]
    xx = 0.0
    for label, value, frac in cells:
        cw = w * frac
        ax.plot([xx, xx + cw, xx + cw, xx, xx], [0, 0, h, h, 0], color="k", lw=0.4)
        ax.text(xx + 2.5, h - 1.5, label, fontsize=MIN_PT, va="top", color="0.35",
                parse_math=False)
        ax.text(xx + 2.5, h - 10.5, value, fontsize=MIN_PT + 0.5, va="top", parse_math=False,
                fontweight="bold" if label == "Status" else "normal")
        xx += cw


def _plan(fig, sheet: Design, index: dict[str, Any], polys: list[np.ndarray]) -> float:
    """The sheet, its tiles and seams, in a box under the header; returns the box's bottom."""
    W, H = sheet.size_mm  # type: ignore[misc]
    bw, bh = _X1 - _X0, 330.0
    s = min((bw - 60) / W, (bh - 40) / H)
    top = PAGE_PT[1] - 70
    ax = fig.add_axes((_X0 / PAGE_PT[0], (top - bh) / PAGE_PT[1], bw / PAGE_PT[0],
                       bh / PAGE_PT[1]))
    ax.axis("off")
    ax.set_xlim(W / 2 - bw / s / 2, W / 2 + bw / s / 2)
    ax.set_ylim(H / 2 - bh / s / 2, H / 2 + bh / s / 2)
    ax.plot([0, W, W, 0, 0], [0, 0, H, H, 0], color="k", lw=1.0)
    for p in polys:
        q = np.vstack([p, p[:1]])
        ax.plot(q[:, 0], q[:, 1], color="tab:blue", lw=0.35)
    for t, p in zip(index["tiles"], polys, strict=True):
        off = np.asarray(t["offset_mm"])
        for k in ("D1_mm", "D2_mm"):  # each tile's datum dimples
            x, y = np.asarray(t["datums"][k]) + off
            ax.plot([x], [y], marker="^", ms=3.5, color="k", mew=0)
        c = (p.min(axis=0) + p.max(axis=0)) / 2
        lab = str(t["id"])
        if width_pt(lab, MIN_PT) + 4 < (p[:, 0].max() - p[:, 0].min()) * s:
            ax.text(c[0], c[1], lab, fontsize=MIN_PT, ha="center", va="center",
                    parse_math=False, color="tab:blue")
    ax.text(W / 2, -14.0 / s, f"sheet {W:g} x {H:g} mm, {index['shape']['rows']} x "
            f"{index['shape']['columns']} tiles (ids in blue; seams along the middle of the "
            "land; triangles: each tile's datum dimples D1, D2)", fontsize=MIN_PT, ha="center",
            va="top", parse_math=False)
    return top - bh


def _tile_rows(index: dict[str, Any]) -> list[tuple[str, str]]:
    out = []
    for t in index["tiles"]:
        d = t["datums"]
        marks = ", ".join(d["marks"]) or "none of the sheet's"
        out.append((f"{t['id']}  {t['name']}",
                    f"offset ({t['offset_mm'][0]:.4f}, {t['offset_mm'][1]:.4f}), "
                    f"{t['size_mm'][0]:.3f} x {t['size_mm'][1]:.3f} mm, {t['dimple_count']} "
                    f"dimples; D1 ({d['D1_mm'][0]:.4f}, {d['D1_mm'][1]:.4f}), D2 "
                    f"({d['D2_mm'][0]:.4f}, {d['D2_mm'][1]:.4f}) in the tile frame; marks: "
                    f"{marks}"))
    return out


def _pages(sheet: Design, index: dict[str, Any], polys: list[np.ndarray], factory,
           total: int) -> int:
    state = {"n": 0, "fig": None, "done": None}

    def open_page():
        if state["fig"] is not None:
            state["done"](state["fig"])
        state["fig"], state["done"] = factory()
        state["n"] += 1
        ax = page_axes(state["fig"])
        draft = " (DRAFT)" if _status(sheet) == "draft" else ""
        ax.text(_X0, PAGE_PT[1] - 26, f"{part_number(sheet)} rev "
                f"{sheet.order.revision}{draft}: tiles of the sheet", fontsize=12,
                fontweight="bold", va="top", parse_math=False)
        _footer(state["fig"], sheet, state["n"], total)
        return ax

    ax = open_page()
    bottom = _plan(state["fig"], sheet, index, polys)
    width = _X1 - _X0
    flow = Flow([Frame(_X0, bottom - 10, _FOOT[1] + _FOOT[3] + 10, width)], ax,
                lambda: (open_page(), [Frame(_X0, PAGE_PT[1] - 50, _FOOT[1] + _FOOT[3] + 10,
                                             width)]))
    j = index["join"]
    flow.add(heading("Seams and join"))
    flow.add(para(j["text"], width, size=MIN_PT))
    flow.add(heading("Each tile: its frame, its datums, what it holds"))
    flow.add(para("Datums of every tile: A its back face; B the line through the centres of "
                  "dimples D1 and D2 (first and last dimple of its lowest row); C the centre "
                  "of D1. Tile frame: the tile's bounding box lower-left at (0, 0); sheet "
                  "position = offset + tile frame. Substrate files are in the tile frame, "
                  "master files mirrored in it (x -> w - x). Files per tile: tiles.csv; "
                  f"their sha256: each tile's tile.json. substrate {__version__}.", width,
                  size=MIN_PT, style="n"))
    flow.extend(rows(_tile_rows(index), width, size=MIN_PT, label_frac=0.22))
    state["done"](state["fig"])
    return state["n"]


def write_tiles_sheet(sheet: Design, index: dict[str, Any], polys: list[np.ndarray],
                      path: str | Path) -> Path:
    """The set's spec sheet as an A4 PDF (deterministic bytes: no dates)."""
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    rc = {"pdf.fonttype": 42, "font.family": FONT, "svg.hashsalt": "substrate",
          "pdf.compression": 6, "path.simplify": False}
    size_in = (PAGE_PT[0] / 72, PAGE_PT[1] / 72)
    buf = io.BytesIO()
    with matplotlib.rc_context(rc):
        total = _pages(sheet, index, polys, lambda: (Figure(figsize=size_in), lambda f: None),
                       0)
        meta = {"Title": f"Tiles of {sheet.name}", "Creator": f"substrate {__version__}",
                "Producer": f"substrate {__version__} (matplotlib)", "CreationDate": None,
                "ModDate": None}
        with PdfPages(buf, metadata=meta) as pdf:
            _pages(sheet, index, polys, lambda: (Figure(figsize=size_in), pdf.savefig), total)
    return atomic_write_bytes(path, buf.getvalue())
