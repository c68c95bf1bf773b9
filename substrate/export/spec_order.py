"""The order part of the spec sheet: the design's ``[order]`` table with every derived value
filled in, in the words a vendor quotes from (deliverable, replication chain with as-made
and as-used numbers, coating, surface, rim, plate, datums, position, fiducials, which file
governs, acceptance, mask, handling), as JSON-ready sections (:func:`order_data`) and as
label/value rows for the PDF (:func:`order_sections`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from registration.fiducials import (
    ARM_WIDTH,
    VERNIER_BAR_MM,
    VERNIER_INDEX_MM,
    VERNIER_LENGTH_MM,
    VERNIER_PITCH_MM,
    VERNIER_STEP_MM,
)

from ..model.design import Design
from ..model.polarity import Polarity
from ..model.route import default_part_number, route_of
from ..optics import lighting_polar_rad
from . import spec_outline, spec_route
from .mask_template import DEFAULT_SAMPLES

__all__ = ["order_data", "order_sections", "registration_budget", "GENERATION_NAMES",
           "resolved_order"]

GENERATION_NAMES = ("master", "first replica", "second replica", "third replica",
                    "fourth replica", "fifth replica", "sixth replica", "seventh replica",
                    "eighth replica", "ninth replica")
DELIVERABLE_TEXT = {
    "coated_substrate": "moulded substrate with its reflective coating (the mirror array)",
    "substrate": "moulded substrate, uncoated",
    "master": "the master itself (convex caps)",
}


def registration_budget(design: Design) -> dict[str, float]:
    """The mask registration budget (README): half a mask sample of the direction map,
    less the shape's lighting tolerance in quadrature, as a lateral offset (um)."""
    cap = design.cap
    half_deg = math.degrees(float(lighting_polar_rad(cap.radius_mm,
                                                     cap.rim_radius_mm / DEFAULT_SAMPLES)))
    lit = design.tolerances.lighting_deg
    budget_deg = math.sqrt(max(half_deg**2 - lit**2, 0.0))
    deg_per_um = math.degrees(2.0 / cap.center_offset_mm) * 1e-3
    return {"half_sample_deg": half_deg, "lighting_tolerance_deg": lit,
            "budget_deg": budget_deg, "deg_per_um": deg_per_um,
            "budget_um": budget_deg / deg_per_um}


def _derived(design: Design) -> dict[str, Any]:
    """Values of the ``None`` fields of the order, from the design."""
    o = design.order
    budget = registration_budget(design)["budget_um"]
    pos = o.position_um if o.position_um is not None else max(1.0, math.floor(budget / 2))
    (x0, y0), (x1, y1) = design.field_min, design.field_max
    half_span = 0.5 * max(x1 - x0, y1 - y0)
    return {
        "part_number": o.part_number or default_part_number(design),
        "position_um": pos,
        "cumulative_pitch_um": (o.cumulative_pitch_um if o.cumulative_pitch_um is not None
                                else pos),
        "rotation_deg": (o.rotation_deg if o.rotation_deg is not None
                         else float(f"{math.degrees(pos * 1e-3 / half_span):.3g}")),
        "rim_fillet_um": (o.rim_fillet_um if o.rim_fillet_um is not None
                          else max(2.0, round(0.2 * design.land_mm * 1e3, 1))),
        "inspect_parts": o.inspect_parts if o.inspect_parts is not None else o.quantity,
    }


def resolved_order(design: Design) -> dict[str, Any]:
    """The full ``[order]`` table, every default and derived value spelled out (the route's
    generations, one shrinkage each, the tool's thickness): what the user confirms."""
    o = design.order
    out = {**o.to_dict(), **_derived(design)}
    out["generations"] = list(o.route_generations)
    out["shrinkage_pct"] = list(o.shrinkages)
    out["tool_thickness_mm"] = spec_route.tool_data(
        design, route_of(design))["thickness_mm"]
    return {f: out[f] for f in (fl.name for fl in dataclasses.fields(o)) if f in out}


