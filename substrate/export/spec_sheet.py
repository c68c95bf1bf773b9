"""The spec sheet: a vendor quotes from it, and later scans are checked against it.

One set of numbers, :func:`spec_data`, made from the design (the one model) and the files the
build wrote, goes out twice: as JSON (``*_spec_sheet.json``, :func:`write_spec_json`) and as
an A4 PDF (``*_spec_sheet.pdf``, :func:`write_spec_pdf`; the pages are laid out in
:mod:`substrate.export.spec_pages`, the drawings drawn in :mod:`substrate.export.spec_drawing`).
Every statement is made from what the build holds: the files it wrote (a form not built
says so), the marks it placed (ids, bar counts), the cells of its GDS, the lines its
references run along and the whole dimples each crosses, and the sheet numbers the layout
gives its tables (:func:`substrate.export.spec_pages.paginate`).

The spec sheet is the last build stage: it lists every file written before it. It does not
list itself (its own hash cannot be inside it); the manifest lists both spec-sheet files.
Both files are deterministic: no dates, fixed fonts, sorted lists.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write_bytes, atomic_write_text
from ..model.design import Design
from ..model.polarity import POLARITIES, Polarity
from ..model.route import CONVEX, route_of
from ..optics import tolerance_in_degrees
from ..version import __version__
from .spec_drawing import SECTION_LETTER, plan_scale
from .spec_layout import FONT, PAGE_PT
from .spec_order import order_data
from .spec_outline import outline_data
from .spec_pages import draw_pages, paginate, status_of

log = logging.getLogger(__name__)

__all__ = ["spec_data", "write_spec_json", "write_spec_pdf", "REPLICATION", "GENERAL_TOLERANCE",
           "COVERAGE_K"]

#: the general tolerance of what the sheet does not tolerance itself
GENERAL_TOLERANCE = ("ISO 2768-mK (linear, angular, geometrical) for anything not "
                     "toleranced on this sheet; ISO 8015 (independency)")
#: the coverage factor of the expanded uncertainty in the scan check's decision rule (the
#: tests compare it with substrate.metrology.check.decision.K)
COVERAGE_K = 2.0
#: the words of what a master file is drawn in
MIRRORED = "mirrored: x_file = W - x_part (a moulding turns the part over)"

#: how the two polarities relate to the replication chain (a mould reverses the surface)
REPLICATION = (
    ("master", "positive", Polarity.MASTER, "convex caps standing the sag above the plate top"),
    ("first replica", "negative", Polarity.SUBSTRATE,
     "concave dimples the sag deep: moulded from the master"),
    ("second replica", "positive", Polarity.MASTER,
     "convex caps again: moulded from a first replica"),
)
#: manifest roles of the height maps and sag tables (their meta goes on the sheet)
_HEIGHT_MAP_ROLES = ("heightmap_png", "heightmap_mask_png", "heightmap_tiff", "zemax_grid_sag",
                     "sag_xyz", "master_grayscale_gds", "substrate_grayscale_gds")


def _design_sha256(design: Design) -> str:
    text = json.dumps(design.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _rows(design: Design) -> tuple[int, list[int]]:
    """Number of rows of the lattice and the dimple count of each row (bottom row first)."""
    ax = design.lattice.axial
    if len(ax) == 0:
        return 0, []
    rows, counts = np.unique(ax[:, 1], return_counts=True)
    return len(rows), [int(c) for c in counts]


def _optics(design: Design) -> dict[str, float] | None:
    """The direction errors the tolerances allow; ``combined_deg`` is the largest of the
    cases (each tolerance alone at the design rim, both at their limits)."""
    try:
        out = {k: float(v) for k, v in tolerance_in_degrees(design).items()}
    except Exception as e:  # a failure of the optics model must not stop the order package
        log.warning("optics tolerance_in_degrees failed: %s", e)
        return None
    out["combined_deg"] = max(out["worst_case_deg"], out["from_radius_deg"],
                              out["from_sag_deg"])
    return out


def _lens_array(design: Design) -> dict[str, Any]:
    """The cap array in a lens-array vendor's terms."""
    cap = design.cap
    der = design.derived()
    n_rows, per_row = _rows(design)
    fext = der.get("field_extent_mm")
    return {
        "type": "array of spherical caps (microlens-array type), one height level",
        "arrangement": (
            "hexagonal, rows along " + ("x" if design.lattice_angle_deg == 0 else "y")
            + ", every other row offset by half a pitch"
        ),
        "lattice_angle_deg": design.lattice_angle_deg,
        "lens_diameter_mm": design.dimple_diameter_mm,
        "pitch_mm": design.pitch_mm,
        "row_spacing_mm": der["row_spacing_mm"],
        "land_mm": design.land_mm,
        "radius_of_curvature_mm": cap.radius_mm,
        "sag_um": cap.sag_mm * 1e3,
        "subtended_angle_deg": design.subtended_angle_deg,
        "fill_factor": design.fill_factor,
        "dimple_count": design.dimple_count,
        "rows": n_rows,
        "dimples_per_row": sorted(set(per_row), reverse=True),
        "field_extent_mm": fext,
        "field_size_mm": (
            [fext["x_max"] - fext["x_min"], fext["y_max"] - fext["y_min"]] if fext else None
        ),
        "cap_volume_mm3": cap.volume_mm3,
        "cap_area_mm2": cap.area_mm2,
    }


