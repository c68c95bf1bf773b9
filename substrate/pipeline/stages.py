"""The build stages, in run order. Each is thin: it calls domain functions, writes their
files atomically and registers each under its manifest role with :meth:`BuildContext.add`.

To add a stage: write a function ``(ctx) -> None`` here and put it in :data:`STAGES` before
the spec sheet, which lists every file written before it.
"""

from __future__ import annotations

from collections.abc import Callable

from registration.artwork import GDS_TONE, gds_layer_map, write_dxf, write_gds, write_pdf, write_svg
from registration.fiducials import fiducial_plan, place_fiducials
from registration.mask import CSV_COLUMNS, fiducials_csv
from registration.panel_mask import artwork_for

from ..export import WRITERS, gds_levels, gridsag, heightmap, preview, sampling, spec_sheet
from ..export.features import made_at
from ..export.mask_template import DEFAULT_SAMPLES, FORMAT_VERSION, write_mask_template
from ..export.profiles import (
    BUILD_LINES,
    DEFAULT_STEP_MM,
    lattice_line,
    reference_profile,
    write_reference_csv,
)
from ..export.step_cell import write_cell_step, write_instanced_step, write_lattice_table
from ..io import atomic_write_text
from ..model.polarity import Polarity
from ..optics import Film
from ..reflectance import prepare, write_reflectance_film
from .context import BuildContext
from .panel import panel_outputs

__all__ = ["STAGES", "stage_centers", "stage_cad", "stage_cad_forms", "stage_mask_template",
           "stage_profiles", "stage_mask", "stage_reflectance", "stage_heightmaps",
           "stage_grayscale_gds", "stage_previews", "stage_spec_sheet"]


def stage_centers(ctx: BuildContext) -> None:
    """The dimple centres, part coordinates (role ``dimple_centers_csv``)."""
    c = ctx.design.lattice.centers
    lines = ["x_mm,y_mm"] + [f"{x:.6f},{y:.6f}" for x, y in c]
    p = atomic_write_text(ctx.path(f"{ctx.stem}_dimple_centers.csv"), "\n".join(lines) + "\n")
    ctx.add("dimple_centers_csv", p, f"{len(c)} dimple centres, part coordinates (mm)")


def as_made(ctx: BuildContext, polarity: Polarity):
    """(design, features, facts) of a polarity's files: the master's are drawn at the order's
    master scale (shrinkage compensation), the substrate's at the design (as used)."""
    k = ctx.design.order.scale(0) if polarity == Polarity.MASTER else 1.0
    d, feats = made_at(ctx.design, k)
    return d, feats, ({"scale": k, "scaled_for": "shrinkage of the mouldings to come"}
                      if k != 1.0 else {})


def stage_cad(ctx: BuildContext) -> None:
    """The CAD files of each polarity, one per format of :data:`substrate.export.WRITERS`
    that ``--formats`` names (roles ``<polarity>_<format>``: ``master_step``, ...)."""
    o = ctx.options
    for pol in o.polarities:
        d, feats, facts = as_made(ctx, pol)
        for fmt in WRITERS.values():
            if fmt.name not in o.formats:
                continue
            ctx.progress(fmt.progress(ctx.design, pol, o))
            p, meta = fmt.write_for(d, ctx.path(fmt.file_name(ctx.stem, pol)), pol, feats, o)
            ctx.add(fmt.role(pol), p, fmt.describe(pol, o), **meta, **facts)


def stage_cad_forms(ctx: BuildContext) -> None:
    """Forms of the master that open fast in CAD (roles ``master_cell_step``,
    ``master_lattice_csv``, ``master_instanced_step``): the unit cell, where its copies go,
    and the plate with the cell instanced on the lattice."""
    o = ctx.options
    if Polarity.MASTER not in o.polarities or "step" not in o.formats:
        return
    d, feats, facts = as_made(ctx, Polarity.MASTER)
    ctx.progress(f"CAD forms: unit cell, lattice table, {d.dimple_count} instances of the cell")
    p, meta = write_cell_step(d, ctx.path(f"{ctx.stem}_master_cell.step"))
    ctx.add("master_cell_step", p, "master unit cell: one cap as a closed solid, rim centre at "
            "the origin (AP214, mm)", **meta, **facts)
    t = write_lattice_table(d, ctx.path(f"{ctx.stem}_master_lattice.csv"), p.name)
    ctx.add("master_lattice_csv", t, f"where each copy of {p.name} goes: the lattice sites in "
            "the master's file frame (mm)", rows=d.dimple_count, **facts)
    p, meta = write_instanced_step(d, ctx.path(f"{ctx.stem}_master_instanced.step"),
                                   features=feats)
    ctx.add("master_instanced_step", p, "master, instanced: an assembly of the plate with its "
            "marks and one cap part placed on every lattice site through row sub-assemblies, "
            "held once (a coloured occurrence) by the file's top product; AP214, mm; FreeCAD "
            "0.20 opens it through File > Import and through Import.insert with its defaults",
            **meta, **facts)


