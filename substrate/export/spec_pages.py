"""The pages of the spec sheet's A4 PDF, from the numbers of
:func:`substrate.export.spec_sheet.spec_data`:

1. the drawing: plan view, section, lattice, the lens-array numbers, every tolerance and the
   title block;
2. the order: the twelve things a vendor needs besides the geometry, most important first
   (:func:`substrate.export.spec_order.order_sections`);
3. and on: which CAD form for which process, every file with its size and sha256, the
   height-map encodings and the fiducial coordinates.

All text goes through :class:`substrate.export.spec_layout.Flow`: measured, wrapped, never
overlapping, never cut, never below :data:`~substrate.export.spec_layout.MIN_PT`. Every page
carries a title block (page 1 the full ISO 7200 block, the others a reduced one) with the
status: DRAFT until the order is released. Page references in the text are tokens
``<<sheet:NAME>>`` that :func:`paginate` resolves from a dry run of the layout (the anchors
of :data:`ANCHORS`), so they always name the sheet the table is on.
"""

from __future__ import annotations

import re
from typing import Any

from ..model.design import Design
from .spec_drawing import (
    PLAN_BOX_PT,
    PLAN_PAD_PT,
    add_axes_pt,
    elevation_view,
    lattice_view,
    plan_scale,
    plan_view,
    projection_symbol,
    section_scale,
    section_view,
)
from .spec_layout import (
    MIN_PT,
    MONO,
    PAGE_PT,
    Block,
    Flow,
    Frame,
    NullAxes,
    heading,
    page_axes,
    para,
    rows,
    width_pt,
    wrap,
)
from .spec_order import order_sections
from .spec_route import route_page

__all__ = ["draw_pages", "paginate", "resolve", "ANCHORS", "status_of"]

#: the places other text refers to by sheet number
ANCHORS = ("plan", "tolerances", "coordinates", "order", "acceptance", "route", "cad_forms",
           "files", "height_maps", "fiducials")
_TOKEN = re.compile(r"<<sheet:([a-z_]+)>>")
_BODY = MIN_PT  # body text
#: marks listed with their coordinates on page 1 (more: the fiducial table's sheet)
_MAX_MARK_ROWS = 14
_SMALL = MIN_PT  # the smallest: file descriptions, hashes

_X0, _X1 = 36.0, PAGE_PT[0] - 30.0
_COL_GAP = 18.0
_HALF = (_X1 - _X0 - _COL_GAP) / 2
#: the title block (page 1, lower right): x, y, width, height in points
_TB = (_X0 + _HALF + _COL_GAP, 24.0, _HALF, 172.0)
#: the reduced title block of the other pages (bottom, full width) and the frames' bottom
_FOOT = (_X0, 18.0, _X1 - _X0, 26.0)
_BOTTOM = _FOOT[1] + _FOOT[3] + 10.0


def status_of(design: Design) -> str:
    """``draft`` or ``released`` (the order's status; draft when the order has none)."""
    return str(getattr(design.order, "status", "draft") or "draft")


def resolve(obj: Any, anchors: dict[str, int]) -> Any:
    """``obj`` with every ``<<sheet:NAME>>`` token replaced by ``sheet N``."""
    if isinstance(obj, str):
        return _TOKEN.sub(lambda m: f"sheet {anchors.get(m.group(1), 1)}", obj)
    if isinstance(obj, dict):
        return {k: resolve(v, anchors) for k, v in obj.items()}
    if isinstance(obj, list):
        return [resolve(v, anchors) for v in obj]
    if isinstance(obj, tuple):
        return tuple(resolve(v, anchors) for v in obj)
    return obj


def _g(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}"


def _header(ax, data: dict[str, Any], subtitle: str, page: int, pages: int) -> None:
    tb = data["title_block"]
    draft = " (DRAFT)" if tb["status"] == "draft" else ""
    title = f"{tb['part_number']} rev {tb['revision']}{draft}: {subtitle}"
    size = 12.0  # a long part number: the title shrinks to the page's width, not below 8 pt
    while size > 8.0 and width_pt(title, size, bold=True) > _X1 - _X0:
        size -= 0.5
    ax.text(_X0, PAGE_PT[1] - 26, title, fontsize=size, fontweight="bold", va="top",
            parse_math=False)
    ax.text(_X1, PAGE_PT[1] - 14, f"sheet {page} of {pages}", fontsize=MIN_PT, va="top",
            ha="right", parse_math=False, color="0.3")


