"""CAD forms of the master that open fast where the single solid is large:

* the unit cell (:func:`write_cell_step`): one cap as a closed solid, its spherical face on
  its rim disc, in the cell's own frame (rim centre at the origin, apex on +z), and
  :func:`write_lattice_table`, where each copy of it goes (the master's file frame);
* the instanced master (:func:`write_instanced_step`): an AP214 assembly written the way CAD
  systems (and OCC's own ``STEPCAFControl_Writer``) write one: a product per part, the plate
  with its fiducials and the cap, each one solid; a product ``row of n caps`` per row length,
  holding its n caps (or, where there are many row lengths, one ``run of 2**k caps`` per
  binary digit of n, each run two of the run below; :data:`DIRECT_OCCURRENCES`); the master
  product, holding the plate and one row on every row of the lattice; and the file's top
  product, holding the master once, that occurrence coloured (:func:`_occurrence_colour`:
  the form FreeCAD 0.20's ``Import.insert`` takes with its defaults). Each occurrence is a
  ``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` with its ``CONTEXT_DEPENDENT_SHAPE_REPRESENTATION``
  (``REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION`` through an
  ``ITEM_DEFINED_TRANSFORMATION`` of two placements). A reader
  builds one cap and places copies: an A4 sheet of 60,706 caps is 701 occurrences, a
  150 mm wafer with 80 row lengths 469 (with runs), and each opens in seconds where its single
  solid takes minutes (``bench/bench_cad_forms.py``, ``bench/bench_freecad.py``). OCC's XDE
  reader slows down with the square of the occurrence count (one product per row length
  holding its caps: 7,688 occurrences on that wafer, 50 s; one per cap: 8 s at 6,400 caps),
  hence the runs where rows alone would be many. An earlier form put two levels into one
  product through ``MAPPED_ITEM``; the product structure is what every assembly importer
  reads (docs/cad.md).

The union of the instanced solids is the master of :mod:`substrate.export.step` (the caps
stand on the plate top; the solids touch, they are not fused). Written directly like that
module: deterministic, no OCC. The file header, the products and the lattice table say the
frame: the master's files are mirrored (x = W - x_part), because a cast mirrors.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..io import atomic_open, atomic_write_text
from ..model.design import Design
from ..model.polarity import Polarity
from ..version import __version__ as _version
from .features import Feature, features_for, mirrored
from .part21 import STAMP, Part21Writer, point, real, refs
from .step import axes_and_top_plane, file_frame, plate_faces

__all__ = ["write_cell_step", "write_instanced_step", "write_lattice_table", "master_sites",
           "rows_of", "DIRECT_OCCURRENCES"]


def master_sites(design: Design) -> np.ndarray:
    """The lattice sites in the master's file frame (mirrored, x = W - x)."""
    return design.lattice.mirrored_x(design.size_mm[0]).centers  # type: ignore[index]


def _cap_solid(W: Part21Writer, design: Design, ax) -> int:
    """A cap on its rim disc, rim centre at the origin: two faces sharing one circle edge."""
    cap = design.cap
    r, R, h = cap.rim_radius_mm, cap.radius_mm, cap.sag_mm
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    p0 = W.add(f"CARTESIAN_POINT('',{point(r, 0.0, 0.0)})")
    v0 = W.add(f"VERTEX_POINT('',#{p0})")
    rim_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    circle = W.add(f"CIRCLE('',#{rim_ax},{real([r])[0]})")
    edge = W.add(f"EDGE_CURVE('',#{v0},#{v0},#{circle},.T.)")
    c = W.add(f"CARTESIAN_POINT('',{point(0.0, 0.0, h - R)})")
    # as in the plate's solid: sphere axis horizontal, seam away from the cap
    sph_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{ax.x},#{ax.mz})")
    sphere = W.add(f"SPHERICAL_SURFACE('',#{sph_ax},{real([R])[0]})")
    top = W.face(W.loop([(edge, True)]), sphere, ".T.")
    base_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.mz},#{ax.x})")
    base = W.face(W.loop([(edge, False)]), W.add(f"PLANE('',#{base_ax})"), ".T.")
    shell = W.add(f"CLOSED_SHELL('',(#{top},#{base}))")
    return W.add(f"MANIFOLD_SOLID_BREP('cap',#{shell})")