def _plate(design: Design) -> dict[str, Any]:
    w, h = design.size_mm  # type: ignore[misc]
    o = design.order
    return {
        "plate_size_mm": [w, h],
        "thickness_mm": design.base_thickness_mm,
        "margin_mm": design.margin_mm,
        "material": o.replica_material if o.deliverable != "master" else o.master_material,
        "master_material": o.master_material,
        **outline_data(design),
    }


def _lattice(design: Design) -> dict[str, Any]:
    """Lattice vectors and phase (part coordinates): centre = origin + i a + j b."""
    lat = design.lattice
    a, b = lat.basis
    first = lat.centers[0] if len(lat) else np.array([np.nan, np.nan])
    return {"a_mm": [float(a[0]), float(a[1])], "b_mm": [float(b[0]), float(b[1])],
            "origin_mm": [float(first[0]), float(first[1])],
            "origin_axial": [int(x) for x in lat.axial[0]] if len(lat) else None,
            "note": "every dimple centre is origin + i a + j b (integers i, j); the list is "
                    "the dimple centres CSV; the master's files are mirrored, x = W - x"}


def _have(artifacts: dict[str, dict[str, Any]], *roles: str) -> list[str]:
    return [artifacts[r]["path"] for r in roles if r in artifacts]


def _gds_words(artifacts: dict[str, dict[str, Any]]) -> str:
    """The grayscale GDS as built: its cells and levels from the writer's manifest facts."""
    a = artifacts.get("master_grayscale_gds") or artifacts.get("substrate_grayscale_gds")
    if a is None:
        return ""
    cells = [str(c) for c in a.get("cells") or []]
    lv = a.get("levels")
    what = f"{lv} height-level contours" if lv else "height-level contours"
    cap = ("one cap cell, CAP, of " + what + ", placed by array references"
           if "CAP" in cells else what)
    return (f"the grayscale GDSII (cells {', '.join(cells)}: {cap})" if cells
            else f"the grayscale GDSII ({what})")