def _per_row(counts: list[int]) -> str:
    """Dimples per row: every distinct count when few, else the range."""
    if len(counts) <= 3:
        return "/".join(map(str, counts))
    return f"{min(counts)} to {max(counts)}"


def _lens_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    la, lat = data["lens_array"], data["lattice"]
    fe = la["field_extent_mm"] or {}
    a, b = lat["a_mm"], lat["b_mm"]
    return [
        ("Arrangement", la["arrangement"]),
        ("Dimple (lens) diameter d", f"{la['lens_diameter_mm']:g} mm"),
        ("Pitch p (centre to centre)", f"{la['pitch_mm']:g} mm"),
        ("Row spacing", f"{la['row_spacing_mm']:.5g} mm"),
        ("Land (rim to rim)", f"{la['land_mm'] * 1e3:.4g} um"),
        ("Radius of curvature R", f"{la['radius_of_curvature_mm']:.4f} mm"),
        ("Sag h", f"{la['sag_um']:.2f} um"),
        ("Subtended angle theta", f"{la['subtended_angle_deg']:g} deg"),
        ("Focal length f = R/2", f"{la['radius_of_curvature_mm'] / 2:.4f} mm (concave mirror)"),
        ("Fill factor", f"{la['fill_factor']:.4f}"),
        ("Dimple count", f"{la['dimple_count']}"),
        ("Rows, dimples per row", f"{la['rows']} rows, {_per_row(la['dimples_per_row'])}"),
        ("Lattice vector a", f"({a[0]:.5g}, {a[1]:.5g}) mm"),
        ("Lattice vector b", f"({b[0]:.5g}, {b[1]:.5g}) mm"),
        ("Lattice phase", "centre = first dimple + i a + j b (Coordinates)"),
    ] + ([] if fe else [("Field", "no dimples")])


def _tolerance_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    tol, pos = data["tolerances"], data["order"]["position"]
    val, dr = data["order"]["values"], data["drawing"]
    return [
        ("General tolerances", dr["general_tolerance"]),
        ("Radius of curvature",
         f"+/- {tol['radius_pct']:g} % (+/- {tol['radius_mm'] * 1e3:.2f} um)"),
        ("Sag", f"+/- {tol['sag_um']:g} um"),
        ("Pitch, neighbours / cumulative",
         f"+/- {tol['pitch_um']:g} um / +/- {pos['cumulative_pitch_um']:g} um"),
        ("Position of each dimple", f"within {pos['position_um']:g} um (radius) of its "
                                    "theoretically exact position, relative to A|B|C"),
        ("Lattice rotation (against B)", f"<= {pos['rotation_deg']:g} deg"),
        ("Form error", f"RMS <= {tol['form_rms_um']:g} um, PV <= {val['form_pv_um']:g} um "
                       f"over the central {val['form_aperture_pct']:g} %"),
        ("Roughness", f"Sq <= {val['roughness_sq_nm']:g} nm"),
        ("Lighting direction", f"+/- {tol['lighting_deg']:g} deg"),
        ("Plate", f"outline +/- {val['outline_tol_mm']:g} mm, thickness "
                  f"+/- {val['thickness_tol_mm']:g} mm, flatness of A {val['flatness_um']:g} um"),
        ("Datums", dr["datum_short"]),
        ("Decision rule", "ISO 14253-1 with a guard band (k = 2), by substrate check "
                          "(acceptance: <<sheet:acceptance>>)"),
        ("", "after coating; the order (<<sheet:order>>) has the rest"),
    ]


