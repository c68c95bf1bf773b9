"""Exact-scale artwork: one drawing in millimetres, written as PDF, SVG, DXF and GDSII.

An :class:`Artwork` is a page (the physical sheet, ``page_mm`` wide and high) with named
layers of dark (toner) regions. Every writer maps 1 mm of the drawing to 1 mm of the output:

* PDF (matplotlib): page = ``W/25.4 x H/25.4`` inch, the axes fill the figure with no margin
  and data limits ``[0, W] x [0, H]``; path simplification and snapping are off.
* SVG: ``width="Wmm" height="Hmm" viewBox="0 0 W H"``, so one user unit is 1 mm (y down,
  flipped from the drawing's y up).
* DXF (ezdxf): ``$INSUNITS = 4`` (mm), ``$MEASUREMENT = 1``, ``$EXTMIN``/``$EXTMAX`` the
  drawing's extents; each region is drawn once, as one solid HATCH whose boundary paths are
  its outer loop and its holes (no separate outline polylines, which a converter that fills
  closed polylines would fill, holes included), one DXF layer per artwork layer; dots are
  CIRCLEs (ELLIPSEs when x and y are scaled differently).
* GDSII (gdstk): user unit 1 um (``unit=1e-6`` m), database unit 1 nm, the layer numbers of
  :data:`GDS_LAYERS` (datatype 0; :func:`gds_layer_map` writes the map and the tone); holes
  are resolved into hole-free polygons with a boolean difference.

Regions are :class:`Piece` s: one counter-clockwise outer loop and clockwise holes inside it;
a layer is dark where any piece is dark (PDF and SVG fill all loops with the nonzero rule,
which gives exactly that union). Text is drawn as glyph outlines (DejaVu Sans, shipped with
matplotlib), so it mirrors and scales with everything else and needs no font on the printer.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from substrate.io import atomic_path, atomic_write_bytes, atomic_write_text

from .fiducials import circle_polygon

__all__ = ["Piece", "Layer", "Artwork", "PageTransform", "text_pieces", "text_size",
           "rect_piece", "ring_piece", "write_pdf", "write_svg", "write_dxf", "write_gds",
           "GDS_LAYERS", "gds_layer_map", "GDS_UNIT_M", "GDS_TONE"]

#: fixed layer numbers of the GDSII output (datatype 0)
GDS_LAYERS = {"outline": 1, "marks": 2, "verniers": 3, "pins": 4, "scale": 5, "text": 6,
              "lattice": 10}
#: cap height of DejaVu Sans, as a fraction of the font size (em)
_CAP_HEIGHT_EM = 0.729
#: glyphs are flattened at this font size; curves then stay within about 3e-3 em
_GLYPH_EM = 100.0
#: SVG coordinates are written with this many decimals (mm): 10 nm
_SVG_DECIMALS = 5
#: GDSII database unit (m) and user unit (m): 1 nm grid, coordinates in um
_GDS_PRECISION_M = 1e-9
GDS_UNIT_M = 1e-6
#: drawing millimetres per GDSII user unit
_GDS_PER_MM = 1e-3 / GDS_UNIT_M
#: chordal tolerance (mm) for circles drawn as polygons in the GDSII writer
_GDS_CIRCLE_TOL_MM = 2e-4
#: what a GDSII polygon is on the mask
GDS_TONE = ("polygons are dark: toner on film, chrome on a chrome-on-glass plate; everything "
            "not drawn is clear")
#: a fixed time stamp, so the same drawing gives the same bytes
_FIXED_DATE = (2000, 1, 1)


@dataclass(frozen=True)
class Piece:
    """A dark region: ``outer`` (M, 2) counter-clockwise, ``holes`` clockwise, inside it."""

    outer: np.ndarray
    holes: tuple[np.ndarray, ...] = ()

    def loops(self) -> list[np.ndarray]:
        return [self.outer, *self.holes]


@dataclass
class Layer:
    """Named layer: pieces, plus optional batches of dots (filled) or rings (outlined)."""

    name: str
    pieces: list[Piece] = field(default_factory=list)
    #: (N, 2) centres of filled circles of radii ``dot_r`` (x, y after scaling)
    dots: np.ndarray | None = None
    dot_r: tuple[float, float] = (0.0, 0.0)
    #: (N, 2) centres of circle outlines of radii ``ring_r``, line width ``ring_w``
    rings: np.ndarray | None = None
    ring_r: tuple[float, float] = (0.0, 0.0)
    ring_w: float = 0.0

    def add(self, pieces: Iterable[Piece]) -> None:
        self.pieces.extend(pieces)


@dataclass
class Artwork:
    """A page of layers, in page millimetres (x right, y up, origin at the lower left)."""

    page_mm: tuple[float, float]
    layers: list[Layer]
    title: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def layer(self, name: str) -> Layer:
        for lay in self.layers:
            if lay.name == name:
                return lay
        lay = Layer(name)
        self.layers.append(lay)
        return lay

    def transformed(self, t: PageTransform) -> Artwork:
        """The artwork after ``t`` (mirror and scale); loops stay counter-clockwise outside."""
        layers = []
        for lay in self.layers:
            new = Layer(lay.name, [t.piece(p) for p in lay.pieces])
            if lay.dots is not None:
                new.dots, new.dot_r = t.points(lay.dots), t.radii(lay.dot_r)
            if lay.rings is not None:
                new.rings, new.ring_r = t.points(lay.rings), t.radii(lay.ring_r)
                new.ring_w = lay.ring_w * math.sqrt(abs(t.ax * t.ay))
            layers.append(new)
        return replace(self, layers=layers)


@dataclass(frozen=True)
class PageTransform:
    """``x' = ax x + bx``, ``y' = ay y + by``: mirror and scale, both about the sheet centre.

    ``mirror`` (toner side down) maps x to ``W - x``; ``scale_x``/``scale_y`` are the
    printer's measured factors (printed length / drawn length), so the artwork is drawn
    ``1 / scale`` times as large about the centre and prints at exactly 1:1.
    """

    page_mm: tuple[float, float]
    mirror: bool = False
    scale_x: float = 1.0
    scale_y: float = 1.0

    @property
    def ax(self) -> float:
        return (-1.0 if self.mirror else 1.0) / self.scale_x

    @property
    def ay(self) -> float:
        return 1.0 / self.scale_y

    @property
    def bx(self) -> float:
        c = self.page_mm[0] / 2
        return c - self.ax * c

    @property
    def by(self) -> float:
        c = self.page_mm[1] / 2
        return c - self.ay * c

    def points(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        return xy * np.array([self.ax, self.ay]) + np.array([self.bx, self.by])

    def radii(self, r: tuple[float, float]) -> tuple[float, float]:
        return (abs(r[0] * self.ax), abs(r[1] * self.ay))

    def piece(self, p: Piece) -> Piece:
        flip = self.ax * self.ay < 0
        f = (lambda a: self.points(a)[::-1]) if flip else self.points
        return Piece(f(p.outer), tuple(f(h) for h in p.holes))


# -- shapes --------------------------------------------------------------------------------
def _signed_area(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.concatenate((x[1:], x[:1])), np.concatenate((y[1:], y[:1]))  # np.roll(., -1)
    return 0.5 * float(np.dot(x, yn) - np.dot(xn, y))


def rect_piece(x0: float, y0: float, x1: float, y1: float) -> Piece:
    x0, x1 = sorted((x0, x1))
    y0, y1 = sorted((y0, y1))
    return Piece(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=float))


def ring_piece(cx: float, cy: float, r_out: float, r_in: float, tol_mm: float) -> Piece:
    """An annulus (circles as polygons within ``tol_mm``)."""
    return Piece(circle_polygon(cx, cy, r_out, tol_mm),
                 (circle_polygon(cx, cy, r_in, tol_mm)[::-1],) if r_in > 0 else ())


def _inside(pt: np.ndarray, poly: np.ndarray) -> bool:
    x, y = pt
    xs, ys = poly[:, 0], poly[:, 1]
    xe, ye = np.roll(xs, -1), np.roll(ys, -1)
    cross = (ys > y) != (ye > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = xs + (y - ys) * (xe - xs) / (ye - ys)
    return bool(np.count_nonzero(cross & (x < xi)) % 2)


@lru_cache(maxsize=256)
def _glyph_pieces(text: str) -> tuple[tuple[Piece, ...], tuple[float, float, float, float]]:
    """Glyph outlines of ``text`` at cap height 1 (baseline y = 0), and their bounding box."""
    import matplotlib
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    font = FontProperties(fname=str(Path(matplotlib.get_data_path()) / "fonts/ttf/DejaVuSans.ttf"))
    tp = TextPath((0, 0), text, size=_GLYPH_EM, prop=font)
    k = 1.0 / (_GLYPH_EM * _CAP_HEIGHT_EM)
    loops, areas = [], []  # each loop's signed area computed once (a print line has hundreds)
    for p in tp.to_polygons(closed_only=True):
        p = np.asarray(p, dtype=float) * k
        if len(p) > 1 and bool(np.all(np.abs(p[0] - p[-1]) <= 1e-8 + 1e-5 * np.abs(p[-1]))):
            p = p[:-1]  # (np.allclose, written out: it is slow on two numbers)
        if len(p) >= 3:
            q = p[::-1]  # TrueType outers run clockwise: make them counter-clockwise
            a = _signed_area(q)
            if abs(_signed_area(p)) > 0:
                loops.append(q)
                areas.append(a)
    if not loops:
        return (), (0.0, 0.0, 0.0, 0.0)
    outers = [p for p, a in zip(loops, areas, strict=True) if a > 0]
    outer_areas = [a for a in areas if a > 0]
    holes = [p for p, a in zip(loops, areas, strict=True) if a < 0]
    owner: list[list[np.ndarray]] = [[] for _ in outers]
    lo = np.array([o.min(axis=0) for o in outers]).reshape(-1, 2)
    hi = np.array([o.max(axis=0) for o in outers]).reshape(-1, 2)
    order = sorted(range(len(outers)), key=lambda i: abs(outer_areas[i]))
    for h in holes:
        boxed = np.all(h[0] >= lo, axis=1) & np.all(h[0] <= hi, axis=1)
        for i in order:  # the smallest outer that contains the hole
            if boxed[i] and _inside(h[0], outers[i]):
                owner[i].append(h)
                break
    allp = np.concatenate(loops)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    pieces = tuple(Piece(o, tuple(owner[i])) for i, o in enumerate(outers))
    return pieces, (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def text_size(text: str, height_mm: float) -> tuple[float, float]:
    """Width and full height (ascender to descender) of ``text`` at cap height ``height_mm``."""
    _, (x0, y0, x1, y1) = _glyph_pieces(text)
    return ((x1 - x0) * height_mm, (y1 - y0) * height_mm)


def text_pieces(text: str, height_mm: float, x: float, y: float, *, angle_deg: float = 0.0,
                anchor: str = "center") -> list[Piece]:
    """Glyph outlines of ``text`` with cap height ``height_mm``.

    ``anchor``: ``"center"`` puts the centre of the text's box at (x, y); ``"left"`` puts the
    left end of the baseline there; ``"right"`` the right end. ``angle_deg`` turns the text
    counter-clockwise about that point (90: reading upwards).
    """
    pieces, (x0, y0, x1, y1) = _glyph_pieces(text)
    if anchor == "center":
        off = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    elif anchor == "left":
        off = np.array([x0, 0.0])
    elif anchor == "right":
        off = np.array([x1, 0.0])
    else:
        raise ValueError(f"anchor={anchor!r} must be center, left or right")
    a = math.radians(angle_deg)
    m = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]).T * height_mm
    shift = np.array([x, y]) - off @ m

    def f(p: np.ndarray) -> np.ndarray:
        return p @ m + shift

    return [Piece(f(p.outer), tuple(f(h) for h in p.holes)) for p in pieces]


# -- writers -------------------------------------------------------------------------------
def _fixed_datetime():
    from datetime import datetime

    return datetime(*_FIXED_DATE)


def write_pdf(art: Artwork, path: str | Path) -> Path:
    """PDF whose page is the sheet, 1 mm of drawing = 1 mm of paper."""
    import matplotlib
    from matplotlib.backends.backend_pdf import FigureCanvasPdf
    from matplotlib.figure import Figure
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MPath

    W, H = art.page_mm
    with matplotlib.rc_context({"path.simplify": False, "path.snap": False,
                                "pdf.compression": 6}):
        fig = Figure(figsize=(W / 25.4, H / 25.4), dpi=72)
        FigureCanvasPdf(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_autoscale_on(False)
        ax.set_xlim(0, W)
        ax.set_ylim(0, H)
        for lay in art.layers:
            loops = [lp for p in lay.pieces for lp in p.loops()]
            if loops:
                verts = np.concatenate([np.vstack([lp, lp[:1]]) for lp in loops])
                codes = np.concatenate([
                    np.r_[MPath.MOVETO, np.full(len(lp) - 1, MPath.LINETO), MPath.CLOSEPOLY]
                    for lp in loops]).astype(MPath.code_type)
                # add_artist, not add_patch: the limits are fixed, and updating them walks
                # every segment in Python
                ax.add_artist(PathPatch(MPath(verts, codes), facecolor="black",
                                        edgecolor="none", linewidth=0, snap=False,
                                        gid=lay.name))
            for centres, (rx, ry), fill in ((lay.dots, lay.dot_r, True),
                                            (lay.rings, lay.ring_r, False)):
                if centres is None or not len(centres):
                    continue
                # one marker (an ellipse of rx, ry) stamped at every centre: the PDF holds
                # it once, so 60,000 dimples stay fast
                r = max(rx, ry)
                unit = MPath.unit_circle()
                marker = MPath(unit.vertices * (rx / r, ry / r), unit.codes)
                ax.plot(centres[:, 0], centres[:, 1], linestyle="none", marker=marker,
                        markersize=2 * r / 25.4 * 72, color="black",
                        markerfacecolor="black" if fill else "none",
                        markeredgewidth=0 if fill else lay.ring_w / 25.4 * 72,
                        snap=False, gid=f"{lay.name}-{'dots' if fill else 'rings'}")
        buf = io.BytesIO()
        fig.savefig(buf, format="pdf", metadata={
            "Title": art.title, "Subject": art.meta.get("subject", ""),
            "Creator": "substrate (registration.artwork)", "CreationDate": None,
            "Keywords": "; ".join(f"{k}={v}" for k, v in art.meta.items() if k != "subject")})
    return atomic_write_bytes(path, buf.getvalue())


def _svg_num(a: np.ndarray) -> np.ndarray:
    return np.char.mod(f"%.{_SVG_DECIMALS}f", a)


def _svg_path(loops: list[np.ndarray], H: float) -> str:
    parts = []
    for lp in loops:
        xs, ys = _svg_num(lp[:, 0]), _svg_num(H - lp[:, 1])
        pts = np.char.add(np.char.add(xs, " "), ys)
        parts.append("M" + pts[0] + " L" + " ".join(pts[1:]) + " Z")
    return " ".join(parts)


def write_svg(art: Artwork, path: str | Path) -> Path:
    """SVG with width/height in mm and a viewBox in mm (one user unit = 1 mm)."""
    from xml.sax.saxutils import escape, quoteattr

    W, H = art.page_mm
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{W:g}mm" '
           f'height="{H:g}mm" viewBox="0 0 {W:g} {H:g}">',
           f"<title>{escape(art.title)}</title>",
           "<desc>" + escape("; ".join(f"{k}={v}" for k, v in art.meta.items())) + "</desc>"]
    for lay in art.layers:
        out.append(f'<g id={quoteattr(lay.name)} fill="#000" fill-rule="nonzero" stroke="none">')
        loops = [lp for p in lay.pieces for lp in p.loops()]
        if loops:
            out.append(f'<path d="{_svg_path(loops, H)}"/>')
        for centres, (rx, ry), fill in ((lay.dots, lay.dot_r, True),
                                        (lay.rings, lay.ring_r, False)):
            if centres is None or not len(centres):
                continue
            cx, cy = _svg_num(centres[:, 0]), _svg_num(H - centres[:, 1])
            style = "" if fill else f' fill="none" stroke="#000" stroke-width="{lay.ring_w:g}"'
            head = f'<ellipse rx="{rx:.{_SVG_DECIMALS}f}" ry="{ry:.{_SVG_DECIMALS}f}"{style} cx="'
            rows = np.char.add(np.char.add(np.char.add(head, cx), '" cy="'), cy)
            out.append("\n".join(np.char.add(rows, '"/>').tolist()))
        out.append("</g>")
    out.append("</svg>")
    return atomic_write_text(path, "\n".join(out) + "\n")


@contextmanager
def _ezdxf_fixed_meta() -> Iterator[None]:
    """While active, ezdxf writes no clock and no random GUID, so a drawing repeats its bytes."""
    import ezdxf

    old = ezdxf.options.write_fixed_meta_data_for_testing
    ezdxf.options.write_fixed_meta_data_for_testing = True
    try:
        yield
    finally:
        ezdxf.options.write_fixed_meta_data_for_testing = old


def write_dxf(art: Artwork, path: str | Path) -> Path:
    """DXF R2010, millimetres ($INSUNITS = 4); solid hatches with their outlines."""
    import ezdxf

    with _ezdxf_fixed_meta():  # new() stamps its "created by ... @ time" line
        doc = ezdxf.new("R2010", setup=False)
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1
    doc.header["$LUNITS"] = 2
    W, H = art.page_mm
    msp = doc.modelspace()
    lo, hi = _extents(art)
    msp.dxf.limmin, msp.dxf.limmax = (0.0, 0.0), (W, H)
    bulk: list[str] = []  # lattice circles, written as text (ezdxf objects: ~0.2 ms each)
    for lay in art.layers:
        if lay.name not in doc.layers:
            doc.layers.add(lay.name, color=7)
        attribs = {"layer": lay.name}
        for p in lay.pieces:
            hatch = msp.add_hatch(color=7, dxfattribs=attribs)
            hatch.paths.add_polyline_path(p.outer.tolist(), is_closed=True, flags=1)
            for h in p.holes:
                hatch.paths.add_polyline_path(h.tolist(), is_closed=True, flags=0)
        for centres, r in ((lay.dots, lay.dot_r), (lay.rings, lay.ring_r)):
            if centres is not None and len(centres):
                handles = [doc.entitydb.handles.next() for _ in range(len(centres))]
                bulk.append(_dxf_circles(centres, r, lay.name, handles, msp.layout_key))
    # ezdxf adds a CLASS per entity type in use by iterating a set, whose order changes with
    # Python's per-process string hashing: add them now and sort, so the bytes repeat
    doc.classes.add_required_classes(doc.dxfversion)
    doc.classes.classes = type(doc.classes.classes)(sorted(doc.classes.classes.items()))
    buf = io.StringIO()
    with _ezdxf_fixed_meta():
        doc.write(buf)
    # ezdxf writes the modelspace's extents, but takes (0, 0, 0) for "unset": set them here
    text = _dxf_header_point(buf.getvalue(), "$EXTMIN", (lo[0], lo[1], 0.0))
    text = _dxf_header_point(text, "$EXTMAX", (hi[0], hi[1], 0.0))
    if bulk:
        start = text.index("\n  2\nENTITIES\n")
        end = text.index("\n  0\nENDSEC\n", start)
        text = text[:end + 1] + "".join(bulk) + text[end + 1:]
    return atomic_write_text(path, text)


def _dxf_header_point(text: str, name: str, xyz: tuple[float, float, float]) -> str:
    """``text`` with the HEADER variable ``name`` (a 3-D point) set to ``xyz``."""
    head = f"\n  9\n{name}\n"
    i = text.index(head) + len(head)
    j = text.index("\n  9\n", i)
    value = "".join(f" {c}\n{v!r}\n" for c, v in zip((10, 20, 30), xyz, strict=True))
    return text[:i] + value.rstrip("\n") + text[j:]


def _extents(art: Artwork) -> tuple[tuple[float, float], tuple[float, float]]:
    """Lower-left and upper-right corners of everything drawn (the page if nothing is)."""
    boxes = []
    for lay in art.layers:
        boxes += [(p.outer.min(axis=0), p.outer.max(axis=0)) for p in lay.pieces]
        for centres, (rx, ry), w in ((lay.dots, lay.dot_r, 0.0),
                                     (lay.rings, lay.ring_r, lay.ring_w / 2)):
            if centres is not None and len(centres):
                r = np.array([rx + w, ry + w])
                boxes.append((centres.min(axis=0) - r, centres.max(axis=0) + r))
    if not boxes:
        return (0.0, 0.0), art.page_mm
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1]))


def _dxf_circles(centres: np.ndarray, r: tuple[float, float], layer: str, handles: list[str],
                 owner: str) -> str:
    """CIRCLE (or, when x and y radii differ, ELLIPSE) entities as DXF text."""
    rx, ry = r
    head = f"  0\n{{kind}}\n  5\n{{h}}\n330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n"
    if math.isclose(rx, ry, rel_tol=1e-12):
        tail = f" 30\n0.0\n 40\n{rx!r}\n"
        body = head.replace("{kind}", "CIRCLE") + "100\nAcDbCircle\n 10\n{x!r}\n 20\n{y!r}\n" + tail
    else:
        major = (rx, 0.0) if rx >= ry else (0.0, ry)
        tail = (f" 30\n0.0\n 11\n{major[0]!r}\n 21\n{major[1]!r}\n 31\n0.0\n"
                f" 40\n{min(rx, ry) / max(rx, ry)!r}\n 41\n0.0\n 42\n{2 * math.pi!r}\n")
        body = (head.replace("{kind}", "ELLIPSE")
                + "100\nAcDbEllipse\n 10\n{x!r}\n 20\n{y!r}\n" + tail)
    rows = zip(handles, centres.tolist(), strict=True)
    return "".join(body.format(h=h, x=x, y=y) for h, (x, y) in rows)


def gds_layer_map(art: Artwork, gds_name: str) -> str:
    """The layer map of :func:`write_gds` (KLayout's ``layer/datatype : name`` lines) with
    the units and the tone as comments."""
    lines = [f"# layer map of {gds_name}: user unit 1 um, database unit 1 nm",
             f"# tone: {GDS_TONE}"]
    for lay in art.layers:
        lines.append(f"{GDS_LAYERS.get(lay.name, 20)}/0 : {lay.name}")
    return "\n".join(lines) + "\n"


def write_gds(art: Artwork, path: str | Path, cell_name: str = "MASK") -> Path:
    """GDSII (gdstk): user unit 1 um, 1 nm grid; one layer number per artwork layer."""

    import gdstk

    lib = gdstk.Library("SUBSTRATE", unit=GDS_UNIT_M, precision=_GDS_PRECISION_M)
    cell = lib.new_cell(cell_name[:32])
    prec = _GDS_PRECISION_M / GDS_UNIT_M
    k = _GDS_PER_MM
    for lay in art.layers:
        num = GDS_LAYERS.get(lay.name, 20)
        for p in lay.pieces:
            if p.holes:
                cell.add(*gdstk.boolean([p.outer * k], [h * k for h in p.holes], "not",
                                        precision=prec, layer=num))
            else:
                cell.add(gdstk.Polygon(p.outer * k, layer=num))
        # lattice: one template cell per layer, referenced at every centre (small files)
        w = lay.ring_w / 2
        for centres, r, inner, tag in ((lay.dots, lay.dot_r, None, "DOT"),
                                       (lay.rings, (lay.ring_r[0] + w, lay.ring_r[1] + w),
                                        (lay.ring_r[0] - w, lay.ring_r[1] - w), "RIM")):
            if centres is None or not len(centres):
                continue
            tpl = lib.new_cell(f"{lay.name.upper()}_{tag}"[:32])
            tpl.add(gdstk.ellipse((0.0, 0.0), (r[0] * k, r[1] * k),
                                  inner_radius=None if inner is None else
                                  (inner[0] * k, inner[1] * k),
                                  tolerance=_GDS_CIRCLE_TOL_MM * k, layer=num))
            for c in (centres * k).tolist():
                cell.add(gdstk.Reference(tpl, tuple(c)))
    with atomic_path(path) as tmp:
        lib.write_gds(str(tmp), timestamp=_fixed_datetime())
    return Path(path)