def _plate_solid(W: Part21Writer, design: Design, feats: list[Feature], ax, top_plane: int) -> int:
    """The plate with its marks and pin holes, without caps (the border face is the whole
    plate top)."""
    no_caps = SimpleNamespace(border_loops=[],
                              border_regions=lambda pts: [(None, [], list(range(len(pts))))])
    outline = design.plate_outline.mirrored_x(design.size_mm[0])  # type: ignore[index]
    faces = plate_faces(W, design, no_caps, np.zeros(0, np.int64), feats, Polarity.MASTER, ax,
                         top_plane, outline)
    shell = W.add(f"CLOSED_SHELL('',{refs(faces)})")
    return W.add(f"MANIFOLD_SOLID_BREP('plate',#{shell})")


class _Context:
    """Units, contexts and the entities every product shares."""

    def __init__(self, W: Part21Writer):
        u_len = W.add("( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )")
        u_ang = W.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
        u_sr = W.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
        unc = W.add(f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#{u_len},"
                    "'distance_accuracy_value','confusion accuracy')")
        self.ctx = W.add("( GEOMETRIC_REPRESENTATION_CONTEXT(3) "
                         f"GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc})) "
                         f"GLOBAL_UNIT_ASSIGNED_CONTEXT((#{u_len},#{u_ang},#{u_sr})) "
                         "REPRESENTATION_CONTEXT('Context #1','3D Context with UNIT and "
                         "UNCERTAINTY') )")
        self.app = W.add("APPLICATION_CONTEXT('core data for automotive mechanical design "
                         "processes')")
        W.add("APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',"
              f"2000,#{self.app})")
        self.pc = W.add(f"PRODUCT_CONTEXT('',#{self.app},'mechanical')")
        self.pdc = W.add(f"PRODUCT_DEFINITION_CONTEXT('part definition',#{self.app},'design')")

    def product(self, W: Part21Writer, name: str, items: list[int], kind: str,
                description: str = "") -> tuple[int, int]:
        """A product whose shape is ``items``; returns (product definition, representation)."""
        rep = W.add(f"{kind}('{name}',{refs(items)},#{self.ctx})")
        prod = W.add(f"PRODUCT('{name}','{name}','{description}',(#{self.pc}))")
        pdf = W.add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
        pd = W.add(f"PRODUCT_DEFINITION('design','',#{pdf},#{self.pdc})")
        pds = W.add(f"PRODUCT_DEFINITION_SHAPE('','',#{pd})")
        W.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})")
        W.add(f"PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{prod}))")
        return pd, rep


def master_frame(design: Design) -> str:
    """The master's file frame in words, for file headers (ASCII, with the plate width)."""
    return file_frame(design, Polarity.MASTER)


CELL_FRAME = ("cell frame: rim centre at the origin, rim on z = 0, apex on +z, mm (a cap is "
              "symmetric: mirroring leaves it unchanged)")


def _file(W: Part21Writer, design: Design, what: str, name: str, frame: str) -> str:
    head = ("ISO-10303-21;\nHEADER;\n"
            f"FILE_DESCRIPTION(('{what} of {design.name}','{frame}'),'2;1');\n"
            f"FILE_NAME('{name}','{STAMP}',('substrate'),(''),'substrate {_version}',"
            f"'substrate {_version}','');\n"
            "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")
    return head + "\n".join(W.lines) + "\nENDSEC;\nEND-ISO-10303-21;\n"