def _coordinate_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    """Theoretically exact coordinates (ISO 1101 TED) of what the plan shows, part frame."""
    corner = ("the plate's bottom face" if data["substrate"]["outline"].get("shape") in (
        None, "rectangle") else "the plate's bounding box, on its bottom face")
    out = [("Origin O", f"(0, 0): lower-left corner of {corner}; x along W, y along H, z up "
                        "(every table uses these part coordinates)")]
    fe = data["lens_array"]["field_extent_mm"]
    if fe:
        out.append(("Field (rim extent)", f"x {fe['x_min']:.3f} to {fe['x_max']:.3f}, "
                    f"y {fe['y_min']:.3f} to {fe['y_max']:.3f}; "
                    f"{fe['x_max'] - fe['x_min']:.3f} x {fe['y_max'] - fe['y_min']:.3f}"))
    o = data["lattice"]["origin_mm"]
    out.append(("First dimple centre", f"({o[0]:.4f}, {o[1]:.4f})"))
    if len(data["fiducials"]) > _MAX_MARK_ROWS:
        ids = [str(f["id"]) for f in data["fiducials"]]
        return out + [("Marks", f"{len(ids)} marks and verniers ({ids[0]} ... {ids[-1]}): "
                                "their coordinates are in the fiducial table "
                                "(<<sheet:fiducials>>)")]
    for f in data["fiducials"]:
        x, y = float(f["x_mm"]), float(f["y_mm"])
        what = {"cross": "cross", "dot": "dot", "pin_hole": "pin hole", "pin_slot": "slot"
                }.get(f["kind"], "vernier x" if f["kind"] == "vernier_x" else "vernier y")
        extra = f", {f['count']} bars" if f.get("count") else f", {float(f['size_mm']):g} mm"
        out.append((f"{f['id']}", f"({x:.3f}, {y:.3f}), {what}{extra}"))
    return out


def _lighting_rows(lit: dict[str, Any]) -> list[tuple[str, str]]:
    out = [("Max normal tilt", f"{lit['max_normal_tilt_deg']:g} deg"),
           ("Lighting coverage", f"{lit['lighting_coverage_deg']:g} deg cone")]
    tid = lit["tolerance_in_degrees"]
    if tid:
        # one row: the four rows it was ran page 1 over by a line or two (a near-empty
        # continuation sheet on the default and A4)
        out.append(("Direction error at the tolerances",
                    f"{tid['combined_deg']:.3g} deg at most, of which radius alone "
                    f"{tid['from_radius_deg']:.3g} deg, sag alone {tid['from_sag_deg']:.3g} "
                    f"deg, both at their limits {tid['worst_case_deg']:.3g} deg"))
    return out


def _cell(ax, x: float, y: float, w: float, h: float, label: str, value: str, *,
          bold: bool = False, mono: bool = False) -> None:
    """A title-block cell: box, small grey label top left, value below it (wrapped)."""
    ax.plot([x, x + w, x + w, x, x], [y, y, y + h, y + h, y], color="k", lw=0.4)
    ax.text(x + 2.5, y + h - 1.5, label, fontsize=MIN_PT, va="top", parse_math=False,
            color="0.35")
    lines = wrap(value, w - 5, MIN_PT + 0.5, mono=mono, bold=bold)
    for k, line in enumerate(lines):
        ax.text(x + 2.5, y + h - 10.5 - k * 9.0, line, fontsize=MIN_PT + 0.5,
                va="top", parse_math=False, fontweight="bold" if bold else "normal",
                family=MONO if mono else "DejaVu Sans")


def _tb_grid(data: dict[str, Any], page: int, pages: int) -> list[tuple[float, list]]:
    """The title block's rows: (height, [(label, value, width, style)]), each row as high
    as its wrapped values need."""
    tb = data["title_block"]
    w = _TB[2]
    half = w / 2
    status = "DRAFT: not for manufacture" if tb["status"] == "draft" else "RELEASED"
    grid = [
        [("Title", tb["title"], w, "b")],
        [("Part number", tb["part_number"], half, ""), ("Revision", tb["revision"], half / 2, ""),
         ("Sheet", f"{page} of {pages}", half / 2, "")],
        [("Status", status, half, "b"), ("Quantity", f"{tb['quantity']}", half, "")],
        [("Material / coating", tb["material"], w, "")],
        [("Scale (plan view)", tb["scale"], half / 2, ""),
         ("Projection", "third angle", half, ""),
         ("Units", "mm", half / 2, "")],
        [("General tolerances", "ISO 2768-mK, ISO 8015 (see Tolerances)", w, "")],
        [("Design", tb["design"], w, "")],
        [("sha256 of the design table", tb["design_sha256"], w, "m")],
        [("Date", tb["date"], half, ""), ("Drawn", tb["drawn"], half, "")],
        [("Checked", "", half, ""), ("Approved", "", half, "")],
    ]
    out = []
    for cells in grid:
        n = max(len(wrap(v, cw - 5, MIN_PT + 0.5, mono=st == "m", bold=st == "b")) if v else 1
                for _, v, cw, st in cells)
        out.append((12.0 + 9.0 * n, cells))
    return out