def _cad_forms(design: Design, artifacts: dict[str, dict[str, Any]], refs: str
               ) -> list[dict[str, Any]]:
    """Which file for which process: only what this build wrote; a form it did not write
    is named with the command that writes it."""
    out = []

    def add(process: str, files: list[str], use: str, missing: str) -> None:
        out.append({"process": process, "files": files,
                    "use": (use + ": " + ", ".join(files)) if files else missing})

    add("Diamond machining or milling of the master", _have(artifacts, "master_step"),
        f"the master STEP, {MIRRORED}: one solid, exact spherical faces",
        "no master STEP in this build (substrate build --formats step writes it)")
    cell = _have(artifacts, "master_cell_step", "master_lattice_csv")
    if cell:
        add("CAM that instances one cap", cell, "the unit cell and the table of its "
            f"{design.dimple_count:,} sites (master file frame, mirrored)", "")
    gds = _have(artifacts, "master_grayscale_gds", "substrate_grayscale_gds")
    hm = _have(artifacts, "heightmap_png")
    add("Grayscale lithography or laser writing", gds + hm,
        "; ".join(x for x in (_gds_words(artifacts), "the 16-bit height map for raster "
                              "writers" if hm else "") if x),
        "no grayscale GDSII or height map in this build")
    inst = _have(artifacts, "master_instanced_step")
    add("Opening or quoting in CAD", inst, "the instanced STEP: an assembly of the plate "
        f"with its marks and one cap part placed on each of the {design.dimple_count:,} sites "
        "(mirrored); FreeCAD 0.20 opens it through File > Import and, in scripts, "
        "Import.insert(path, doc) with its default preferences",
        "no instanced STEP in this build")
    out.append({"process": "Sheets larger than a vendor takes in one file", "files": [],
                "use": "tiles cut along the lattice: substrate tiles DESIGN --tile-size WxH "
                       "writes each tile as its own design, STEP and STL, a tile index and one "
                       "spec sheet for the set (each tile's datums, the seams and the join); "
                       "not part of this package"})
    add("Optical design", _have(artifacts, "zemax_grid_sag", "sag_xyz"),
        "the Zemax grid sag or the x-y-z sag table of one cell", "no sag tables in this build")
    stl = _have(artifacts, "substrate_stl", "master_stl")
    ref_files = refs.split(", ") if refs != "not in this build" else []
    insp = ["the reference profiles with substrate check (the acceptance criterion)"
            ] if ref_files else []
    if stl:
        insp.append("the STL for 3-D comparison within its stated chordal error (manifest: "
                    "vertex placement)")
    add("Inspection", ref_files + stl, "; ".join(insp),
        "no reference profiles or STL in this build")
    mask = _have(artifacts, "mask_pdf", "mask_dxf", "mask_svg")
    gds_m = _have(artifacts, "mask_gds", "mask_gds_layers")
    use = "PDF for printing film at 100 %" if mask else ""
    if gds_m:
        use += "; GDSII (1 um user unit, layer map) for chrome masks"
    elif mask:
        use += "; no mask GDSII in this build (substrate build --gds writes one)"
    add("Mask", mask + gds_m, use, "no mask artwork in this build")
    return out


def _lines(design: Design, artifacts: dict[str, dict[str, Any]]) -> dict[str, int]:
    """Whole dimples each acceptance line crosses (centre on the line), from the build's
    references when it wrote them, else from the lattice line itself."""
    from .profiles import lattice_line

    out = {}
    c = design.lattice.centers
    for name in design.order.inspect_lines:
        if not len(c):
            out[name] = 0
            continue
        line = lattice_line(design, name)
        u = line.direction
        rel = c - np.asarray(line.start_mm)
        s = rel @ u
        e = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        out[name] = int(((e < 1e-6) & (s >= -1e-9) & (s <= line.length_mm + 1e-9)).sum())
    return out


def _title_block(design: Design, od: dict[str, Any]) -> dict[str, Any]:
    o, val = design.order, od["values"]
    coat = (f"{o.coating_metal} {o.coating_thickness_nm:g} nm, {o.overcoat}"
            if o.deliverable == "coated_substrate" else "uncoated")
    return {
        "title": "Reflectance substrate: hex array of spherical mirrors",
        "part_number": val["part_number"], "revision": o.revision, "quantity": o.quantity,
        "material": f"{_plate(design)['material'].split(',')[0]}; {coat.split(' (')[0]}",
        "design": design.name, "design_sha256": _design_sha256(design),
        "units": "mm, um where marked; angles deg", "tool": f"substrate {__version__}",
        "status": status_of(design),
        "scale": plan_scale(design)[1],
        "general_tolerance": GENERAL_TOLERANCE,
        "date": str(getattr(o, "date", None) or ""),
        "drawn": f"substrate {__version__}, from the design",
    }


def _lighting(design: Design) -> dict[str, Any]:
    cap = design.cap
    return {
        "max_normal_tilt_deg": cap.max_normal_tilt_deg,
        "max_light_angle_deg": cap.max_light_angle_deg,
        "lighting_coverage_deg": cap.lighting_coverage_deg,
        "tolerance_in_degrees": _optics(design),
    }