def write_cell_step(design: Design, path: str | Path) -> tuple[Path, dict[str, Any]]:
    """The unit cell: one cap of the master as a closed solid in its own frame."""
    path = Path(path)
    W = Part21Writer()
    ax, _ = axes_and_top_plane(W, 0.0)
    solid = _cap_solid(W, design, ax)
    ctx = _Context(W)
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    origin = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    ctx.product(W, "cap", [origin, solid], "ADVANCED_BREP_SHAPE_REPRESENTATION", CELL_FRAME)
    text = _file(W, design, "unit cell (one master cap, rim centre at the origin)", path.name,
                 CELL_FRAME)
    with atomic_open(path) as fh:
        fh.write(text.encode("ascii"))
    cap = design.cap
    return path, {"frame": "cell: rim centre at the origin, rim on z = 0, apex on +z",
                  "radius_mm": cap.radius_mm, "sag_mm": cap.sag_mm,
                  "rim_diameter_mm": design.dimple_diameter_mm}


def write_lattice_table(design: Design, path: str | Path, cell_name: str) -> Path:
    """Where each copy of the unit cell goes: ``index,x_mm,y_mm,z_mm`` in the master's file
    frame, with the frame, the lattice vectors and the phase in ``#`` lines."""
    c = master_sites(design)
    a, b = design.lattice.basis
    t = design.base_thickness_mm
    head = [f"# {design.name}: place {cell_name} (rim centre at its origin) at each row, "
            "unrotated, mm",
            f"# {master_frame(design)}",
            f"# part-coordinate lattice vectors a = ({a[0]:.6f}, {a[1]:.6f}), b = ({b[0]:.6f}, "
            f"{b[1]:.6f}); in the master frame x is reversed",
            f"# {len(c)} sites; the plate top is z = {t:g}", "index,x_mm,y_mm,z_mm"]
    rows = [f"{i},{x:.6f},{y:.6f},{t:.6f}" for i, (x, y) in enumerate(c)]
    return atomic_write_text(path, "\n".join(head + rows) + "\n")


def rows_of(sites: np.ndarray, pitch_mm: float, angle_deg: float
            ) -> dict[int, list[tuple[float, float]]]:
    """Runs of sites one pitch apart along the rows: run length -> the first site of each."""
    along, across = (0, 1) if angle_deg == 0 else (1, 0)
    tol = 1e-6 * pitch_mm
    out: dict[int, list[tuple[float, float]]] = {}
    keys = np.round(sites[:, across] / tol)
    for k in np.unique(keys):
        row = sites[keys == k]
        row = row[np.argsort(row[:, along])]
        breaks = np.nonzero(np.abs(np.diff(row[:, along]) - pitch_mm) > tol)[0] + 1
        for run in np.split(row, breaks):
            out.setdefault(len(run), []).append((float(run[0, 0]), float(run[0, 1])))
    return out


#: up to this many occurrences, each row product holds its caps; past it (many row lengths,
#: e.g. a 150 mm wafer: 7,688, which OCC's XDE reader took 50 s over) rows are built from
#: runs of 2**k caps (469 there, 1.0 s). The runs' deeper tree costs FreeCAD's File > Import
#: more where there are few row lengths (A4: 86 s against 56 to 62 s, back to back).
DIRECT_OCCURRENCES = 2000