def stage_mask_template(ctx: BuildContext) -> None:
    """The mask sampling template (roles ``mask_sampling_template``, ``..._doc``)."""
    n = DEFAULT_SAMPLES
    ctx.progress(f"mask template: {n} x {n} samples per dimple, {ctx.design.dimple_count} dimples")
    npz, js, desc = write_mask_template(ctx.design, ctx.out_dir, samples=n, film=Film(),
                                        stem=ctx.stem)
    s = desc["summary"]
    ctx.add("mask_sampling_template", npz,
            f"mask sampling template: {n} x {n} film samples per dimple with primary and echo "
            f"lighting directions (max echo {s['max_echo_deviation_deg'] or float('nan'):.1f} "
            f"deg); see {js.name}", samples_per_dimple=n, format_version=FORMAT_VERSION,
            doc=js.relative_to(ctx.out_dir).as_posix())
    ctx.add("mask_sampling_template_doc", js, "description of the mask sampling template arrays")


def stage_profiles(ctx: BuildContext) -> None:
    """Reference cross-sections along the rows and the 60 deg direction.

    For each built polarity, registers ``profile_reference_row_x`` and
    ``profile_reference_row_60`` (the design's own polarity, or the first built one) and
    ``profile_reference_<line>_<polarity>`` for the other.
    """
    design = ctx.design
    if len(design.lattice) == 0:
        return
    pols = ctx.options.polarities
    primary = design.polarity if design.polarity in pols else pols[0]
    for name in BUILD_LINES:
        line = lattice_line(design, name)
        for pol in pols:
            ctx.progress(f"reference profile {name} ({pol})")
            prof = reference_profile(design, line, polarity=pol, step_mm=DEFAULT_STEP_MM)
            p = write_reference_csv(ctx.path(f"{ctx.stem}_profile_{name}_{pol}.csv"), prof)
            role = (
                f"profile_reference_{name}" if pol == primary else f"profile_reference_{name}_{pol}"
            )
            what = f"{pol}: reference cross-section along {line.description} (x_mm, z_um)"
            ctx.add(role, p, what,
                    polarity=pol, line=name, step_mm=DEFAULT_STEP_MM, points=len(prof.x_mm),
                    start_mm=list(line.start_mm), end_mm=list(line.end_mm),
                    dimples_crossed=len(prof.crossings), tip_radius_um=prof.tip_radius_um)


#: how the marks stand in each generation (a manifest entry of the mask stage)
FIDUCIAL_RELIEF = {
    "master": "marks and vernier combs standing {h:g} mm",
    "substrate": "marks and vernier combs are recessed {h:g} mm (moulded from the master)",
    "replica_of_substrate": "standing again (a copy of the master)",
    "pins": "through holes in every generation",
}
CHIRALITY = ("every moulding turns the part over, so the master's files are drawn "
             "mirrored (x -> W - x, see manifest 'frames'): the substrate moulded from "
             "it, face up, is in part coordinates, which the artwork and the fiducial "
             "list use; the substrate STEP/STL are in part coordinates.")