def _tolerances(design: Design) -> dict[str, Any]:
    tol = design.tolerances
    return {
        "radius_pct": tol.radius_pct,
        "radius_mm": design.cap.radius_mm * tol.radius_pct / 100,
        "sag_um": tol.sag_um,
        "pitch_um": tol.pitch_um,
        "form_rms_um": tol.form_rms_um,
        "lighting_deg": tol.lighting_deg,
        "note": "each +/- about the nominal; the same values the scan check applies",
    }


def _files_by_polarity(artifacts: dict[str, dict[str, Any]]) -> dict[str, list[str]]:
    by_pol: dict[str, list[str]] = {}
    for role, a in artifacts.items():
        pol = a.get("polarity") or next(
            (p for p in POLARITIES if role.startswith(p)), None)
        if pol:
            by_pol.setdefault(pol, []).append(a["path"])
    return by_pol


def _replication(design: Design, artifacts: dict[str, dict[str, Any]],
                 polarities: tuple[Polarity, ...]) -> list[dict[str, Any]]:
    """Each generation of the replication chain with the files of its model polarity: the
    order's route (``route_of``) when ``[order] origination`` is set, else the legacy chain
    from a convex master (:data:`REPLICATION`)."""
    by_pol = _files_by_polarity(artifacts)
    if design.order.origination is None:
        return [
            {"generation": g, "polarity": sign, "shape": shape, "model_polarity": pol,
             "files": sorted(by_pol.get(pol, [])), "built": pol in polarities}
            for g, sign, pol, shape in REPLICATION
        ]
    out = []
    for e in route_of(design)["generations"]:
        convex = e["polarity"] == CONVEX
        pol = e["model_polarity"]
        out.append({
            "generation": e["name"], "index": e["generation"],
            "polarity": "positive" if convex else "negative",
            "shape": (f"convex caps standing the sag above the plate top: {e['made_by']}"
                      if convex else f"concave dimples the sag deep: {e['made_by']}"),
            "model_polarity": pol, "frame": e["frame"], "material": e["material"],
            "deliverable": e["deliverable"], "files": sorted(by_pol.get(pol, [])),
            "built": pol in polarities})
    return out


def _datum(design: Design) -> dict[str, Any]:
    return {
        "origin": "lower-left corner of the plate's bottom face",
        "axes": "x along the plate width, y along its height, z up through the plate",
        "frames": ("part coordinates: the substrate face up (fiducial list, mask, scans); "
                   "the master's files are mirrored, x = W - x_part"),
        "plate_top_z_mm": design.base_thickness_mm,
        "units": "mm (um where marked)",
    }


def _frame_of(role: str, a: dict[str, Any]) -> str:
    """The frame a file is drawn in, in a few words."""
    if role.startswith("mask") or role.startswith("part_mask"):
        return "artwork mirrored (toner side down)" if a.get("mirrored") else ""
    pol = a.get("polarity") or next((p for p in POLARITIES if role.startswith(p)), None)
    frame = str(a.get("frame", ""))
    if "mirrored" in frame or (pol == Polarity.MASTER and not frame):
        return MIRRORED
    return ""