def write_instanced_step(design: Design, path: str | Path,
                         features: list[Feature] | None = None) -> tuple[Path, dict[str, Any]]:
    """The master as an assembly: the plate (with its marks) and one cap part placed on every
    lattice site through row sub-assemblies (see the module doc)."""
    path = Path(path)
    W = Part21Writer()
    t = design.base_thickness_mm
    ax, top_plane = axes_and_top_plane(W, t)
    feats = features_for(design) if features is None else features
    feats = [mirrored(f, design.size_mm[0]) for f in feats]  # type: ignore[index]
    plate = _plate_solid(W, design, feats, ax, top_plane)
    cap = _cap_solid(W, design, ax)
    ctx = _Context(W)
    frame = master_frame(design)
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    origin = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    cap_part = ctx.product(W, "cap", [origin, cap], "ADVANCED_BREP_SHAPE_REPRESENTATION",
                           CELL_FRAME)
    plate_part = ctx.product(W, "plate", [origin, plate], "ADVANCED_BREP_SHAPE_REPRESENTATION",
                             frame)
    step = np.array([1.0, 0.0]) if design.lattice_angle_deg == 0 else np.array([0.0, 1.0])
    rows = rows_of(master_sites(design), design.pitch_mm, design.lattice_angle_deg)
    uses = _Occurrences(W, origin)
    # caps straight in each row product while that stays small, else rows of binary runs
    direct = sum(rows) + sum(len(v) for v in rows.values()) + 1 <= DIRECT_OCCURRENCES
    longest = 0 if direct else max(rows, default=0)
    runs = _runs(W, ctx, uses, cap_part, origin, longest, step * design.pitch_mm, ax)
    row_uses = []
    for n, starts in sorted(rows.items()):
        if direct:
            bits, at = [0] * n, np.arange(n)
        else:
            bits = [k for k in range(len(runs)) if n >> k & 1][::-1]  # longest run first
            at = np.cumsum([0] + [1 << k for k in bits])[:-1]
        places = _placements(W, at[:, None] * step * design.pitch_mm, 0.0, ax)
        row_part = ctx.product(W, f"row of {n} caps", [origin, *places], "SHAPE_REPRESENTATION",
                               f"{n} caps one pitch apart along the row")
        if direct:
            uses.add(row_part, cap_part, places, "cap")
        else:
            for k, place in zip(bits, places, strict=True):
                uses.add(row_part, runs[k], [place], "run" if k else "cap")
        row_uses.append((row_part, _placements(W, np.array(starts), t, ax)))
    plate_at = _placements(W, np.zeros((1, 2)), 0.0, ax)
    master_items = [origin, *plate_at, *(i for _, pl in row_uses for i in pl)]
    master = ctx.product(W, f"{design.name}_master", master_items, "SHAPE_REPRESENTATION",
                         frame)
    uses.add(master, plate_part, plate_at, "plate")
    for row_part, places in row_uses:
        uses.add(master, row_part, places, "row")
    # the file's top product holds the master once, that occurrence coloured (see _wrapped)
    at = _placements(W, np.zeros((1, 2)), 0.0, ax)
    top = ctx.product(W, f"{design.name}_master_instanced", [origin, *at],
                      "SHAPE_REPRESENTATION", frame)
    _occurrence_colour(W, ctx, uses.add(top, master, at, "master")[0], origin, plate)
    n_sites = sum(n * len(v) for n, v in rows.items())
    text = _file(W, design, f"master: assembly of the plate and {n_sites} occurrences of one "
                 "cap", path.name, frame)
    with atomic_open(path) as fh:
        fh.write(text.encode("ascii"))
    return path, {"instances": n_sites, "row_kinds": len(rows),
                  "rows": sum(len(v) for v in rows.values()), "occurrences": uses.count,
                  "frame": "master file frame: mirrored, x = plate width - x_part"}


def _runs(W: Part21Writer, ctx: _Context, uses: _Occurrences, cap_part: tuple[int, int],
          origin: int, longest: int, step: np.ndarray, ax) -> list[tuple[int, int]]:
    """Products of 2**k caps in a row (k = 0 is the cap itself), each two of the one before:
    a row of n caps is then one run per binary digit of n, so a sheet with many row lengths
    (a wafer: 80) needs hundreds of occurrences, not one per cap of each row length (OCC's
    XDE reader slows down with their square: 7,688 took 50 s)."""
    runs = [cap_part]
    while 1 << len(runs) <= longest:
        half = 1 << (len(runs) - 1)
        places = _placements(W, np.array([[0.0, 0.0], half * step]), 0.0, ax)
        runs.append(ctx.product(W, f"run of {2 * half} caps", [origin, *places],
                                "SHAPE_REPRESENTATION", f"{2 * half} caps one pitch apart"))
        uses.add(runs[-1], runs[-2], places, "run" if half > 1 else "cap")
    return runs