def _generations(design: Design, route: dict[str, Any]) -> list[dict[str, Any]]:
    """Original to deliverable: polarity, material, shrinkage, scale and as-made numbers
    (the legacy route, no origination chosen, keeps its words: master, first replica...)."""
    o = design.order
    cap = design.cap
    n = o.mouldings
    legacy = o.origination is None and o.generations is None
    out = []
    for g in range(n + 1):
        k = o.scale(g)
        w, h = design.size_mm  # type: ignore[misc]
        last = g == n
        r = route["generations"][g]
        convex = r["polarity"] == "convex"
        out.append({
            "generation": g, "name": GENERATION_NAMES[g] if legacy else r["name"],
            "polarity": "convex caps (master polarity)" if convex
            else "concave dimples (substrate polarity)",
            "model_polarity": r["model_polarity"],
            "material": (o.master_material if g == 0 else (
                o.replica_material if last else "intermediate: vendor's choice (e.g. nickel)"))
            if legacy else r["material"],
            "made_by": ("machined or written (see CAD forms)" if g == 0
                        else f"moulded from the {GENERATION_NAMES[g - 1]}") if legacy
            else (r["made_by"] if g == 0 else f"{r['step']} of generation {g - 1}"),
            "frame": r["frame"], "files": r["files_in_build"],
            "shrinkage_pct": o.shrinkages[g - 1] if g else 0.0,
            "scale": k, "deliverable": last,
            "radius_mm": cap.radius_mm * k, "sag_um": cap.sag_mm * 1e3 * k,
            "diameter_mm": design.dimple_diameter_mm * k, "pitch_mm": design.pitch_mm * k,
            "plate_mm": [w * k, h * k], "thickness_mm": design.base_thickness_mm * k,
        })
    return out


def _datums(design: Design, fiducials: list[dict[str, Any]]) -> dict[str, Any]:
    by_id = {f["id"]: f for f in fiducials}
    if design.order.datum_scheme == "fiducials" and "F1" in by_id and "F2" in by_id:
        f1, f2 = by_id["F1"], by_id["F2"]
        return {
            "scheme": "fiducials",
            "A": "the back face (z = 0), on three supports",
            "B": "the line through the centres of marks F1 and F2 (the x axis)",
            "C": "the centre of mark F1 (the origin of the A|B|C frame)",
            "origin_part_mm": [f1["x_mm"], f1["y_mm"]],
            "b_line_part_mm": [[f1["x_mm"], f1["y_mm"]], [f2["x_mm"], f2["y_mm"]]],
            "conversion": (f"x_ABC = x_part - {f1['x_mm']:.4f} mm, "
                           f"y_ABC = y_part - {f1['y_mm']:.4f} mm"),
        }
    return {
        "scheme": "edges",
        "A": "the back face (z = 0), on three supports",
        "B": "the long edge y = 0, on two points",
        "C": "the edge x = 0, on one point",
        "origin_part_mm": [0.0, 0.0],
        "conversion": "x_ABC = x_part, y_ABC = y_part",
        **_round_datums(design),
    }


def _round_datums(design: Design) -> dict[str, Any]:
    """Edge datums of a round part or wafer: the flat, or the centre and the notch."""
    o = design.plate_outline
    feat = spec_outline.flat_of(o)
    if o.shape not in ("round", "circle", "wafer"):
        return {}
    r = design.size_mm[0] / 2  # type: ignore[index]
    if feat and feat[0] == "flat":
        y = feat[2][1]
        return {"B": f"the flat y = {y:.4f} mm, on two points",
                "C": "the round edge at x = 0 (its tangent), on one point",
                "origin_part_mm": [0.0, y],
                "conversion": f"x_ABC = x_part, y_ABC = y_part - {y:.4f} mm"}
    if feat:
        return {"B": "the line from the centre of the round edge through the notch apex "
                     "(the -y axis)",
                "C": f"the centre of the round edge, ({r:g}, {r:g}) mm",
                "origin_part_mm": [r, r],
                "conversion": f"x_ABC = x_part - {r:g} mm, y_ABC = y_part - {r:g} mm"}
    return {"B": "the round edge's tangent y = 0, on two points (a V-block)",
            "C": "the round edge's tangent x = 0, on one point"}


