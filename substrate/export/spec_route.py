"""The route part of the spec sheet: the original and each generation to the deliverable
(polarity, frame, the files and scale each vendor works from), whether the origination can
make this design (and the table of every origination), the tool the deliverable is made on
(the master or shim: outline, thickness, flange, back), the reference temperature and the
replica's thermal expansion beside the pitch tolerances; as JSON-ready data
(:func:`route_data`) and label/value rows (:func:`route_rows`), and the tool drawn in plan
and section (:func:`draw_tool`).
"""

from __future__ import annotations

from typing import Any

from ..model.design import Design
from ..model.route import STEPS, route_of, route_table

__all__ = ["route_data", "route_rows", "tool_data", "thermal_data", "draw_tool", "route_page",
           "REFERENCE_TEMPERATURE_C"]

#: ISO 1: the standard reference temperature of geometrical product specifications
REFERENCE_TEMPERATURE_C = 20.0


def _present(artifacts: dict[str, dict[str, Any]], roles: list[str]) -> list[str]:
    return [artifacts[r]["path"] for r in roles if r in artifacts]


def tool_data(design: Design, route: dict[str, Any]) -> dict[str, Any]:
    """The tool the deliverable is made on: the generation before it (the deliverable itself
    when the master is delivered), its outline (the part's, plus the flange), thickness and
    back."""
    o = design.order
    gens = route["generations"]
    tool = gens[-1] if o.deliverable == "master" or len(gens) == 1 else gens[-2]
    step = tool.get("step")
    thick = (o.tool_thickness_mm if o.tool_thickness_mm is not None else
             STEPS[step].thickness_mm if step else design.base_thickness_mm)
    w, h = design.size_mm  # type: ignore[misc]
    k = tool["scale"]
    fl = o.tool_flange_mm
    return {
        "generation": tool["generation"], "name": tool["name"], "polarity": tool["polarity"],
        "frame": tool["frame"], "scale": k,
        "active_mm": [w * k, h * k], "flange_mm": fl,
        "outline_mm": [w * k + 2 * fl, h * k + 2 * fl],
        "thickness_mm": thick, "thickness_derived": o.tool_thickness_mm is None,
        "relief_um": max(design.cap.sag_mm, design.fiducial_height_mm
                         if design.fiducial_kind != "none" else 0.0) * 1e3 * k,
        "back": o.tool_back,
        "front": (f"{'convex caps standing' if tool['polarity'] == 'convex' else 'concave dimples'}"
                  f" on the land, the land level with the flange"),
    }


def thermal_data(design: Design) -> dict[str, Any]:
    """Reference temperature (ISO 1) and the replica's expansion over the field: what a
    kelvin away from 20 degC does to the cumulative pitch."""
    (x0, y0), (x1, y1) = design.field_min, design.field_max
    span = max(x1 - x0, y1 - y0)
    cte = design.order.replica_cte_ppm_k
    return {"reference_temperature_c": REFERENCE_TEMPERATURE_C,
            "standard": "ISO 1",
            "replica_cte_ppm_k": cte, "field_span_mm": span,
            "expansion_um_per_k": cte * 1e-6 * span * 1e3,
            "pitch_expansion_um_per_k": cte * 1e-6 * design.pitch_mm * 1e3}