def _placements(W: Part21Writer, xy: np.ndarray, z: float, ax) -> list[int]:
    """AXIS2_PLACEMENT_3Ds (unrotated) at the points ``xy`` at height ``z``."""
    pts = W.block([f"CARTESIAN_POINT('',{point(x, y, z)})" for x, y in xy])
    return W.block([f"AXIS2_PLACEMENT_3D('',#{p},#{ax.z},#{ax.x})" for p in pts]).tolist()


class _Occurrences:
    """NEXT_ASSEMBLY_USAGE_OCCURRENCEs with their placing CONTEXT_DEPENDENT_SHAPE_
    REPRESENTATIONs, numbered through the file (the pattern of OCC's assembly writer)."""

    def __init__(self, W: Part21Writer, origin: int):
        self.W, self.origin, self.count = W, origin, 0

    def add(self, parent: tuple[int, int], child: tuple[int, int], places: list[int],
            name: str) -> list[int]:
        """``child`` (product definition, representation) placed in ``parent`` at each of
        ``places`` (placements that are items of the parent's representation); returns the
        occurrences' PRODUCT_DEFINITION_SHAPEs."""
        W, (ppd, prep), (cpd, crep) = self.W, parent, child
        ids = range(self.count + 1, self.count + 1 + len(places))
        self.count += len(places)
        idt = W.block([f"ITEM_DEFINED_TRANSFORMATION('','',#{self.origin},#{p})" for p in places])
        rel = W.block([f"( REPRESENTATION_RELATIONSHIP('','',#{crep},#{prep}) "
                       f"REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION(#{i}) "
                       "SHAPE_REPRESENTATION_RELATIONSHIP() )" for i in idt])
        nauo = W.block([f"NEXT_ASSEMBLY_USAGE_OCCURRENCE('{k}','{name} {k}','',#{ppd},#{cpd},$)"
                        for k in ids])
        pds = W.block([f"PRODUCT_DEFINITION_SHAPE('Placement','Placement of an item',#{u})"
                       for u in nauo])
        W.block([f"CONTEXT_DEPENDENT_SHAPE_REPRESENTATION(#{r},#{s})"
                 for r, s in zip(rel, pds, strict=True)])
        return pds.tolist()


#: the colour of the master's one occurrence in the file's top product (a nickel grey, sRGB)
MASTER_COLOUR = (0.72, 0.72, 0.74)


def _occurrence_colour(W: Part21Writer, ctx: _Context, pds: int, origin: int, item: int) -> None:
    """A surface colour on one occurrence (the styled item in the context of the
    occurrence's own shape representation, as OCC's STEPCAFControl_Writer writes an instance
    colour).

    Why the master is wrapped like this: FreeCAD 0.20's ``Import.insert`` with its default
    preferences ("merge compound" on) folds any import whose root is not a ``Part::Feature``
    into one new feature, removes the objects it made and then reads them again (a use after
    free: it crashes on every assembly). An assembly whose single occurrence carries a colour
    of its own comes in as a ``Part::Compound2`` (a ``Part::Feature``) holding the assembly,
    so nothing is folded; the instancing stays (``bench/bench_freecad.py``, docs/cad.md)."""
    sr = W.add(f"SHAPE_REPRESENTATION('',(#{origin}),#{ctx.ctx})")
    W.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{sr})")
    rgb = ",".join(real(MASTER_COLOUR))
    ref = W.add(f"COLOUR_RGB('nickel',{rgb})")
    for wrap in ("FILL_AREA_STYLE_COLOUR('',#{})", "FILL_AREA_STYLE('',(#{}))",
                 "SURFACE_STYLE_FILL_AREA(#{})", "SURFACE_SIDE_STYLE('',(#{}))",
                 "SURFACE_STYLE_USAGE(.BOTH.,#{})"):
        ref = W.add(wrap.format(ref))  # each style entity holds the one before
    style = W.add(f"PRESENTATION_STYLE_BY_CONTEXT((#{ref}),#{sr})")
    styled = W.add(f"STYLED_ITEM('color',(#{style}),#{item})")
    W.add(f"MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION('',(#{styled}),#{ctx.ctx})")