def _tb_height(data: dict[str, Any]) -> float:
    return sum(h for h, _ in _tb_grid(data, 1, 1))


def _title_block(fig, data: dict[str, Any], page: int, pages: int) -> None:
    """The ISO 7200 title block of page 1: identification, status, scale, projection,
    general tolerances, the design's hash, and the fields the customer fills (date,
    checked, approved)."""
    grid = _tb_grid(data, page, pages)
    x, y, w, _ = _TB
    h = sum(rh for rh, _ in grid)
    ax = add_axes_pt(fig, x, y, w, h)
    ax.axis("off")
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    yy = h
    for rh, cells in grid:
        yy -= rh
        xx = 0.0
        for label, value, cw, style in cells:
            _cell(ax, xx, yy, cw, rh, label, value, bold=style == "b", mono=style == "m")
            if label == "Projection":
                projection_symbol(ax, xx + cw - 26, yy + rh / 2 - 3.0, 7.0)
            xx += cw
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="k", lw=0.9)


def _footer(fig, data: dict[str, Any], page: int, pages: int) -> None:
    """The reduced title block of every page after the first."""
    tb = data["title_block"]
    x, y, w, h = _FOOT
    ax = add_axes_pt(fig, x, y, w, h)
    ax.axis("off")
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    status = "DRAFT" if tb["status"] == "draft" else "RELEASED"
    cells = [("Part number", tb["part_number"], 0.30), ("Revision", tb["revision"], 0.10),
             ("Status", status, 0.14), ("Design", tb["design"], 0.32),
             ("Sheet", f"{page} of {pages}", 0.14)]
    xx = 0.0
    for label, value, frac in cells:
        _cell(ax, xx, 0, w * frac, h, label, value, bold=label == "Status")
        xx += w * frac


def _page1(pages: _Pages, ax, design: Design, data: dict[str, Any], new_page) -> None:
    fig, dry = pages.fig, pages.dry
    for i, line in enumerate(wrap(data["subtitle"], _X1 - _X0, MIN_PT)[:2]):
        ax.text(_X0, PAGE_PT[1] - 44 - i * 9, line, fontsize=MIN_PT, va="top",
                parse_math=False, color="0.3")
    od = data["order"]
    frame = "part face up (part coordinates)" if od["values"]["deliverable"] != "master" \
        else "master as in its files (mirrored)"
    ax.text(_X0, 770, f"Plan view: the {od['deliverable']['generation_name']}, {frame}",
            fontsize=8.5, fontweight="bold", va="top", parse_math=False)
    x2 = _X0 + 300
    sec = data["drawing"]["section_letter"]
    sec_box = (x2 + 24, 598, _X1 - x2 - 24, 160)
    ax.text(x2, 770, f"Section {sec}-{sec} (master), scale "
            f"{section_scale(design, sec_box[2:])[1]}", fontsize=8.5,
            fontweight="bold", va="top", parse_math=False)
    ax.text(x2, 566, "Lattice (vectors a, b)", fontsize=8.5, fontweight="bold", va="top",
            parse_math=False)
    legend = [("+", "mark (cross) F1-F4; o: dot"), ("|||", "vernier scale, x"),
              ("\u2261", "vernier scale, y"), ("-.-", "datum B (F1-F2)")]
    for i, (sym, txt) in enumerate(legend):
        yy = 552 - i * 11
        ax.text(x2 + 100, yy, sym, fontsize=MIN_PT, va="top", parse_math=False)
        ax.text(x2 + 120, yy, txt, fontsize=MIN_PT, va="top", parse_math=False)
    scale, _ = plan_scale(design)
    w, h = design.size_mm  # type: ignore[misc]
    ph = min(PLAN_BOX_PT[1], h * scale + 2 * PLAN_PAD_PT)
    plan_box = (_X0, 764 - ph, PLAN_BOX_PT[0], ph)
    elev_box = (_X0, plan_box[1] - 46, PLAN_BOX_PT[0], 44)
    if not dry:
        plan_view(fig, plan_box, design, data["fiducials"], od, data["drawing"])
        elevation_view(fig, elev_box, design, od, scale, data["drawing"])
        section_view(fig, sec_box, design, data["drawing"])
        lattice_view(fig, (x2, 468, 90, 90), design)
        _title_block(fig, data, 1, pages.total)
    frames = [Frame(_X0, min(elev_box[1] - 8, 458), 30, _HALF),
              Frame(_X0 + _HALF + _COL_GAP, 458, _TB[1] + _tb_height(data) + 10, _HALF)]
    flow = Flow(frames, ax, new_page)
    pages.flow = flow
    flow.add(heading("Tolerances (all on the deliverable)"))
    pages.mark("tolerances")
    flow.extend(rows(resolve(_tolerance_rows(data), data.get("sheets", {})), _HALF,
                     size=_BODY))
    flow.add(heading("Coordinates (mm, part frame, theoretically exact)"))
    pages.mark("coordinates")
    flow.extend(rows(resolve(_coordinate_rows(data), data.get("sheets", {})), _HALF,
                     size=_BODY, label_frac=0.3))
    flow.add(heading("Lens array (the deliverable, as used)"))
    flow.extend(rows(_lens_rows(data), _HALF, size=_BODY))
    flow.add(heading("Lighting (derived)"))
    flow.extend(rows(_lighting_rows(data["lighting"]), _HALF, size=_BODY))


