"""CAD forms of the master that open fast where the single solid is large:

* the unit cell (:func:`write_cell_step`): one cap as a closed solid, its spherical face on
  its rim disc, in the cell's own frame (rim centre at the origin, apex on +z), and
  :func:`write_lattice_table`, where each copy of it goes (the master's file frame);
* an assembly (:func:`write_assembly_step`): the plate with its fiducials as one solid and
  the cell instanced on every lattice site (AP214 NEXT_ASSEMBLY_USAGE_OCCURRENCE with a
  placement each), so a reader transfers one cap, not one per dimple.

The union of the assembly's solids is the master of :mod:`substrate.export.step` (the caps
stand on the plate top; the solids touch, they are not fused). Written directly like that
module: deterministic, no OCC.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..io import atomic_open, atomic_write_text
from ..model.design import Design
from ..version import __version__ as _version
from .features import Feature, features_for, mirrored
from .step import _STAMP, _axes_and_top_plane, _f, _plate_faces, _pt, _refs, _Writer

__all__ = ["write_cell_step", "write_assembly_step", "write_lattice_table", "master_sites"]


def master_sites(design: Design) -> np.ndarray:
    """The lattice sites in the master's file frame (mirrored, x = W - x)."""
    c = design.lattice.centers.copy()
    c[:, 0] = design.size_mm[0] - c[:, 0]  # type: ignore[index]
    return c


def _cap_solid(W: _Writer, design: Design, ax) -> int:
    """A cap on its rim disc, rim centre at the origin: two faces sharing one circle edge."""
    cap = design.cap
    r, R, h = cap.rim_radius_mm, cap.radius_mm, cap.sag_mm
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    p0 = W.add(f"CARTESIAN_POINT('',{_pt(r, 0.0, 0.0)})")
    v0 = W.add(f"VERTEX_POINT('',#{p0})")
    rim_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    circle = W.add(f"CIRCLE('',#{rim_ax},{_f([r])[0]})")
    edge = W.add(f"EDGE_CURVE('',#{v0},#{v0},#{circle},.T.)")
    c = W.add(f"CARTESIAN_POINT('',{_pt(0.0, 0.0, h - R)})")
    # as in the plate's solid: sphere axis horizontal, seam away from the cap
    sph_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{ax.x},#{ax.mz})")
    sphere = W.add(f"SPHERICAL_SURFACE('',#{sph_ax},{_f([R])[0]})")
    top = W.face(W.loop([(edge, True)]), sphere, ".T.")
    base_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.mz},#{ax.x})")
    base = W.face(W.loop([(edge, False)]), W.add(f"PLANE('',#{base_ax})"), ".T.")
    shell = W.add(f"CLOSED_SHELL('',(#{top},#{base}))")
    return W.add(f"MANIFOLD_SOLID_BREP('cap',#{shell})")


def _plate_solid(W: _Writer, design: Design, feats: list[Feature], ax, top_plane: int) -> int:
    """The plate with its marks and pin holes, without caps (the border face is the whole
    plate top)."""
    no_caps = SimpleNamespace(border_loops=[])
    faces = _plate_faces(W, design, no_caps, np.zeros(0, np.int64), feats, "master", ax,
                         top_plane)
    shell = W.add(f"CLOSED_SHELL('',{_refs(faces)})")
    return W.add(f"MANIFOLD_SOLID_BREP('plate',#{shell})")


class _Context:
    """Units, contexts and the entities every product shares."""

    def __init__(self, W: _Writer):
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

    def product(self, W: _Writer, name: str, items: list[int], kind: str) -> tuple[int, int]:
        """A product whose shape is ``items``; returns (product definition, representation)."""
        rep = W.add(f"{kind}('{name}',{_refs(items)},#{self.ctx})")
        prod = W.add(f"PRODUCT('{name}','{name}','',(#{self.pc}))")
        pdf = W.add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
        pd = W.add(f"PRODUCT_DEFINITION('design','',#{pdf},#{self.pdc})")
        pds = W.add(f"PRODUCT_DEFINITION_SHAPE('','',#{pd})")
        W.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})")
        W.add(f"PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{prod}))")
        return pd, rep


def _file(W: _Writer, design: Design, what: str, name: str) -> str:
    head = ("ISO-10303-21;\nHEADER;\n"
            f"FILE_DESCRIPTION(('{what} of {design.name}'),'2;1');\n"
            f"FILE_NAME('{name}','{_STAMP}',('substrate'),(''),'substrate {_version}',"
            f"'substrate {_version}','');\n"
            "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")
    return head + "\n".join(W.lines) + "\nENDSEC;\nEND-ISO-10303-21;\n"