def stage_mask(ctx: BuildContext) -> None:
    """Mask artwork (PDF, SVG, DXF, optional GDSII) and the fiducial table."""
    m = ctx.options.mask
    design = ctx.design
    fids = place_fiducials(design)
    plan = fiducial_plan(design)  # what the plate made the layout drop (cached: no second search)
    ctx.progress(plan.summary())
    ctx.progress(f"mask artwork: {len(fids)} registration features, toner side {m.toner_side}, "
                 f"printer scale {m.scale_x:g} x {m.scale_y:g}")
    art, t, info = artwork_for(design, fids, m)
    stem = f"{ctx.stem}_mask"
    meta = {"page_mm": info["page_mm"], "toner_side": m.toner_side, "mirrored": info["mirrored"],
            "printer_scale": info["printer_scale"]}
    what = f"mask artwork, page = plate {design.size_mm[0]:g} x {design.size_mm[1]:g} mm, " \
           f"toner side {m.toner_side}{' (mirrored)' if info['mirrored'] else ''}"
    ctx.add("mask_pdf", write_pdf(art, ctx.path(f"{stem}.pdf")),
            f"{what}; print at 100 % / actual size", **meta)
    ctx.add("mask_svg", write_svg(art, ctx.path(f"{stem}.svg")),
            f"{what}; width/height in mm, 1 user unit = 1 mm", **meta)
    ctx.add("mask_dxf", write_dxf(art, ctx.path(f"{stem}.dxf")),
            f"{what}; $INSUNITS = 4 (mm), each region one hatch", **meta)
    if m.gds or design.order.mask == "chrome":
        gds = write_gds(art, ctx.path(f"{stem}.gds"), cell_name="MASK")
        ctx.add("mask_gds", gds, f"{what}; GDSII, 1 user unit = 1 um, 1 nm grid", **meta,
                user_unit_um=1.0, database_unit_nm=1.0, tone=GDS_TONE)
        lm = atomic_write_text(ctx.path(f"{stem}_layers.txt"), gds_layer_map(art, gds.name))
        ctx.add("mask_gds_layers", lm, f"layer map and tone of {gds.name}")
    p = atomic_write_text(ctx.path(f"{ctx.stem}_fiducials.csv"),
                          fiducials_csv(design, fids, t, dimples=m.csv_dimples))
    ctx.add("fiducials_csv", p, "registration features (and dimple centres)" if m.csv_dimples
            else "registration features: part and mask coordinates (mm)",
            columns=list(CSV_COLUMNS),
            rows=len(fids) + (design.dimple_count if m.csv_dimples else 0))
    ctx.extra["fiducials"] = [f.to_dict() for f in fids]
    if design.panel is not None:  # each part's own artwork; manifest 'parts' (pipeline/panel.py)
        panel_outputs(ctx, fids)
    h = design.fiducial_height_mm
    note = plan.to_dict()
    note["dropped"] += info.pop("mask_dropped", [])
    ctx.extra["registration"] = {
        "fiducial_relief": {k: v.format(h=h) for k, v in FIDUCIAL_RELIEF.items()},
        "chirality": CHIRALITY,
        **note,
        **({"notes": list(ctx.options.design_notes)} if ctx.options.design_notes else {}),
        **info,
    }


def stage_reflectance(ctx: BuildContext) -> None:
    """The reflectance film when a function is given (roles ``reflectance_film_pdf``,
    ``reflectance_film_tiff``; with the simulation ``reflectance_simulation_json``,
    ``reflectance_frames_png``, ``reflectance_frames_gif``, ``reflectance_dimple_png``)."""
    r, m = ctx.options.reflectance, ctx.options.mask
    if r is None:
        return
    job = prepare(ctx.design, r, m)
    arts, section = write_reflectance_film(job, ctx.out_dir, ctx.stem, ctx.progress)
    for a in arts:
        ctx.add(a.role, a.path, a.description, **a.facts)
    ctx.extra["reflectance"] = section


def stage_heightmaps(ctx: BuildContext) -> None:
    """The plate height map PNG, the Zemax grid sag and the x-y-z sag table."""
    d = ctx.design
    pol = ctx.options.shown_polarity
    requested = ctx.options.heightmap_pixel_um
    um, note = heightmap.plate_pixel_um(d, requested)
    if note:
        ctx.progress(note)
    made, feats, facts = as_made(ctx, pol)
    grid = sampling.plate_grid(made, um * 1e-3)
    ctx.progress(f"height map {pol}: {grid.nx} x {grid.ny} px at {um:g} um, 16-bit PNG")
    p, meta = heightmap.write_heightmap_png(made, ctx.path(f"{d.name}_heightmap.png"),
                                            pixel_um=um, polarity=pol, features=feats)
    meta.update(facts)
    if note:
        meta["note"] = note
    mask = None
    if not made.plate_outline.is_axis_rectangle:  # off the plate is level 0, as a master's land
        mask, mask_meta = heightmap.write_plate_mask_png(
            made, ctx.path(f"{d.name}_heightmap_mask.png"), pixel_um=um, polarity=pol)
        meta["plate_mask"] = mask.name
    ctx.add("heightmap_png", p,
            f"{pol} height map, 16-bit grey, {um:g} um pixels, "
            f"{meta['height_um_per_level']:.4g} um per level (grayscale lithography)", **meta)
    if mask is not None:
        ctx.add("heightmap_mask_png", mask, f"plate mask of {p.name}: 255 on the "
                f"{made.plate_outline.shape} plate, 0 off it (same grid)", **mask_meta)
    table_um, note = heightmap.table_pixel_um(d, requested)
    if note:
        ctx.progress(note)
    ctx.progress(f"Zemax grid sag and x-y-z table {pol}: {sampling.SAG_REGION_PITCHES:g}-pitch "
                 f"region at {table_um:g} um")
    p, meta = gridsag.write_zemax_grid_sag(d, ctx.path(f"{d.name}_zemax_grid_sag.dat"),
                                           pixel_um=table_um, polarity=pol)
    ctx.add("zemax_grid_sag", p,
            f"{pol} OpticStudio grid sag (mm), {meta['points_x']} x {meta['points_y']} points "
            f"over a {meta['region_mm'][0]:.3g} mm region", **meta)
    p, meta = gridsag.write_sag_xyz(d, ctx.path(f"{d.name}_sag_xyz.txt"), pixel_um=table_um,
                                    polarity=pol)
    ctx.add("sag_xyz", p,
            f"{pol} x-y-z sag table (um), {meta['points_x']} x {meta['points_y']} points "
            f"over a {meta['region_mm'][0]:.3g} mm region", **meta)