def _cad_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    return [(r["process"], r["use"]) for r in data["cad_forms"]]


def _file_blocks(data: dict[str, Any], width: float) -> list[Block]:
    out = []
    for f in data["files"]:
        b = Block([(0.0, f["path"], _BODY, "m", f"{f['bytes']:,} bytes, {f['role']}")],
                  value_frac=0.62)
        b.lines.append((8.0, f["sha256"], _SMALL, "m", ""))
        desc = f["description"] + (f"; {f['frame']}" if f.get("frame") else "")
        b.lines += para(desc, width, size=_SMALL, style="n", indent=8.0).lines
        out.append(b)
    return out


def _meta_blocks(data: dict[str, Any], width: float) -> list[Block]:
    long_keys = ("encoding", "pixel_origin", "region", "format", "z_reference", "note", "tone",
                 "layers", "frame")
    out = []
    for m in data["height_maps"].values():
        out.append(para(m["path"], width, size=_BODY, style="m"))
        short = "; ".join(f"{k} = {_fmt(v)}" for k, v in m.items()
                          if k not in long_keys and k != "path")
        out.append(para(short, width, size=_SMALL, indent=8.0))
        out += [para(f"{k}: {_fmt(m[k])}", width, size=_SMALL, style="n", indent=8.0)
                for k in long_keys if k in m]
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return _g(v, 6)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "; ".join(f"{k} = {_fmt(x)}" for k, x in v.items())
    return str(v)


def _fiducial_blocks(data: dict[str, Any], width: float) -> list[Block]:
    w = data["substrate"]["plate_size_mm"][0]
    org = data["order"]["datums"]["origin_part_mm"]
    out = [para("id     kind         x_part    y_part    x_ABC     y_ABC   x_master  size",
                width, size=_BODY, style="m")]
    for f in data["fiducials"]:
        x, y = float(f["x_mm"]), float(f["y_mm"])
        out.append(para(f"{f['id']:6s} {f['kind']:10s} {x:9.3f} {y:9.3f} {x - org[0]:9.3f} "
                        f"{y - org[1]:9.3f} {w - x:9.3f}  {float(f['size_mm']):g}", width,
                        size=_BODY, style="m"))
    return out


def _order_page(pages: _Pages, flow: Flow, design: Design, data: dict[str, Any]) -> None:
    width = flow.frames[flow.i].width
    flow.add(para("Everything a vendor needs besides the geometry, numbered as the questions "
                  "it answers. (default): the built-in value, nobody set it in the design "
                  "file's [order] table; (default, derived): computed from the design.", width,
                  size=_BODY, style="n"))
    for title, items in resolve(order_sections(data["order"], design), data.get("sheets", {})):
        flow.add(heading(title, size=8.6))
        if title.split()[0] == "10":
            pages.mark("acceptance")
        flow.extend(rows(items, width, size=_BODY, label_frac=0.3 if items[0][0] else 0.0))