def _files(artifacts: dict[str, dict[str, Any]], *roles: str) -> str:
    got = [artifacts[r]["path"] for r in roles if r in artifacts]
    return ", ".join(got) if got else "not in this build"


def order_data(design: Design, artifacts: dict[str, dict[str, Any]],
               fiducials: list[dict[str, Any]]) -> dict[str, Any]:
    """The order, every value resolved, JSON-ready (``defaults``: fields nobody set)."""
    o = design.order
    der = _derived(design)
    route = spec_route.route_data(design, artifacts)
    values = {**o.to_dict(), **der, "shrinkage_pct": list(o.shrinkages),
              "generations": list(o.route_generations), "inspect_lines": list(o.inspect_lines)}
    cap = design.cap
    budget = registration_budget(design)
    pos = der["position_um"]
    gens = _generations(design, route)
    for g, r in zip(gens, route["generations"], strict=True):  # one name per generation
        r["name"] = g["name"]
    return {
        "status": o.status, "draft": o.draft, "unset": o.unset(),
        "values": values,
        "defaults": o.defaults(),
        "route": route,
        "files_within_tolerance": _file_errors(artifacts),
        "derived_from_design": sorted(k for k in der if getattr(o, k) is None),
        "deliverable": {
            "what": DELIVERABLE_TEXT[o.deliverable], "quantity": o.quantity,
            "generation": gens[-1]["generation"], "generation_name": gens[-1]["name"],
            "master_delivered": o.deliver_master or o.deliverable == "master",
            "tolerances_apply_to": ("the deliverable as delivered" if o.tolerances_apply_to
                                    == "deliverable" else "the master"),
        },
        "generations": gens,
        "compensation": ("in the files: each generation's files are drawn at its scale"
                         if any(o.shrinkages) else
                         "by the vendor: the files are at the design (as-used) size; the "
                         "vendor sizes the tool for their process's shrinkage"),
        "coating": {
            "metal": o.coating_metal, "thickness_nm": o.coating_thickness_nm,
            "thickness_tol_pct": o.coating_thickness_tol_pct, "overcoat": o.overcoat,
            "area": o.coated_area, "tolerances_after_coating": o.tolerances_after_coating,
            "radius_change_share_pct": (o.coating_thickness_nm * 1e-6 / (cap.radius_mm *
                                        design.tolerances.radius_pct / 100) * 100),
            "focal_length_mm": cap.radius_mm / 2,
        },
        "position": {
            "position_um": pos, "cumulative_pitch_um": der["cumulative_pitch_um"],
            "rotation_deg": der["rotation_deg"], "local_pitch_um": design.tolerances.pitch_um,
            "registration_budget_um": budget["budget_um"],
            "mask_share_um": math.sqrt(max(budget["budget_um"]**2 - pos**2, 0.0)),
            **route["thermal"],
        },
        "datums": _datums(design, fiducials),
        "placed": [{k: f[k] for k in ("id", "kind", "count") if k in f} for f in fiducials],
        "fiducials": {
            "height_mm": design.fiducial_height_mm, "size_mm": design.fiducial_size_mm,
            "kind": design.fiducial_kind, "cross_arm_width_mm": ARM_WIDTH * design.fiducial_size_mm,
            "vernier_bar_width_mm": VERNIER_BAR_MM, "vernier_bar_length_mm": VERNIER_LENGTH_MM,
            "vernier_index_extra_mm": VERNIER_INDEX_MM, "vernier_pitch_mm": VERNIER_PITCH_MM,
            "vernier_step_um": VERNIER_STEP_MM * 1e3,
            "position_um": o.fiducial_position_um, "height_tol_um": o.fiducial_height_tol_um,
            "width_tol_um": o.fiducial_width_tol_um,
        },
        "governing": _governing(design, artifacts),
        "acceptance": _acceptance(design, artifacts, der),
        "mask": _mask(design, artifacts),
    }