def route_data(design: Design, artifacts: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The route, each generation with the files of its polarity in this build, the table
    of every origination, the tool and the thermal facts."""
    r = route_of(design)
    for g in r["generations"]:
        g["files_in_build"] = _present(artifacts, g["files"])
    r["table"] = route_table(design)
    r["tool"] = tool_data(design, r)
    r["thermal"] = thermal_data(design)
    return r


def _vendor(g: dict[str, Any]) -> str:
    if g["generation"] == 0:
        return "the originator"
    return f"the {g['step']} vendor"


def origination_row(rd: dict[str, Any], v) -> tuple[str, str]:
    """One row: the origination chosen and whether it can make the design."""
    p = rd["process"]
    if p is None:
        return ("Origination", v("origination", "machined or written, origination not "
                                 "chosen (route: <<sheet:route>>)"))
    feas = ("feasible for this design" if rd["feasible"] else
            "NOT FEASIBLE for this design: " + "; ".join(rd["limits"]))
    return ("Origination", f"{p['name']}: {feas} (route: <<sheet:route>>)")


def route_rows(rd: dict[str, Any], v) -> list[tuple[str, str]]:
    """Label/value rows of the route: the origination and its feasibility, then per vendor
    the file, frame and scale they work from."""
    p = rd["process"]
    if p is None:
        orig = v("origination", "not chosen: a convex master, made as the vendor proposes "
                 "(set order.origination)")
    else:
        cap = (f"{', '.join(p['polarities'])}; depth <= {p['max_depth_um']:g} um, R "
               f"{p['radius_mm'][0]:g}-{p['radius_mm'][1]:g} mm, rim slope <= "
               f"{p['max_slope_deg']:g} deg, form PV ~{p['form_pv_um']:g} um")
        feas = ("feasible for this design" if rd["feasible"] else
                "NOT FEASIBLE for this design: " + "; ".join(rd["limits"]))
        orig = f"{p['name']} ({p['what']}); {cap}; {feas}"
    rows = [("Origination", orig)]
    for g in rd["generations"]:
        files = (", ".join(g["files_in_build"]) or
                 f"the {g['model_polarity']} files ({g['files'][0]} and the rest; not in "
                 "this build)")
        src = (f"works from {files}" if g["generation"] == 0 else
               f"works from generation {g['generation'] - 1}; checks against {files}")
        rows.append((f"  {g['generation']}: {g['name']} ({_vendor(g)})",
                     f"{g['polarity']}; {g['frame']}; {src}; {g['file_scale_note']}"))
    t = rd["tool"]
    rows.append(("Tool the parts are made on", f"generation {t['generation']}, {t['name']}: "
                 f"{t['outline_mm'][0]:.2f} x {t['outline_mm'][1]:.2f} mm (active "
                 f"{t['active_mm'][0]:.2f} x {t['active_mm'][1]:.2f} mm + " + v(
                     "tool_flange_mm", f"{t['flange_mm']:g} mm flange") + "), " + v(
                     "tool_thickness_mm", f"{t['thickness_mm']:g} mm thick") + "; back: "
                 + v("tool_back", t["back"])))
    return rows


def route_table_rows(rd: dict[str, Any]) -> list[tuple[str, str]]:
    """One row per origination: feasibility, generations and polarity of each."""
    out = []
    for r in rd["table"]:
        chain = " > ".join(f"{g} ({p})" for g, p in zip(r["generations"], r["polarities"],
                                                                   strict=True))
        out.append((r["origination"], ("feasible" if r["feasible"] else "not feasible: "
                                       + "; ".join(r["limits"])) + f"; {chain}"))
    return out


def draw_tool(ax, tool: dict[str, Any], box: tuple[float, float, float, float]) -> None:
    """The tool in plan (outline, active area, flange; dimensioned) and in section
    (thickness, the front's caps or dimples, the flat back) inside ``box`` = (x, bottom,
    width, height) in points; every label clear of every line."""
    from matplotlib.patches import Arc, Rectangle

    x, y0, w, h = box
    ow, oh = tool["outline_mm"]
    aw, ah = tool["active_mm"]
    fl = tool["flange_mm"]
    s = min(w * 0.5 / ow, (h - 52) / oh)
    px, py = x + 4, y0 + 28
    kw = dict(fontsize=7, parse_math=False)
    ax.add_patch(Rectangle((px, py), ow * s, oh * s, fill=False, lw=0.8, ec="black"))
    if fl > 0:
        ax.add_patch(Rectangle((px + fl * s, py + fl * s), aw * s, ah * s, fill=False, lw=0.5,
                               ls="--", ec="0.3"))
    ax.text(px + ow * s / 2, py + oh * s + 5, f"{ow:.2f}", ha="center", va="bottom", **kw)
    ax.text(px + ow * s + 5, py + oh * s / 2, f"{oh:.2f}", ha="left", va="center",
            rotation=90, **kw)
    inner = "active area" if fl > 0 else "part outline"
    ax.text(px + ow * s / 2, py + oh * s / 2 + 4, inner, ha="center", va="bottom", **kw)
    ax.text(px + ow * s / 2, py + oh * s / 2 - 4, f"{aw:.2f} x {ah:.2f}", ha="center",
            va="top", **kw)
    ax.text(px, y0 + 10, f"plan, {tool['name']} (mm)", va="bottom", **kw)
    # section: the thickness drawn to at least 10 pt, the relief as a row of arcs
    sx, sw = x + w * 0.58, w * 0.3
    ts = max(10.0, min(40.0, tool["thickness_mm"] * s))
    sy = py + 10
    ax.add_patch(Rectangle((sx, sy), sw, ts, fill=False, lw=0.8, ec="black"))
    n = 7
    r = sw / (n * 2.6)
    convex = tool["polarity"] == "convex"
    for i in range(n):
        cx = sx + sw * (i + 0.5) / n
        ax.add_patch(Arc((cx, sy + ts), 2 * r, 2 * r, theta1=0 if convex else 180,
                         theta2=180 if convex else 360, lw=0.6, color="black"))
    ax.text(sx + sw + 5, sy + ts / 2, f"t = {tool['thickness_mm']:g}", va="center",
            ha="left", **kw)
    ax.text(sx, sy + ts + r + 8, f"front: {tool['polarity']}", va="bottom", **kw)
    ax.text(sx, sy - 6, "back: flat", va="top", **kw)
    ax.text(sx, y0 + 10, "section (thickness not to scale)", va="bottom", **kw)


def route_page(flow, design: Design, data: dict[str, Any]) -> None:
    """The route page: the tool drawn, then per vendor the file, frame and scale, the table
    of every origination, and the thermal facts."""
    from .spec_layout import Block, heading, para, rows

    rd = data["order"]["route"]
    width = flow.frames[flow.i].width
    t = rd["tool"]
    flow.add(heading(f"The tool the parts are made on: generation {t['generation']}, "
                     f"{t['name']}", size=8.6))
    height = 190.0
    n = int(height // (1.2 * 7.0)) + 1
    flow.add(Block([(0.0, "", 7.0, "", "")] * n))
    fr = flow.frames[flow.i]
    draw_tool(flow.ax, t, (fr.x, flow.y, fr.width, n * 1.2 * 7.0))
    flow.extend(rows([
        ("Outline", f"{t['outline_mm'][0]:.3f} x {t['outline_mm'][1]:.3f} mm: the part's "
                    f"{t['active_mm'][0]:.3f} x {t['active_mm'][1]:.3f} mm (at scale "
                    f"{t['scale']:.6f}) and a {t['flange_mm']:g} mm flange all round"),
        ("Thickness", f"{t['thickness_mm']:g} mm" + (" (default for this generation)"
                                                     if t["thickness_derived"] else "")),
        ("Front", f"{t['front']}; relief {t['relief_um']:.1f} um"),
        ("Back", t["back"]), ("Frame", t["frame"]),
    ], width, size=7.0, label_frac=0.2))
    flow.add(heading("Each vendor: the file, frame and scale they work from", size=8.6))
    flow.extend(rows(route_rows(rd, lambda k, text: text)[1:-1], width, size=7.0,
                     label_frac=0.3))
    flow.add(heading("Every origination for this design", size=8.6))
    flow.add(para("Capability: published or engineering figures; the vendor's own statement "
                  "governs.", width, size=7.0, style="n"))
    flow.extend(rows(route_table_rows(rd), width, size=7.0, label_frac=0.22))
    th = rd["thermal"]
    flow.add(para(f"All dimensions at {th['reference_temperature_c']:g} degC ({th['standard']}). "
                  f"The replica expands {th['replica_cte_ppm_k']:g} ppm/K: "
                  f"{th['expansion_um_per_k']:.2f} um per kelvin over the "
                  f"{th['field_span_mm']:.4g} mm field.", width, size=7.0))