def write_cell_step(design: Design, path: str | Path) -> tuple[Path, dict[str, Any]]:
    """The unit cell: one cap of the master as a closed solid in its own frame."""
    path = Path(path)
    W = _Writer()
    ax, _ = _axes_and_top_plane(W, 0.0)
    solid = _cap_solid(W, design, ax)
    ctx = _Context(W)
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    origin = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    ctx.product(W, "cap", [origin, solid], "ADVANCED_BREP_SHAPE_REPRESENTATION")
    text = _file(W, design, "unit cell (one master cap, rim centre at the origin)", path.name)
    with atomic_open(path) as fh:
        fh.write(text.encode("ascii"))
    cap = design.cap
    return path, {"frame": "cell: rim centre at the origin, rim on z = 0, apex on +z",
                  "radius_mm": cap.radius_mm, "sag_mm": cap.sag_mm,
                  "rim_diameter_mm": design.dimple_diameter_mm}


def write_lattice_table(design: Design, path: str | Path, cell_name: str) -> Path:
    """Where each copy of the unit cell goes: ``index,x_mm,y_mm,z_mm`` in the master's file
    frame, with the lattice vectors and the phase in ``#`` lines."""
    c = master_sites(design)
    a, b = design.lattice.basis
    t = design.base_thickness_mm
    head = [f"# {design.name}: place {cell_name} (rim centre at its origin) at each row, "
            "unrotated; master file frame (mirrored, x = W - x_part), mm",
            f"# part-coordinate lattice vectors a = ({a[0]:.6f}, {a[1]:.6f}), b = ({b[0]:.6f}, "
            f"{b[1]:.6f}); in the master frame x is reversed",
            f"# {len(c)} sites; the plate top is z = {t:g}", "index,x_mm,y_mm,z_mm"]
    rows = [f"{i},{x:.6f},{y:.6f},{t:.6f}" for i, (x, y) in enumerate(c)]
    return atomic_write_text(path, "\n".join(head + rows) + "\n")


def write_assembly_step(design: Design, path: str | Path,
                        features: list[Feature] | None = None) -> tuple[Path, dict[str, Any]]:
    """The master as an assembly: the plate (with its marks) and one cap instanced on every
    lattice site."""
    path = Path(path)
    W = _Writer()
    t = design.base_thickness_mm
    ax, top_plane = _axes_and_top_plane(W, t)
    feats = features_for(design) if features is None else features
    feats = [mirrored(f, design.size_mm[0]) for f in feats]  # type: ignore[index]
    plate = _plate_solid(W, design, feats, ax, top_plane)
    cap = _cap_solid(W, design, ax)
    ctx = _Context(W)
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    origin = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    pd_plate, rep_plate = ctx.product(W, "plate", [origin, plate],
                                      "ADVANCED_BREP_SHAPE_REPRESENTATION")
    pd_cap, rep_cap = ctx.product(W, "cap", [origin, cap], "ADVANCED_BREP_SHAPE_REPRESENTATION")
    sites = master_sites(design)
    pts = W.block([f"CARTESIAN_POINT('',{_pt(x, y, t)})" for x, y in sites])
    places = W.block([f"AXIS2_PLACEMENT_3D('',#{p},#{ax.z},#{ax.x})" for p in pts])
    pd_asm, rep_asm = ctx.product(W, f"{design.name}_master_assembly",
                                  [origin, *places.tolist()], "SHAPE_REPRESENTATION")
    _instance(W, "plate", pd_asm, pd_plate, rep_plate, rep_asm, origin, origin)
    for i, pl in enumerate(places):
        _instance(W, f"cap {i}", pd_asm, pd_cap, rep_cap, rep_asm, origin, int(pl))
    text = _file(W, design, f"master assembly: plate and {len(sites)} instances of one cap",
                 path.name)
    with atomic_open(path) as fh:
        fh.write(text.encode("ascii"))
    return path, {"instances": len(sites), "components": ["plate", "cap"],
                  "frame": "master file frame: mirrored, x = plate width - x_part"}


def _instance(W: _Writer, name: str, pd_asm: int, pd_part: int, rep_part: int, rep_asm: int,
              frm: int, to: int) -> None:
    nauo = W.add(f"NEXT_ASSEMBLY_USAGE_OCCURRENCE('{name}','{name}','',#{pd_asm},#{pd_part},$)")
    pds = W.add(f"PRODUCT_DEFINITION_SHAPE('','',#{nauo})")
    idt = W.add(f"ITEM_DEFINED_TRANSFORMATION('','',#{frm},#{to})")
    rr = W.add(f"( REPRESENTATION_RELATIONSHIP('','',#{rep_part},#{rep_asm}) "
               f"REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION(#{idt}) "
               "SHAPE_REPRESENTATION_RELATIONSHIP() )")
    W.add(f"CONTEXT_DEPENDENT_SHAPE_REPRESENTATION(#{rr},#{pds})")
