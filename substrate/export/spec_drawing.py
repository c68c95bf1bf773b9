"""The pages of the spec sheet's A4 PDF, drawn with matplotlib from the numbers of
:func:`substrate.export.spec_sheet.spec_data` on figures the caller saves:

* page 1 (:func:`draw_page1`): plan view of the sheet (plate, dimple field, lattice
  orientation, fiducials and the datum), a true-scale section of one cap with diameter,
  pitch, radius of curvature, sag, subtended angle and land dimensioned, the lens-array
  numbers in a vendor's terms, the tolerances (the same ones the scan check uses), polarity
  and replication generation;
* page 2 on (:func:`draw_file_pages`): every file of the package with its size and sha256,
  the height-map encodings and the fiducial coordinates.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from ..model.design import Design
from ..model.surface import surface_height

__all__ = ["PAGE_IN", "FONT", "draw_page1", "draw_file_pages"]

#: A4 portrait (inch)
PAGE_IN = (8.27, 11.69)
#: above this many caps the plan view draws the field outline instead of every cap
MAX_PLAN_CAPS = 12_000
FONT = "DejaVu Sans"
_MONO = "DejaVu Sans Mono"


def _g(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}"


def _line(size: float) -> float:
    """Line spacing (page fraction) of text of this size on A4."""
    return size * 1.42 / 72 / PAGE_IN[1]


def _table(ax, x: float, y: float, rows: list[tuple[str, str]], *, title: str,
           width: float = 0.42, size: float = 7.5) -> float:
    """Label/value rows at page-fraction coordinates; returns the y below the table.

    A value too long to share its label's line goes on the next line, indented.
    """
    line = _line(size)
    ax.text(x, y, title, fontsize=size + 1.5, fontweight="bold", va="top", family=FONT)
    y -= _line(size + 1.5) * 1.2
    room = int(width * PAGE_IN[0] * 72 / (size * 0.55))  # characters across the column
    for label, value in rows:
        ax.text(x, y, label, fontsize=size, va="top", family=FONT)
        if len(label) + len(value) + 3 > room:
            for part in textwrap.wrap(value, room - 4):
                y -= line
                ax.text(x + 0.015, y, part, fontsize=size, va="top", family=FONT, color="0.2")
        else:
            ax.text(x + width, y, value, fontsize=size, va="top", ha="right", family=FONT)
        y -= line
    return y - line * 0.7


def _plan_view(ax, design: Design, fiducials: list[dict[str, Any]]) -> None:
    """The master as its files place it: mirrored from part coordinates (x -> W - x)."""
    from matplotlib.collections import EllipseCollection
    from matplotlib.patches import FancyArrowPatch, Rectangle

    w, h = design.size_mm  # type: ignore[misc]
    lat = design.lattice.mirrored_x(w)
    c = lat.centers
    d = design.dimple_diameter_mm
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1.2, color="black"))
    der = design.derived()
    fe = der.get("field_extent_mm")
    if fe:
        fe = dict(fe, x_min=w - fe["x_max"], x_max=w - fe["x_min"])
        ax.add_patch(Rectangle((fe["x_min"], fe["y_min"]), fe["x_max"] - fe["x_min"],
                               fe["y_max"] - fe["y_min"], fill=False, lw=0.6, ls="--",
                               color="0.4"))
    if 0 < len(c) <= MAX_PLAN_CAPS:
        ax.add_collection(EllipseCollection(
            np.full(len(c), d), np.full(len(c), d), np.zeros(len(c)), units="xy",
            offsets=c, offset_transform=ax.transData, facecolors="0.82",
            edgecolors="0.45", linewidths=0.15))
    elif fe:
        ax.add_patch(Rectangle((fe["x_min"], fe["y_min"]), fe["x_max"] - fe["x_min"],
                               fe["y_max"] - fe["y_min"], color="0.85", hatch="....", lw=0))
    # datum: origin and axes along the plate edges
    s = 0.16 * min(w, h)
    for dx, dy, lab in ((s, 0, "x"), (0, s, "y")):
        ax.add_patch(FancyArrowPatch((0, 0), (dx, dy), arrowstyle="-|>", mutation_scale=9,
                                     color="tab:blue", lw=1.2, clip_on=False))
        ax.text(dx * 1.08 + (0 if dx else -0.02 * w), dy * 1.08 + (0 if dy else -0.035 * h),
                lab, color="tab:blue", fontsize=8, ha="center", va="center")
    ax.plot([0], [0], "o", color="tab:blue", ms=4, clip_on=False)
    ax.text(-0.015 * w, -0.015 * h, "O", color="tab:blue", fontsize=8, ha="right", va="top")
    # lattice orientation: the two lattice vectors at the first centre
    if len(c) > 0:
        a, b = lat.basis
        scale = max(1.0, 0.09 * min(w, h) / design.pitch_mm)
        p0 = c[int(np.argmin(c[:, 0] + c[:, 1]))]
        for v, lab in ((a, "a"), (b, "b")):
            ax.add_patch(FancyArrowPatch(p0, p0 + v * scale, arrowstyle="-|>", mutation_scale=8,
                                         color="tab:red", lw=1.0))
            q = p0 + v * scale * 1.18
            ax.text(q[0], q[1], lab, color="tab:red", fontsize=7, ha="center", va="center")
    for f in fiducials:
        x, y = w - float(f["x_mm"]), float(f["y_mm"])  # the list is in part coordinates
        ax.plot([x], [y], marker="+", color="tab:green", ms=8, mew=1.2)
        ax.text(x, y + 0.035 * h, str(f.get("id", "")), fontsize=6, color="tab:green",
                ha="center", va="bottom")
    ax.set_xlim(-0.08 * w, 1.05 * w)
    ax.set_ylim(-0.1 * h, 1.04 * h)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)", fontsize=7)
    ax.set_ylabel("y (mm)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title("Plan view: the master as in its files (x = W - x_part)", fontsize=9,
                 loc="left")


def _dim(ax, p0, p1, text: str, *, offset=(0.0, 0.0), color="black", size=7, ha="center",
         va="bottom", text_at=None) -> None:
    """A dimension line with arrows at both ends and a label."""
    ax.annotate("", xy=p1, xytext=p0,
                arrowprops=dict(arrowstyle="<|-|>", lw=0.7, color=color, shrinkA=0, shrinkB=0,
                                mutation_scale=6))
    tx, ty = text_at if text_at is not None else ((p0[0] + p1[0]) / 2, (p0[1] + p1[1]) / 2)
    ax.text(tx + offset[0], ty + offset[1], text, fontsize=size, color=color, ha=ha, va=va)


def _section_view(ax, design: Design) -> None:
    """True-scale section of the master through one cap centre along a row."""
    from matplotlib.patches import Arc

    cap = design.cap
    p, d, r_s, sag = design.pitch_mm, design.dimple_diameter_mm, cap.radius_mm, cap.sag_mm
    t = design.base_thickness_mm
    half_th = math.radians(design.subtended_angle_deg) / 2
    c = design.lattice.centers
    # the cap nearest the plate centre, its row neighbour at +a
    w, h = design.size_mm  # type: ignore[misc]
    k = int(np.argmin(np.hypot(c[:, 0] - w / 2, c[:, 1] - h / 2))) if len(c) else 0
    centre = c[k] if len(c) else np.array([w / 2, h / 2])
    a_hat = design.lattice.directions()[0]
    u = np.linspace(-1.55 * p, 1.55 * p, 1601)
    pts = centre[None, :] + u[:, None] * a_hat[None, :]
    z = surface_height(design, pts[:, 0], pts[:, 1], "master") - t  # height above plate top
    below = -(r_s - sag) - 0.12 * r_s
    ax.fill_between(u, z, below, color="0.88", lw=0)
    ax.plot(u, z, color="black", lw=1.0)
    zc = sag - r_s  # sphere centre, relative to the plate top
    rim = d / 2
    # subtended angle: rays from the sphere centre to both rims, and the arc
    for sgn in (-1, 1):
        ax.plot([0, sgn * rim], [zc, 0], color="tab:red", lw=0.6, ls="--")
    ax.add_patch(Arc((0, zc), 0.5 * r_s, 0.5 * r_s, theta1=90 - math.degrees(half_th),
                     theta2=90 + math.degrees(half_th), color="tab:red", lw=0.8))
    ax.text(0, zc + 0.29 * r_s, f"\u03b8 = {design.subtended_angle_deg:g}\u00b0",
            color="tab:red", fontsize=7, ha="center", va="bottom")
    ax.plot([0], [zc], "+", color="tab:red", ms=6)
    # radius of curvature: centre to a point on the cap at 25 deg off axis
    phi = -0.55 * half_th
    tip = (r_s * math.sin(phi), zc + r_s * math.cos(phi))
    ax.annotate("", xy=tip, xytext=(0, zc),
                arrowprops=dict(arrowstyle="-|>", lw=0.7, color="tab:purple", mutation_scale=7))
    ax.text(tip[0] * 0.55 - 0.03 * p, zc + (tip[1] - zc) * 0.5, f"R = {r_s:.4f} mm",
            color="tab:purple", fontsize=7, ha="right", va="center")
    # diameter, pitch, land above; sag at the side
    top = sag + 0.12 * p
    _dim(ax, (-rim, top), (rim, top), f"d = {d:g} mm")
    ax.plot([-rim, -rim], [0, top + 0.02 * p], color="0.5", lw=0.4)
    ax.plot([rim, rim], [0, top + 0.02 * p], color="0.5", lw=0.4)
    top2 = top + 0.17 * p
    _dim(ax, (0, top2), (p, top2), f"pitch p = {p:g} mm")
    ax.plot([0, 0], [sag, top2 + 0.02 * p], color="0.5", lw=0.4)
    ax.plot([p, p], [sag, top2 + 0.02 * p], color="0.5", lw=0.4)
    land = design.land_mm
    ax.annotate(f"land = {land * 1e3:.4g} um", xy=(rim + land / 2, 0.0),
                xytext=(rim + 0.02 * p, -0.30 * r_s), fontsize=7, ha="left", va="top",
                arrowprops=dict(arrowstyle="-", lw=0.5, color="0.3"))
    # sag, on the left neighbour (same cap shape), labelled above its apex
    _dim(ax, (-p, 0), (-p, sag), "")
    ax.text(-p, sag + 0.03 * p, f"sag h = {sag * 1e3:.1f} um", fontsize=7, ha="center",
            va="bottom")
    ax.axhline(0, color="0.5", lw=0.4, ls=":")
    ax.set_xlim(-1.55 * p, 1.55 * p)
    ax.set_ylim(below, top2 + 0.16 * p)
    ax.set_aspect("equal")
    ax.set_xlabel("along a row (mm)", fontsize=7)
    ax.set_ylabel("z above plate top (mm)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title("Section through one cap (master, true scale)", fontsize=9, loc="left")


def _lens_rows(la: dict[str, Any]) -> list[tuple[str, str]]:
    fe = la["field_extent_mm"] or {}
    return [
        ("Arrangement", la["arrangement"].replace(", every", "; every")),
        ("Lens (dimple) diameter", f"{la['lens_diameter_mm']:g} mm"),
        ("Pitch (centre to centre)", f"{la['pitch_mm']:g} mm"),
        ("Row spacing", f"{la['row_spacing_mm']:.5g} mm"),
        ("Land (rim to rim)", f"{la['land_mm'] * 1e3:.4g} um"),
        ("Radius of curvature", f"{la['radius_of_curvature_mm']:.4f} mm"),
        ("Sag", f"{la['sag_um']:.2f} um"),
        ("Subtended angle", f"{la['subtended_angle_deg']:g} deg"),
        ("Fill factor", f"{la['fill_factor']:.4f}"),
        ("Dimple count", f"{la['dimple_count']}"),
        ("Rows x dimples per row", f"{la['rows']} x {'/'.join(map(str, la['dimples_per_row']))}"),
        ("Field extent x", f"{fe.get('x_min', 0):.3f} to {fe.get('x_max', 0):.3f} mm"),
        ("Field extent y", f"{fe.get('y_min', 0):.3f} to {fe.get('y_max', 0):.3f} mm"),
        ("Field size", f"{la['field_size_mm'][0]:.3f} x {la['field_size_mm'][1]:.3f} mm"
         if la["field_size_mm"] else "-"),
    ]


def _plate_rows(sub: dict[str, Any]) -> list[tuple[str, str]]:
    return [
        ("Plate (array size)", f"{sub['plate_size_mm'][0]:g} x {sub['plate_size_mm'][1]:g} mm"),
        ("Plate thickness", f"{sub['thickness_mm']:g} mm"),
        ("Margin (plate edge to field)", f"{sub['margin_mm']:g} mm"),
        ("Substrate material", "to agree with the vendor"),
    ]


def _lighting_rows(lit: dict[str, Any]) -> list[tuple[str, str]]:
    rows = [
        ("Max normal tilt", f"{lit['max_normal_tilt_deg']:g} deg"),
        ("Max light angle", f"{lit['max_light_angle_deg']:g} deg"),
        ("Lighting coverage", f"{lit['lighting_coverage_deg']:g} deg"),
    ]
    tid = lit["tolerance_in_degrees"]
    if tid:
        if "worst_case_deg" in tid:
            rows.append(("Direction error at the tolerances (worst)",
                         f"{tid['worst_case_deg']:.3g} deg"))
        for k in ("from_radius_deg", "from_sag_deg"):
            if k in tid:
                rows.append((f"  from the {k[5:-4]} tolerance alone", f"{tid[k]:.3g} deg"))
    return rows


def _tolerance_rows(tol: dict[str, Any]) -> list[tuple[str, str]]:
    return [
        ("Radius of curvature",
         f"+/- {tol['radius_pct']:g} % (+/- {tol['radius_mm'] * 1e3:.2f} um)"),
        ("Sag", f"+/- {tol['sag_um']:g} um"),
        ("Pitch", f"+/- {tol['pitch_um']:g} um"),
        ("Form error (RMS)", f"<= {tol['form_rms_um']:g} um"),
        ("Lighting direction", f"+/- {tol['lighting_deg']:g} deg"),
    ]


def _replication_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for r in data["replication"]:
        kinds = ", ".join(sorted({Path(f).suffix.lstrip(".") for f in r["files"]})) or "none built"
        rows.append((f"{r['generation']} ({r['polarity']})", f"model {r['model_polarity']}"))
        rows.append((f"  {r['shape']}", ""))
        rows.append(("  files", kinds))
    rows.append(
        (f"Design polarity: {data['polarity']} (each moulding reverses the surface)", ""))
    return rows


def _datum_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    dat = data["datum"]
    return [
        ("Origin O", dat["origin"]),
        ("Axes", dat["axes"]),
        ("Frames", "master files mirrored: x = W - x_part"),
        ("Plate top", f"z = {dat['plate_top_z_mm']:g} mm"),
        ("Fiducials", f"{len(data['fiducials'])}, coordinates on page 2" if data["fiducials"]
         else "none in this build"),
    ]


def _file_rows(data: dict[str, Any], y: float) -> list[tuple[str, str]]:
    """The files, what a vendor makes the part from first, as many as fit below ``y``."""
    files = sorted(data["files"], key=lambda f: (_VENDOR_ORDER.get(f["role"], 99), f["path"]))
    rows = [(f["path"], f"{f['bytes'] / 1e6:.1f} MB" if f["bytes"] >= 1e6
             else f"{f['bytes'] / 1e3:.1f} kB") for f in files]
    fits = max(2, int((y - 0.02 - _line(8.3) * 1.2) / _line(6.8)))
    if len(rows) > fits:
        rows = rows[: fits - 1] + [(f"... and {len(rows) - fits + 1} more", "page 2")]
    return rows


def draw_page1(fig, design: Design, data: dict[str, Any]) -> None:
    """Page 1: plan, section and the numbers, on an A4 figure."""
    la = data["lens_array"]
    fig.text(0.06, 0.975, data["title"], fontsize=14, fontweight="bold", va="top")
    fig.text(0.06, 0.952,
             f"{la['type']}; design sha256 {data['design_sha256'][:16]}; "
             f"substrate {data['tool']['version']}; all lengths mm unless marked",
             fontsize=7, va="top", color="0.3")
    _plan_view(fig.add_axes((0.08, 0.585, 0.40, 0.345)), design, data["fiducials"])
    _section_view(fig.add_axes((0.57, 0.62, 0.39, 0.31)), design)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))  # page-fraction coordinates for the text
    ax.axis("off")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    left, right, top = 0.06, 0.54, 0.545
    y = _table(ax, left, top, _lens_rows(la), title="Lens array")
    y = _table(ax, left, y, _plate_rows(data["substrate"]), title="Substrate")
    y_left = _table(ax, left, y, _lighting_rows(data["lighting"]), title="Lighting (derived)")
    y = _table(ax, right, top, _tolerance_rows(data["tolerances"]),
               title="Tolerances (the scan check applies these)")
    y = _table(ax, right, y, _replication_rows(data), title="Polarity and replication", size=7.0)
    y = _table(ax, right, y, _datum_rows(data), title="Datum", size=7.0)
    _table(ax, right, y, _file_rows(data, y), title="Files in this package (sha256: page 2)",
           size=6.8)
    _table(ax, left, y_left, _vendor_notes(data), title="For the vendor", size=6.8)


#: page-1 order of the files: what the part is made from first
_VENDOR_ORDER = {r: i for i, r in enumerate((
    "master_step", "substrate_step", "master_stl", "substrate_stl", "heightmap_png",
    "heightmap_tiff", "zemax_grid_sag", "sag_xyz", "preview_sheet_png", "preview_closeup_png",
))}


def _vendor_notes(data: dict[str, Any]) -> list[tuple[str, str]]:
    """Short lines on the formats in the package (the details are on page 2)."""
    hm = data["height_maps"]
    out = []
    kinds = sorted({Path(f["path"]).suffix.lstrip(".").upper() for f in data["files"]
                    if f["role"].endswith(("_step", "_stl"))})
    if kinds:
        out.append(("CAD", f"{', '.join(kinds)} in mm, one solid per polarity"))
    if "heightmap_png" in hm:
        m = hm["heightmap_png"]
        out.append(("Height map", f"16-bit PNG, {m['width_px']} x {m['height_px']} px of "
                    f"{m['pixel_um']:g} um, {m['height_um_per_level']:.5g} um per level"))
        out.append(("  level 0", f"z = {m['height_at_level_0_mm']:g} mm ({m['polarity']})"))
    for role, name in (("zemax_grid_sag", "Zemax grid sag"), ("sag_xyz", "x-y-z sag (um)")):
        if role in hm:
            m = hm[role]
            out.append((name, f"{m['points_x']} x {m['points_y']} points of {m['pixel_um']:g} um, "
                        f"{m['region_mm'][0]:.3g} mm around one cap"))
    if hm:
        out.append(("Sag sign", "height above the plate top, + for the master's caps"))
    return out


def _fmt_meta(v: Any) -> str:
    if isinstance(v, float):
        return _g(v, 6)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt_meta(x) for x in v) + "]"
    return str(v)


#: (indent, text, size, style, right-hand text); style: "h" heading, "m" mono, "n" note, "" plain
_Line = tuple[float, str, float, str, str]


def _files_lines(data: dict[str, Any]) -> list[_Line]:
    """Everything after page 1 as lines of text, flowed onto as many pages as it needs."""
    out: list[_Line] = [(0, "Files in the package (sha256)", 9, "h", "")]
    for f in data["files"]:
        out.append((0, f["path"], 7, "m", f"{f['bytes']:,} bytes  {f['role']}"))
        out.append((0.02, f["sha256"], 6.3, "m", textwrap.shorten(f["description"], 84)))
    out.append((0, data["files_note"] + "; manifest.json indexes every file.", 6.5, "n", ""))
    if data["height_maps"]:
        out.append((0, "Height maps and sag tables", 9, "h", ""))
        long_keys = ("encoding", "pixel_origin", "region", "format", "z_reference", "note")
        for m in data["height_maps"].values():
            out.append((0, m["path"], 7, "m", ""))
            line = "; ".join(f"{k} = {_fmt_meta(v)}" for k, v in m.items()
                             if k not in long_keys and k != "path")
            out += [(0.02, t, 6.3, "", "") for t in textwrap.wrap(line, 150)]
            for k in long_keys:
                if k in m:
                    out += [(0.02, t, 6.3, "n", "") for t in textwrap.wrap(f"{k}: {m[k]}", 150)]
    if data["fiducials"]:
        w = data["substrate"]["plate_size_mm"][0]
        out.append((0, "Fiducials (mm; x in part coordinates and in the master's files)", 9,
                    "h", ""))
        for f in data["fiducials"]:
            x = float(f["x_mm"])
            out.append((0, f"{f.get('id', ''):5s} {f.get('kind', ''):10s} x_part = {x:8.3f}  "
                        f"x_master = {w - x:8.3f}  y = {float(f['y_mm']):8.3f}  "
                        f"size = {float(f.get('size_mm', 0)):g}", 7, "m", ""))
    return out


def _flow(fig_factory, title: str, lines: list[_Line]) -> int:
    """Draw lines top to bottom on A4 pages from fig_factory(); returns the page count."""
    pages = 0
    i = 0
    while i < len(lines) or pages == 0:
        fig, done = fig_factory()
        pages += 1
        fig.text(0.06, 0.975, title + (" (continued)" if pages > 1 else ""), fontsize=12,
                 fontweight="bold", va="top")
        ax = fig.add_axes((0.06, 0.03, 0.90, 0.92))
        ax.axis("off")
        y = 1.0
        while i < len(lines):
            indent, text, size, style, right = lines[i]
            step = size / 7.0 * 0.0132 + (0.012 if style == "h" else 0.0)
            if y - step < 0.0:
                break
            if style == "h" and y < 1.0:
                y -= 0.012
            kw: dict[str, Any] = dict(fontsize=size, va="top")
            if style == "h":
                kw["fontweight"] = "bold"
            elif style == "m":
                kw["family"] = _MONO
            elif style == "n":
                kw["color"] = "0.35"
            ax.text(indent, y, text, **kw)
            if right:
                ax.text(1.0, y, right, fontsize=size, va="top", ha="right",
                        color="0.35" if size < 7 else "black")
            y -= step
            i += 1
        done(fig)
    return pages


def draw_file_pages(fig_factory, data: dict[str, Any]) -> int:
    """The files, encodings and fiducials on as many pages as they need; ``fig_factory()``
    returns ``(figure, done)`` and ``done(figure)`` is called once a page is full. Returns
    the page count."""
    return _flow(fig_factory, f"{data['title']}: files and encodings", _files_lines(data))