def _file_errors(artifacts: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """What the derived files hold of the form tolerance: the grayscale GDS's levels and
    quantisation, the height map's pixel and its error bound (from the manifest facts)."""
    out: dict[str, Any] = {}
    for role, a in sorted(artifacts.items()):
        if role.endswith("_grayscale_gds"):
            out[role] = {k: a[k] for k in ("levels", "level_step_um", "quantisation_rms_um",
                                            "quantisation_pv_um", "levels_rule",
                                            "max_record_bytes") if k in a}
        elif role == "heightmap_png":
            out[role] = {k: a[k] for k in ("pixel_um", "steepest_slope_deg",
                                            "height_error_bound_um",
                                            "interpolated_error_bound_um",
                                            "level_quantisation_um", "coarsened_from_um",
                                            "error_bound") if k in a}
    return out


def _governing(design: Design, artifacts: dict[str, dict[str, Any]]) -> str:
    step = _files(artifacts, "master_step", "substrate_step")
    first = ("the STEP files (" + step + ")" if design.order.governing == "step"
             else "the formula (R, d, lattice and fiducial table of this sheet)")
    return (f"The surface is governed by {first}; the STEP and the formula agree exactly "
            "(one spherical face of radius R per cap, same lattice). STL, height map, sag "
            "tables and grayscale GDS are derived from the same model and may only be used "
            "within their stated errors (<<sheet:height_maps>>). This sheet governs everything the "
            "geometry files do not carry: tolerances, materials, coating, edge and "
            "orientation chamfers, cleanliness and packaging.")


def _acceptance(design: Design, artifacts: dict[str, dict[str, Any]],
                der: dict[str, Any]) -> dict[str, Any]:
    o = design.order
    pol = Polarity.MASTER if o.deliverable == "master" else Polarity.SUBSTRATE
    refs = [a["path"] for ln in o.inspect_lines for r, a in sorted(artifacts.items())
            if r.startswith(f"profile_reference_{ln}") and a.get("polarity") == pol]
    return {
        "instrument": o.inspect_instrument,
        "parts": der["inspect_parts"],
        "lines": list(o.inspect_lines), "polarity": pol,
        "reference_files": ", ".join(refs) if refs else "not in this build",
        "dimples_per_line": o.inspect_dimples,
        "rule": (f"a part is accepted when `substrate check SCAN --design manifest.json "
                 f"--polarity {pol}` exits 0 for every line. The check's rule is ISO 14253-1 "
                 "with a guard band: each quantity of each dimple crossed (radius, sag, "
                 "pitch, form RMS, lighting direction) conforms when its measured value "
                 "+/- its expanded uncertainty U (k = 2) lies inside the tolerance zone; "
                 "exit 1 (a value +/- U wholly outside the zone) rejects the part; exit 3 "
                 "(an interval straddling a limit) or 2 (an unreadable scan) means "
                 "re-measure, with a smaller uncertainty for 3."),
        "whole_dimples_on_line": _whole_dimples(design),
        "other": ("roughness, cosmetic, coating, rim, plate, position and fiducials by the "
                  "vendor's measurement record delivered with the parts (position: optical "
                  "CMM over at least 9 dimples, field centre, corners and edge middles)"),
    }


def _whole_dimples(design: Design) -> dict[str, int]:
    """Whole dimples each acceptance line crosses through its centre (the part's limit on
    ``inspect_dimples``)."""
    from .profiles import lattice_line

    c, out = design.lattice.centers, {}
    for name in design.order.inspect_lines:
        if not len(c):
            out[name] = 0
            continue
        line = lattice_line(design, name)
        rel = c - line.start_mm
        e = np.abs(rel[:, 0] * line.direction[1] - rel[:, 1] * line.direction[0])
        s = rel @ line.direction
        out[name] = int(((e < 1e-6) & (s > -1e-9) & (s < line.length_mm + 1e-9)).sum())
    return out


def _mask(design: Design, artifacts: dict[str, dict[str, Any]]) -> dict[str, Any]:
    m = design.order.mask
    text = {
        "not_ordered": ("not part of this order: the mask artwork in the package is for the "
                        "customer's own printing"),
        "film": ("part of this order: a film mask printed from "
                 f"{_files(artifacts, 'mask_pdf')} at 100 % (emulsion side as the print "
                 "line says)"),
        "chrome": ("part of this order: a chrome-on-glass mask written from "
                   f"{_files(artifacts, 'mask_gds')}; layer map in "
                   f"{_files(artifacts, 'mask_gds_layers')}"),
    }[m]
    return {"ordered": m != "not_ordered", "kind": m, "text": text,
            "tone": ("drawn polygons are dark (toner on film, chrome on glass); "
                     "everything else is clear"),
            "gds_unit": ("user unit 1 um, database unit 1 nm" if "mask_gds" in artifacts
                         else "no mask GDSII in this build (substrate build --gds writes one)")}


# -- rows of the PDF's order page -------------------------------------------------------------
def _per_line(acc: dict[str, Any]) -> str:
    """At least ``inspect_dimples`` whole dimples per line, or all a line crosses when it
    crosses fewer (a coupon): the requirement the part can meet."""
    need, got = acc["dimples_per_line"], acc["whole_dimples_on_line"]
    parts = [f"{ln}: at least {need} of the {n} whole dimples it crosses" if n >= need else
             f"{ln}: all {n} whole dimples it crosses (fewer than {need} on this part)"
             for ln, n in got.items()]
    return "; ".join(parts) if parts else f"at least {need} whole dimples"


def _mark(od: dict[str, Any]):
    defaults, derived = set(od["defaults"]), set(od["derived_from_design"])

    def v(key: str, text: str) -> str:
        if key in derived:
            return f"{text} (default, derived)"
        return f"{text} (default)" if key in defaults else text
    return v


def _deliverable_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    d, val = od["deliverable"], od["values"]
    return [
        ("Deliverable", v("deliverable", d["what"])),
        ("Quantity", v("quantity", f"{d['quantity']} parts")),
        ("Generation delivered", f"{d['generation_name']} (generation {d['generation']})"),
        ("Master", v("deliver_master", "delivered with the parts" if d["master_delivered"]
                     else "kept by the vendor for re-orders, not delivered")),
        ("Tolerances apply to", v("tolerances_apply_to", d["tolerances_apply_to"] + (
            ", after coating" if val["tolerances_after_coating"] else ", before coating"))),
        ("Part number / revision", f"{val['part_number']} / {val['revision']}"),
    ]


def _chain_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    out = []
    rd = od["route"]
    for g in od["generations"]:
        tag = " = deliverable" if g["deliverable"] else ""
        frame = "mirrored frame" if "mirrored" in g["frame"] else "part frame"
        made = g["made_by"] if g["generation"] else spec_route.origination_row(rd, v)[1]
        out.append((f"{g['generation']}: {g['name']}{tag}",
                    f"{g['polarity']}, {frame}; {g['material']}; {made}"
                    + (f", shrinkage {g['shrinkage_pct']:g} %" if g["generation"] else "")))
        out.append(("    as made (scale {:.5f})".format(g["scale"]),
                    f"R {g['radius_mm']:.4f} mm, sag {g['sag_um']:.2f} um, d "
                    f"{g['diameter_mm']:.4f} mm, pitch {g['pitch_mm']:.5f} mm, plate "
                    f"{g['plate_mm'][0]:.3f} x {g['plate_mm'][1]:.3f} mm"))
    out.append(("Shrinkage, compensation", v("shrinkage_pct", ", ".join(
        f"{s:g} %" for s in od["values"]["shrinkage_pct"]) or "none (no moulding)")
        + "; linear, isotropic, one per generation; compensation " + od["compensation"]))
    return out


def _coating_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    c = od["coating"]
    return [
        ("Reflective coating", v("coating_metal", c["metal"])),
        ("Thickness", v("coating_thickness_nm", f"{c['thickness_nm']:g} nm") + ", " +
         v("coating_thickness_tol_pct", f"+/- {c['thickness_tol_pct']:g} %")),
        ("Overcoat", v("overcoat", c["overcoat"])),
        ("Coated area", v("coated_area", c["area"])),
        ("Tolerances", v("tolerances_after_coating", "apply after coating" if
                         c["tolerances_after_coating"] else "apply before coating")
         + f"; a uniform coat moves R by its thickness, {c['radius_change_share_pct']:.2g} "
           "% of the radius tolerance"),
        ("Mirror focal length", f"f = R/2 = {c['focal_length_mm']:.4f} mm (each concave "
                                "dimple, after coating)"),
    ]


def _surface_rows(od: dict[str, Any], v, design: Design) -> list[tuple[str, str]]:
    val = od["values"]
    t = design.tolerances
    return [
        ("Roughness", v("roughness_sq_nm", f"Sq (areal RMS) <= {val['roughness_sq_nm']:g} nm")),
        ("  measured", v("roughness_method", val["roughness_method"])),
        ("Cosmetic (scratch-dig)", v("scratch_dig", val["scratch_dig"])),
        ("Form error", f"RMS <= {t.form_rms_um:g} um, " + v("form_pv_um", f"PV <= "
                       f"{val['form_pv_um']:g} um") + " from the best-fit sphere"),
        ("  over", v("form_aperture_pct", f"the central {val['form_aperture_pct']:g} % of "
                     "each rim diameter (clear of the rim fillet)")),
        ("Rim fillet", v("rim_fillet_um", f"tool or fillet radius <= {val['rim_fillet_um']:g} "
                         "um where cap meets land")),
        ("Land flatness", v("land_flatness_um", f"PV <= {val['land_flatness_um']:g} um about "
                            "the land's own plane, any 5 x 5 mm of the field")),
    ]


def _outline_rows(od: dict[str, Any], v, design: Design) -> list[tuple[str, str]]:
    """A plate that is not a plain rectangle: its outline, orientation feature, area, the
    field it holds and its keep-outs (part coordinates)."""
    val = od["values"]
    tol = v("outline_tol_mm", f"+/- {val['outline_tol_mm']:g} mm on the outline")
    out = [("Plate outline", f"{spec_outline.describe(design.plate_outline)}; {tol}"),
           ("Orientation", spec_outline.orientation(design) or "")]
    out.append(("Plate area", f"{design.plate_outline.area:.5g} mm^2 (bounding box "
                f"{design.size_mm[0]:g} x {design.size_mm[1]:g} mm)"))  # type: ignore[index]
    field = ("the plate less the margin" if design.field_outline is None
             else spec_outline.describe(design.field_outline, placed=True))
    out.append(("Dimple field", f"{field}; whole dimples only, {design.margin_mm:g} mm from "
                f"the plate edge, {design.clearance_mm:g} mm clearance from the field "
                "outline and every keep-out"))
    for j, k in enumerate(design.keep_outs, 1):
        out.append((f"Keep-out K{j}", spec_outline.describe(k, placed=True)
                    + " (part coordinates), land"))
    return out


def _plate_rows(od: dict[str, Any], v, design: Design) -> list[tuple[str, str]]:
    val = od["values"]
    w, h = design.size_mm  # type: ignore[misc]
    plain = spec_outline.is_rectangle(design)
    size = ([("Plate size", f"{w:g} x {h:g} mm " + v("outline_tol_mm",
                                                      f"+/- {val['outline_tol_mm']:g} mm"))]
            if plain else _outline_rows(od, v, design))
    if plain and design.clipped:
        size += _outline_rows(od, v, design)[3:]
    orient = [("Orientation corner", v("orientation_chamfer_mm", f"corner chamfer "
                                       f"{val['orientation_chamfer_mm']:g} mm x 45 deg through "
                                       "the plate at x = W, y = H (part face up, "
                                       "<<sheet:plan>>); not "
                                       "in the CAD files, whose outline is the uncut "
                                       "rectangle"))] if plain else []
    return size + [
        ("Plate thickness", f"{design.base_thickness_mm:g} mm " + v(
            "thickness_tol_mm", f"+/- {val['thickness_tol_mm']:g} mm")),
        ("Flatness of the back face (A)", v("flatness_um", f"<= {val['flatness_um']:g} um")),
        ("Edges", v("edge_chamfer_mm", f"chamfer {val['edge_chamfer_mm']:g} mm x 45 deg, "
                    "all plate edges")),
    ] + orient


def _datum_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    dat = od["datums"]
    return [("Datum A", dat["A"]), ("Datum B", v("datum_scheme", dat["B"])),
            ("Datum C", dat["C"]), ("A|B|C from part coordinates", dat["conversion"])]


def _position_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    p = od["position"]
    return [
        ("Each dimple centre", v("position_um", f"within {p['position_um']:g} um (radius) of "
                                 "nominal, relative to A|B|C")),
        ("Pitch, neighbours", f"+/- {p['local_pitch_um']:g} um (local); at "
         f"{p['reference_temperature_c']:g} degC ({p['standard']}), " + v(
             "replica_cte_ppm_k", f"replica CTE {p['replica_cte_ppm_k']:g} ppm/K")
         + f": {p['expansion_um_per_k']:.2f} um/K over the {p['field_span_mm']:.4g} mm field"),
        ("Pitch, cumulative", v("cumulative_pitch_um", f"+/- {p['cumulative_pitch_um']:g} um "
                                "between any two dimples of a row")),
        ("Lattice rotation", v("rotation_deg", f"<= {p['rotation_deg']:g} deg, rows against "
                               "datum B")),
        ("Registration budget", f"{p['registration_budget_um']:.1f} um in all (half a mask "
                                "sample of the direction map less the lighting tolerance): "
                                f"{p['position_um']:g} um here, {p['mask_share_um']:.1f} um "
                                "left for placing the mask"),
    ]


def _ids(fids: list[dict[str, Any]], kinds: tuple[str, ...]) -> str:
    return ", ".join(str(x["id"]) for x in fids if x["kind"] in kinds) or "none"


def _vernier_rows(f: dict[str, Any], fids: list[dict[str, Any]]) -> list[tuple[str, str]]:
    """One row per vernier size actually placed (ids and bar count from the build)."""
    by: dict[int, list[str]] = {}
    for x in fids:
        if str(x["kind"]).startswith("vernier"):
            by.setdefault(int(x.get("count", 0)), []).append(str(x["id"]))
    if not by:
        return [("Verniers", "none on this plate")]
    return [(f"Verniers {', '.join(ids)}",
             f"{n} bars {f['vernier_bar_width_mm']:g} mm wide, {f['vernier_bar_length_mm']:g} "
             f"mm long (index bar +{f['vernier_index_extra_mm']:g} mm), pitch "
             f"{f['vernier_pitch_mm']:g} mm; the mask's comb reads {f['vernier_step_um']:g} "
             f"um steps over +/- {(n - 1) // 2 * f['vernier_step_um']:g} um")
            for n, ids in sorted(by.items(), reverse=True)]


def _fiducial_rows(od: dict[str, Any], v) -> list[tuple[str, str]]:
    f = od["fiducials"]
    fids = od.get("placed", [])
    if f["kind"] == "none" or not fids:
        return [("Marks", "none in this design")]
    return [
        ("Marks " + _ids(fids, ("cross", "dot")),
         f"{f['kind']}, {f['size_mm']:g} mm; cross arms {f['cross_arm_width_mm']:g} mm wide"),
    ] + _vernier_rows(f, fids) + [
        ("Height", f"{f['height_mm'] * 1e3:g} um " + v("fiducial_height_tol_um",
                   f"+/- {f['height_tol_um']:g} um") + ": standing on the master, recessed "
                   "on the substrate"),
        ("Line widths", v("fiducial_width_tol_um", f"+/- {f['width_tol_um']:g} um")),
        ("Position", v("fiducial_position_um", f"within {f['position_um']:g} um of nominal "
                       "relative to A|B|C, every mark but the datum features F1 and F2; the "
                       f"distance F1-F2 within +/- {f['position_um']:g} um; F1 and F2 within the "
                       "outline tolerance of the plate edges (coordinates: "
                       "<<sheet:fiducials>>)" if od["datums"]["scheme"] == "fiducials" else
                       f"within {f['position_um']:g} um of nominal relative to A|B|C "
                       "(coordinates: <<sheet:fiducials>>)")),
    ]


def _derived_file_rows(od: dict[str, Any]) -> list[tuple[str, str]]:
    """One row: the grayscale GDS's quantisation and the height map's error bound."""
    f = od["files_within_tolerance"]
    parts = []
    gds = [g for r, g in sorted(f.items()) if r.endswith("_grayscale_gds") and "levels" in g]
    if gds:
        g = gds[0]
        parts.append(f"grayscale GDS {g['levels']} levels of {g['level_step_um']:.4g} um "
                     f"(quantisation RMS {g['quantisation_rms_um']:.3g} um, PV "
                     f"{g['quantisation_pv_um']:.3g} um)")
    h = f.get("heightmap_png", {})
    if "height_error_bound_um" in h:
        parts.append(f"height map pixel {h['pixel_um']:g} um"
                     + (f" (coarsened from {h['coarsened_from_um']:g})"
                        if "coarsened_from_um" in h else "")
                     + f": error <= {h['height_error_bound_um']:.3g} um at a pixel's value, "
                     f"<= {h['interpolated_error_bound_um']:.3g} um interpolated on a cap")
    return [("", "Derived files: " + "; ".join(parts) + ".")] if parts else []


def order_sections(od: dict[str, Any], design: Design) -> list[tuple[str, list[tuple[str, str]]]]:
    """(title, label/value rows) of the order page, most important first."""
    v = _mark(od)
    acc, mask = od["acceptance"], od["mask"]
    val = od["values"]
    return [
        ("1  Deliverable, quantity, generation", _deliverable_rows(od, v)),
        ("2  Materials and replication (as made / as used)", _chain_rows(od, v)),
        ("3  Reflective coating", _coating_rows(od, v)),
        ("4  Position (relative to the datums A|B|C of 7)", _position_rows(od, v)),
        ("5-6  Surface, rim and land", _surface_rows(od, v, design)),
        ("7  Plate and datums", _plate_rows(od, v, design) + _datum_rows(od, v)),
        ("8  Fiducials", _fiducial_rows(od, v)),
        ("9  Which file governs", [("", od["governing"])] + _derived_file_rows(od)),
        ("10  Acceptance", [
            ("Instrument", v("inspect_instrument", acc["instrument"])),
            ("Parts measured", v("inspect_parts", f"{acc['parts']} of {val['quantity']}")),
            ("Lines", v("inspect_lines", ", ".join(acc["lines"]) + (
                " along the fullest row of each direction nearest the field's middle (the "
                "field is clipped)" if design.clipped else " through the field centre")
                + f"; references: {acc['reference_files']}")),
            ("Dimples per line", v("inspect_dimples", _per_line(acc))),
            ("Decision rule", acc["rule"]), ("Everything else", acc["other"])]),
        ("11  Mask artwork", [("Mask", v("mask", mask["text"])), ("Tone", mask["tone"]),
                              ("GDS units", mask["gds_unit"])]),
        ("12  Revision, cleanliness, packaging", [
            ("Revision", v("revision", val["revision"])),
            ("Cleanliness", v("cleanliness", val["cleanliness"])),
            ("Packaging", v("packaging", val["packaging"]))]),
    ]