def _files(artifacts: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every file written before the spec sheet, sorted by path, with its frame."""
    return [
        {"role": role, "path": a["path"], "bytes": a["bytes"], "sha256": a["sha256"],
         "description": a["description"], "frame": _frame_of(role, a)}
        for role, a in sorted(artifacts.items(), key=lambda kv: kv[1]["path"])
    ]


def _drawing(design: Design, od: dict[str, Any], lines: dict[str, int]) -> dict[str, Any]:
    """What the drawing states besides the geometry: datums, decision rule, section."""
    dat = od["datums"]
    if dat["scheme"] == "fiducials":
        datums = ("A: the back face; B: the line through the centres of F1 and F2; C: the "
                  "centre of F1. F1 and F2 are the datum features of B and C and are not "
                  "toleranced relative to A|B|C: F1 and F2 within the outline tolerance of "
                  "the plate edges, their distance within the mark position tolerance")
        short = ("A back face; B line F1-F2; C centre of F1 (F1, F2: datum features, see "
                 "Fiducials, <<sheet:order>>)")
    else:
        datums = f"A: {dat['A']}; B: {dat['B']}; C: {dat['C']}"
        short = datums
    need = design.order.inspect_dimples
    few = {k: n for k, n in lines.items() if n < need}
    rule = (f"ISO 14253-1, guarded: a quantity conforms when its measured value +/- its "
            f"expanded uncertainty U (k = {COVERAGE_K:g}) lies inside the tolerance zone, "
            "fails when it lies wholly outside, and is inconclusive otherwise (re-measure); "
            "substrate check exits 0, 1 or 3 accordingly")
    return {"general_tolerance": GENERAL_TOLERANCE, "datum_statement": datums,
            "decision_rule": rule, "section_letter": SECTION_LETTER,
            "datum_short": short, "lines_whole_dimples": lines, "lines_short": few,
            "mirrored": MIRRORED, "scale": plan_scale(design)[1]}


def _height_maps(artifacts: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The manifest meta of the height maps and sag tables (encodings, pixel sizes)."""
    return {
        role: {k: v for k, v in a.items() if k not in ("sha256", "bytes", "description")}
        for role, a in sorted(artifacts.items())
        if role in _HEIGHT_MAP_ROLES
    }


def spec_data(
    design: Design,
    artifacts: dict[str, dict[str, Any]] | None = None,
    *,
    fiducials: list[dict[str, Any]] | None = None,
    polarities: tuple[Polarity, ...] = POLARITIES,
) -> dict[str, Any]:
    """Every number of the spec sheet, JSON-ready; the PDF draws exactly these."""
    artifacts = artifacts or {}
    fids = [dict(f) for f in (fiducials or [])]
    od = order_data(design, artifacts, fids)
    la = _lens_array(design)
    lines = _lines(design, artifacts)
    data = {
        "title": f"Spec sheet: {design.name}",
        "subtitle": (f"{la['type']}; design {design.name}; substrate {__version__}; "
                     "all lengths mm unless marked; third-angle projection"),
        "title_block": _title_block(design, od),
        "order": od,
        "lattice": _lattice(design),
        "cad_forms": _cad_forms(design, artifacts, od["acceptance"]["reference_files"]),
        "drawing": _drawing(design, od, lines),
        "tool": {"name": "substrate", "version": __version__},
        "design_name": design.name,
        "design_sha256": _design_sha256(design),
        "lens_array": la,
        "substrate": _plate(design),
        "lighting": _lighting(design),
        "tolerances": _tolerances(design),
        "polarity": design.polarity,
        "polarities_built": list(polarities),
        "replication": _replication(design, artifacts, polarities),
        "datum": _datum(design),
        "fiducials": fids,
        "height_maps": _height_maps(artifacts),
        "files": _files(artifacts),
        "frames_note": ("Frames: substrate files, the fiducial list, the mask's part "
                        "coordinates and scans are in part coordinates (the substrate face "
                        f"up); master files are {MIRRORED}."),
        "files_note": "the spec sheet's own two files are listed in manifest.json, not here",
    }
    data, anchors = paginate(design, data)
    data["sheets"] = anchors
    return data


def write_spec_json(data: dict[str, Any], path: str | Path) -> Path:
    """The spec sheet as JSON (the same numbers as the PDF)."""
    return atomic_write_text(path, json.dumps(data, indent=2) + "\n")


def write_spec_pdf(design: Design, data: dict[str, Any], path: str | Path) -> Path:
    """The A4 spec sheet as PDF (deterministic bytes: no dates, embedded TrueType)."""
    import matplotlib
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    rc = {"pdf.fonttype": 42, "font.family": FONT, "svg.hashsalt": "substrate",
          "pdf.compression": 6, "path.simplify": False}
    size_in = (PAGE_PT[0] / 72, PAGE_PT[1] / 72)
    buf = io.BytesIO()
    with matplotlib.rc_context(rc):
        if "sheets" not in data:  # numbers made elsewhere: resolve their sheet references
            data, sheets = paginate(design, data)
            data["sheets"] = sheets
        total = data["sheets"]["total"]
        meta = {"Title": data["title"], "Creator": f"substrate {__version__}",
                "Producer": f"substrate {__version__} (matplotlib)", "CreationDate": None,
                "ModDate": None}
        with PdfPages(buf, metadata=meta) as pdf:
            pages = draw_pages(design, data, lambda: (Figure(figsize=size_in), pdf.savefig),
                               total)
    log.info("spec sheet %s: %d pages", Path(path).name, pages)
    return atomic_write_bytes(path, buf.getvalue())