def _files_pages(pages: _Pages, flow: Flow, data: dict[str, Any]) -> None:
    width = flow.frames[flow.i].width
    flow.add(heading("Which CAD form for which process"))
    pages.mark("cad_forms")
    flow.extend(rows(_cad_rows(data), width, size=_BODY, label_frac=0.3))
    flow.add(heading("Files in the package (sha256)"))
    pages.mark("files")
    flow.add(para(data["frames_note"], width, size=_BODY, style="n"))
    flow.extend(_file_blocks(data, width))
    flow.add(para(data["files_note"] + "; manifest.json indexes every file.", width,
                  size=_SMALL, style="n"))
    if data["height_maps"]:
        flow.add(heading("Height maps, sag tables and GDS levels"))
        pages.mark("height_maps")
        flow.extend(_meta_blocks(data, width))
    if data["fiducials"]:
        flow.add(heading("Fiducials (mm): part coordinates, A|B|C frame, master's files"))
        pages.mark("fiducials")
        flow.extend(_fiducial_blocks(data, width))


class _Pages:
    """Opens pages from the caller's factory, numbered 'sheet n of total'; ``dry``: lays
    the text out without drawing (for the page count and the anchors)."""

    def __init__(self, factory, data: dict[str, Any], total: int, dry: bool = False):
        self.factory, self.data, self.total, self.dry = factory, data, total, dry
        self.n, self.fig, self.done = 0, None, None
        self.anchors: dict[str, int] = {}
        self.flow: Flow | None = None

    def mark(self, name: str) -> None:
        self.anchors.setdefault(name, self.n)

    def open(self, subtitle: str):
        self.close()
        self.n += 1
        if self.dry:
            self.fig, self.done = None, None
            return NullAxes()
        self.fig, self.done = self.factory()
        ax = page_axes(self.fig)
        _header(ax, self.data, subtitle, self.n, self.total)
        if self.n > 1:
            _footer(self.fig, self.data, self.n, self.total)
        return ax

    def close(self) -> None:
        if self.fig is not None:
            self.done(self.fig)
            self.fig = None

    def full(self, subtitle: str):
        """A ``new_page`` callback for :class:`Flow`: one full-width frame."""
        return lambda: (self.open(subtitle), [Frame(_X0, PAGE_PT[1] - 50, _BOTTOM, _X1 - _X0)])


def _draw(design: Design, data: dict[str, Any], page_factory, total: int, dry: bool
          ) -> _Pages:
    pages = _Pages(page_factory, data, total, dry)
    ax = pages.open("spec sheet, drawing")
    pages.mark("plan")
    _page1(pages, ax, design, data, pages.full("spec sheet, drawing (continued)"))
    for name, subtitle, fill in (
            ("order", "spec sheet, order", lambda f: _order_page(pages, f, design, data)),
            ("route", "spec sheet, route and tool", lambda f: route_page(f, design, data)),
            ("files", "spec sheet, files and encodings", lambda f: _files_pages(pages, f,
                                                                                  data))):
        new = pages.full(subtitle + " (continued)")
        ax = pages.open(subtitle)
        pages.mark(name)
        fill(Flow([Frame(_X0, PAGE_PT[1] - 50, _BOTTOM, _X1 - _X0)], ax, new))
    pages.close()
    return pages


def paginate(design: Design, data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, int]]:
    """``data`` with its sheet references resolved, and the anchors (``total``: the page
    count): dry layouts until the references and the count stop changing."""
    anchors: dict[str, int] = {}
    for _ in range(6):
        got = _draw(design, resolve({**data, "sheets": anchors}, anchors), None, 0, dry=True)
        new = {**got.anchors, "total": got.n}
        if new == anchors:
            break
        anchors = new
    return resolve({**data, "sheets": anchors}, anchors), anchors


def draw_pages(design: Design, data: dict[str, Any], page_factory, total: int) -> int:
    """Draw every page on figures from ``page_factory()`` (``(figure, done)``; ``done(fig)``
    saves a page); ``total`` is the page count printed on each. Returns the pages drawn."""
    return _draw(design, data, page_factory, total, dry=False).n