def stage_grayscale_gds(ctx: BuildContext) -> None:
    """Grayscale GDSII of each polarity (roles ``<polarity>_grayscale_gds`` and its layer map
    ``<polarity>_grayscale_gds_layers``): one cap cell of N level contours on the lattice."""
    o = ctx.options
    for pol in o.polarities:
        d, feats, facts = as_made(ctx, pol)
        n = gds_levels.check_levels_tolerance(d, o.gds_levels)
        ctx.progress(f"grayscale GDS {pol}: {n} levels, one cap cell on the lattice")
        p, meta = gds_levels.write_grayscale_gds(
            d, ctx.path(f"{ctx.stem}_{pol}_grayscale.gds"), polarity=pol, levels=n,
            level_map=o.gds_level_map, features=feats)
        ctx.add(f"{pol}_grayscale_gds", p,
                f"{pol} for grayscale lithography and laser writers: GDSII, {n} "
                f"height levels of {meta['level_step_um']:.4g} um, 1 um user unit",
                **meta, **facts)
        lm = atomic_write_text(ctx.path(f"{ctx.stem}_{pol}_grayscale_layers.txt"),
                               gds_levels.layer_map_text(d, n, o.gds_level_map, pol,
                                                         p.name))
        ctx.add(f"{pol}_grayscale_gds_layers", lm, f"layer map and tone of {p.name}")


def stage_previews(ctx: BuildContext) -> None:
    """The whole-sheet and close-up previews of the master (or the first polarity)."""
    d = ctx.design
    pol = ctx.options.shown_polarity
    w, h = preview.WINDOW_PX
    ctx.progress(f"preview {pol}: whole sheet, {w} x {h} px (pyvista off screen)")
    look = {"vertical_exaggeration": 1, "projection": "parallel, from the front (-y)",
            "lighting": "key light from the picture's upper left"}
    p, meta = preview.render_sheet_meta(d, ctx.path(f"{d.name}_preview_sheet.png"), polarity=pol)
    ctx.add("preview_sheet_png", p, f"{pol} rendered, whole sheet, titled, scale bar, fiducials "
            "marked (picture, not for manufacture)", polarity=pol,
            samples_long_side=preview.sheet_samples(d), **look, **meta)
    side = preview.closeup_side_mm(d)
    ctx.progress(f"preview {pol}: close-up, {side:g} mm square")
    p, meta = preview.render_closeup_meta(d, ctx.path(f"{d.name}_preview_closeup.png"),
                                          polarity=pol)
    ctx.add("preview_closeup_png", p,
            f"{pol} rendered, close-up {side:g} mm square with its scale bar (picture, not for "
            "manufacture)", polarity=pol, **look, **meta)


def stage_spec_sheet(ctx: BuildContext) -> None:
    """Spec sheet JSON and PDF over every file written so far (keep it last)."""
    d = ctx.design
    data = spec_sheet.spec_data(d, ctx.artifacts, fiducials=ctx.extra.get("fiducials"),
                                polarities=ctx.options.polarities)
    ctx.progress(f"spec sheet: {len(data['files'])} files listed with sha256, JSON and A4 PDF")
    pj = spec_sheet.write_spec_json(data, ctx.path(f"{d.name}_spec_sheet.json"))
    pp = spec_sheet.write_spec_pdf(d, data, ctx.path(f"{d.name}_spec_sheet.pdf"))
    ctx.add("spec_sheet_json", pj, "spec sheet numbers, JSON (same as the PDF)",
            files_listed=len(data["files"]))
    ctx.add("spec_sheet_pdf", pp, "spec sheet, A4: plan, section, numbers, tolerances, files",
            files_listed=len(data["files"]))


#: (name, stage) in run order; the spec sheet stays last
STAGES: tuple[tuple[str, Callable[[BuildContext], None]], ...] = (
    ("dimple centres", stage_centers),
    ("CAD", stage_cad),
    ("CAD forms", stage_cad_forms),
    ("mask sampling template", stage_mask_template),
    ("reference profiles", stage_profiles),
    ("mask artwork", stage_mask),
    ("reflectance film", stage_reflectance),
    ("height maps", stage_heightmaps),
    ("grayscale GDS", stage_grayscale_gds),
    ("previews", stage_previews),
    ("spec sheet", stage_spec_sheet),
)
