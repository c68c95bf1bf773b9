"""STEP (ISO 10303-21, AP214 AUTOMOTIVE_DESIGN) of the master or the substrate, written directly.

Why not OCC's STEP writer: it costs about 1 ms per cap (0.8 to 1.2 ms measured on a 2-core
machine), a minute for an A4 sheet, and it has to be fed a B-rep that OCC must first
assemble. The part is a plate plus N identical caps whose topology is known exactly
(:mod:`substrate.export.topology`), so the entities are written from the lattice with numpy
and string formatting: one MANIFOLD_SOLID_BREP whose CLOSED_SHELL holds one
SPHERICAL_SURFACE face per cap, the planar land and border faces and the plate's sides and
bottom; every edge is shared by exactly two faces. The output is checked by reading it
back with OCC (STEPControl_Reader, BRepCheck_Analyzer, volume) in ``tests/export/test_step.py``.

The file is deterministic: a fixed time stamp, entity numbers in a fixed order.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..io import atomic_open
from ..model.design import Design
from ..model.outline import Outline
from ..model.polarity import Polarity
from ..version import __version__
from .features import Feature, Line, features_for, mirrored
from .formats import CadFormat
from .part21 import STAMP, Part21Writer, point, real, refs
from .topology import Topology, topology

log = logging.getLogger(__name__)

__all__ = ["FORMAT", "STEP_BYTES_PER_CAP", "write_step", "step_text_blocks", "file_frame",
           "axes_and_top_plane", "plate_faces"]

#: entity lines per yielded block of text
_BLOCK_LINES = 200_000


@dataclass(frozen=True)
class _Axes:
    """Entity ids of the shared DIRECTIONs +z, +x and -z."""

    z: int
    x: int
    mz: int


def _column(xy: np.ndarray, z: float) -> np.ndarray:
    """(N, 3) points: plan positions ``xy`` at height ``z``."""
    return np.column_stack([xy, np.full(len(xy), z)])


# -- fiducial marks and pin holes -----------------------------------------------------------
def _feature_outline_edges(W: Part21Writer, pieces, z: float, pp, vv, ax: _Axes) -> list[int]:
    """The EDGE_CURVEs of a feature's outline at height ``z`` (points pp, vertices vv)."""
    m = len(pieces)
    out = []
    for j, pc in enumerate(pieces):
        if isinstance(pc, Line):
            d = np.subtract(pc.p1, pc.p0)
            a, b = real(d / np.hypot(*d))
            di = W.add(f"DIRECTION('',({a},{b},0.))")
            vec = W.add(f"VECTOR('',#{di},1.)")
            ln = W.add(f"LINE('',#{pp[j]},#{vec})")
        else:
            c = W.add(f"CARTESIAN_POINT('',{point(pc.c[0], pc.c[1], z)})")
            pl = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{ax.z},#{ax.x})")
            ln = W.add(f"CIRCLE('',#{pl},{real([pc.r])[0]})")
        out.append(W.add(f"EDGE_CURVE('',#{vv[j]},#{vv[(j + 1) % m]},#{ln},.T.)"))
    return out


def _feature_wall_surface(W: Part21Writer, pc, p_start: int, z0: float, ax: _Axes) -> int:
    """The PLANE (line piece, through its start point) or CYLINDRICAL_SURFACE (arc piece)
    of one wall of a feature."""
    if isinstance(pc, Line):
        d = np.subtract(pc.p1, pc.p0)
        d = d / np.hypot(*d)
        nx, ny = real([d[1], -d[0]])
        ddx, ddy = real(d)
        n_id = W.add(f"DIRECTION('',({nx},{ny},0.))")
        r_id = W.add(f"DIRECTION('',({ddx},{ddy},0.))")
        pl = W.add(f"AXIS2_PLACEMENT_3D('',#{p_start},#{n_id},#{r_id})")
        return W.add(f"PLANE('',#{pl})")
    am = 0.5 * (pc.a0 + pc.a1) + np.pi  # seam opposite the arc
    rx, ry = real([np.cos(am), np.sin(am)])
    r_id = W.add(f"DIRECTION('',({rx},{ry},0.))")
    c = W.add(f"CARTESIAN_POINT('',{point(pc.c[0], pc.c[1], z0)})")
    pl = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{ax.z},#{r_id})")
    return W.add(f"CYLINDRICAL_SURFACE('',#{pl},{real([pc.r])[0]})")


def _feature_entities(W: Part21Writer, f: Feature, t: float, polarity: Polarity, ax: _Axes
                      ) -> tuple[int, int | None, list[int]]:
    """Entities of one extrusion feature; returns (border loop, bottom loop or None, faces)."""
    z1 = f.z1(t, polarity)
    e0, e1, faces = _prism(W, f.pieces, t, z1, ax)
    m = len(e0)
    border_loop = W.loop([(e0[j], False) for j in reversed(range(m))])
    if f.kind == "hole":
        return border_loop, W.loop([(e1[j], True) for j in range(m)]), faces
    o = W.add(f"CARTESIAN_POINT('',(0.,0.,{real([z1])[0]}))")
    pl = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    plane = W.add(f"PLANE('',#{pl})")
    faces.append(W.face(W.loop([(e1[j], True) for j in range(m)]), plane))
    return border_loop, None, faces


# -- caps and land ------------------------------------------------------------------------
def axes_and_top_plane(W: Part21Writer, t: float) -> tuple[_Axes, int]:
    """The shared directions and the PLANE of the plate top."""
    ax = _Axes(z=W.add("DIRECTION('',(0.,0.,1.))"), x=W.add("DIRECTION('',(1.,0.,0.))"),
               mz=W.add("DIRECTION('',(0.,0.,-1.))"))
    o_top = W.add(f"CARTESIAN_POINT('',(0.,0.,{real([t])[0]}))")
    top_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o_top},#{ax.z},#{ax.x})")
    return ax, W.add(f"PLANE('',#{top_ax})")


def _cap_surfaces(W: Part21Writer, design: Design, topo: Topology, polarity: Polarity, ax: _Axes
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per dimple: its SPHERICAL_SURFACE and its rim CIRCLE."""
    cap = design.cap
    t = design.base_thickness_mm
    sign = 1.0 if polarity == Polarity.MASTER else -1.0
    c = topo.centers
    zc = t + sign * (cap.sag_mm - cap.radius_mm)  # sphere centre below (master) / above
    sph_c = W.points(_column(c, zc))
    rim_c = W.points(_column(c, t))
    # sphere axis horizontal, seam meridian pointing away from the cap: the cap face then
    # holds no pole and no seam, a plain patch of the (u, v) domain around the equator
    seam = ax.mz if polarity == Polarity.MASTER else ax.z
    sph_ax = W.block([f"AXIS2_PLACEMENT_3D('',#{i},#{ax.x},#{seam})" for i in sph_c])
    rim_ax = W.block([f"AXIS2_PLACEMENT_3D('',#{i},#{ax.z},#{ax.x})" for i in rim_c])
    R = real([cap.radius_mm])[0]
    r = real([cap.rim_radius_mm])[0]
    sph = W.block([f"SPHERICAL_SURFACE('',#{i},{R})" for i in sph_ax])
    circ = W.block([f"CIRCLE('',#{i},{r})" for i in rim_ax])
    return sph, circ


def _lattice_edges(W: Part21Writer, topo: Topology, p_ids: np.ndarray, vp_ids: np.ndarray,
                   circ: np.ndarray) -> np.ndarray:
    """EDGE_CURVEs in topology edge order: the rim arcs, then the segments between rims."""
    v0, v1 = topo.edge_vertices()
    na = topo.n_arcs
    arc_circle = np.repeat(circ, 6)
    e_arc = W.block([
        f"EDGE_CURVE('',#{vp_ids[a]},#{vp_ids[b]},#{cc},.T.)"
        for a, b, cc in zip(v0[:na], v1[:na], arc_circle, strict=True)
    ])
    if not topo.n_segments:
        return e_arc
    seg_dirs = W.block([
        f"DIRECTION('',({d[0]},{d[1]},0.))" for d in (real(topo.directions[k]) for k in range(3))
    ])
    seg_vec = W.block([f"VECTOR('',#{i},1.)" for i in seg_dirs])
    lines = W.block([
        f"LINE('',#{p_ids[a]},#{seg_vec[k]})" for a, k in zip(v0[na:], topo.seg_k, strict=True)
    ])
    e_seg = W.block([
        f"EDGE_CURVE('',#{vp_ids[a]},#{vp_ids[b]},#{ln},.T.)"
        for a, b, ln in zip(v0[na:], v1[na:], lines, strict=True)
    ])
    return np.concatenate([e_arc, e_seg])


def _faces_from_loops(W: Part21Writer, edge_ids: np.ndarray, edges: np.ndarray, fwd: np.ndarray,
                      per: int, surf, same_sense: str) -> np.ndarray:
    """ADVANCED_FACEs of loops of ``per`` edges each (edge numbers and senses, row-wise)."""
    oe = W.block([
        f"ORIENTED_EDGE('',*,*,#{edge_ids[e]},{'.T.' if f else '.F.'})"
        for e, f in zip(np.ravel(edges), np.ravel(fwd), strict=True)
    ])
    loops = W.block([f"EDGE_LOOP('',{refs(g)})" for g in oe.reshape(-1, per)])
    bounds = W.block([f"FACE_OUTER_BOUND('',#{lp},.T.)" for lp in loops])
    surfs = np.broadcast_to(np.asarray(surf), (len(bounds),))
    return W.block([f"ADVANCED_FACE('',(#{b}),#{s},{same_sense})"
                    for b, s in zip(bounds, surfs, strict=True)])


def _lattice_faces(W: Part21Writer, design: Design, topo: Topology, polarity: Polarity, ax: _Axes,
                   top_plane: int) -> tuple[np.ndarray, np.ndarray]:
    """Rim vertices, caps and land triangles; returns (edge ids, faces)."""
    t = design.base_thickness_mm
    p_ids = W.points(_column(topo.vertex_xy, t))
    vp_ids = W.vertices(p_ids)
    sph, circ = _cap_surfaces(W, design, topo, polarity, ax)
    edge_ids = _lattice_edges(W, topo, p_ids, vp_ids, circ)
    # the cap faces: the six arcs, counter-clockwise seen from above
    na = topo.n_arcs
    cap_faces = _faces_from_loops(W, edge_ids, np.arange(na), np.ones(na, bool), 6, sph,
                                  ".T." if polarity == Polarity.MASTER else ".F.")
    te, tf = topo.triangle_loops
    if len(te):
        tri_faces = _faces_from_loops(W, edge_ids, te, tf, te.shape[1], top_plane, ".T.")
    else:
        tri_faces = np.zeros(0, np.int64)
    return edge_ids, np.concatenate([cap_faces, tri_faces])


# -- the plate ------------------------------------------------------------------------------
def _prism(W: Part21Writer, pieces, z0: float, z1: float, ax: _Axes
           ) -> tuple[list[int], list[int], list[int]]:
    """The walls of an outline (counter-clockwise pieces) extruded from ``z0`` to ``z1``:
    facing out of the outline when ``z1 > z0`` (a plate, a boss), into it otherwise (a
    recess, a hole); returns (edges at z0, edges at z1, wall faces)."""
    m = len(pieces)
    starts = np.array([p.start for p in pieces], float)
    p0, p1 = W.points(_column(starts, z0)), W.points(_column(starts, z1))
    v0, v1 = W.vertices(p0), W.vertices(p1)
    e0 = _feature_outline_edges(W, pieces, z0, p0, v0, ax)
    e1 = _feature_outline_edges(W, pieces, z1, p1, v1, ax)
    vvec = W.add(f"VECTOR('',#{ax.z if z1 > z0 else ax.mz},1.)")
    ve = []
    for j in range(m):
        ln = W.add(f"LINE('',#{p0[j]},#{vvec})")
        ve.append(W.add(f"EDGE_CURVE('',#{v0[j]},#{v1[j]},#{ln},.T.)"))
    same = ".T." if z1 > z0 else ".F."
    faces = []
    for j, pc in enumerate(pieces):
        surf = _feature_wall_surface(W, pc, p0[j], z0, ax)
        lp = W.loop([(e0[j], True), (ve[(j + 1) % m], True), (e1[j], False), (ve[j], False)])
        faces.append(W.face(lp, surf, same))
    return e0, e1, faces


def plate_faces(W: Part21Writer, design: Design, topo: Topology, edge_ids: np.ndarray,
                 feats: list[Feature], polarity: Polarity, ax: _Axes, top_plane: int,
                 outline: Outline) -> list[int]:
    """The border faces (the plate face and any islands in lattice holes, with the features),
    the bottom and the outline's walls (a plane per line, a cylinder per arc); returns the
    faces in shell order: border faces, bottom, walls, then the features' own faces."""
    t = design.base_thickness_mm
    e_bot, e_top, walls = _prism(W, outline.pieces, 0.0, t, ax)
    loop_ids = [W.loop([(int(edge_ids[e]), f) for e, f in lp]) for lp in topo.border_loops]
    bottom_holes, feat_faces, feat_loops = [], [], []
    for ft in feats:
        b_loop, h_loop, ff = _feature_entities(W, ft, t, polarity, ax)
        feat_loops.append(b_loop)
        if h_loop is not None:
            bottom_holes.append(W.add(f"FACE_BOUND('',#{h_loop},.T.)"))
        feat_faces += ff
    border = []
    for outer, holes, members in topo.border_regions([f.pieces[0].start for f in feats]):
        if outer is None:
            lp = W.loop([(e, True) for e in e_top])
        else:
            lp = loop_ids[outer]
        bounds = [W.add(f"FACE_OUTER_BOUND('',#{lp},.T.)")]
        bounds += [W.add(f"FACE_BOUND('',#{loop_ids[j]},.T.)") for j in holes]
        bounds += [W.add(f"FACE_BOUND('',#{feat_loops[m]},.T.)") for m in members]
        border.append(W.add(f"ADVANCED_FACE('',{refs(bounds)},#{top_plane},.T.)"))
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    bottom_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.mz},#{ax.x})")
    bottom_pl = W.add(f"PLANE('',#{bottom_ax})")
    bl = W.loop([(e, False) for e in reversed(e_bot)])
    bottom_b = W.add(f"FACE_OUTER_BOUND('',#{bl},.T.)")
    bottom = W.add(f"ADVANCED_FACE('',{refs([bottom_b, *bottom_holes])},#{bottom_pl},.T.)")
    return [*border, bottom, *walls, *feat_faces]


# -- product structure and file ---------------------------------------------------------------
def file_frame(design: Design, polarity: Polarity) -> str:
    """The frame of a polarity's CAD file in words (ASCII, for file headers): the master's
    files are mirrored (x = W - x_part), because a cast mirrors; the substrate's are in part
    coordinates."""
    if Polarity.parse(polarity) is Polarity.MASTER:
        return (f"master file frame: MIRRORED, x = {design.size_mm[0]:.6g} - x_part (a cast "  # type: ignore[index]
                "mirrors: the substrate cast on it, turned face up, is in part coordinates), "
                "y = y_part, mm")
    return ("part coordinates: the substrate as used, face up, origin at the "
            "lower-left corner of the plate, x right, y up, mm")


def _product(W: Part21Writer, name: str, solid: int, ax: _Axes, description: str = "") -> None:
    """Placement, units, representation context and the AP214 product structure."""
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    ax0 = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{ax.z},#{ax.x})")
    u_len = W.add("( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )")
    u_ang = W.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
    u_sr = W.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
    unc = W.add(f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#{u_len},"
                "'distance_accuracy_value','confusion accuracy')")
    ctx = W.add("( GEOMETRIC_REPRESENTATION_CONTEXT(3) "
                f"GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc})) "
                f"GLOBAL_UNIT_ASSIGNED_CONTEXT((#{u_len},#{u_ang},#{u_sr})) "
                "REPRESENTATION_CONTEXT('Context #1','3D Context with UNIT and UNCERTAINTY') )")
    rep = W.add(f"ADVANCED_BREP_SHAPE_REPRESENTATION('{name}',(#{ax0},#{solid}),#{ctx})")
    app = W.add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')")
    W.add("APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',"
          f"2000,#{app})")
    pc = W.add(f"PRODUCT_CONTEXT('',#{app},'mechanical')")
    prod = W.add(f"PRODUCT('{name}','{name}','{description}',(#{pc}))")
    pdf = W.add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
    pdc = W.add(f"PRODUCT_DEFINITION_CONTEXT('part definition',#{app},'design')")
    pd = W.add(f"PRODUCT_DEFINITION('design','',#{pdf},#{pdc})")
    pds = W.add(f"PRODUCT_DEFINITION_SHAPE('','',#{pd})")
    W.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})")
    W.add(f"PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{prod}))")


def _header(design: Design, polarity: Polarity, n: int) -> str:
    cap = design.cap
    desc = (f"{polarity} of {design.name}: {n} spherical caps d={design.dimple_diameter_mm:g} mm "
            f"R={cap.radius_mm:.6f} mm sag={cap.sag_mm * 1e3:.3f} um pitch={design.pitch_mm:g} mm")
    return (
        "ISO-10303-21;\nHEADER;\n"
        f"FILE_DESCRIPTION(('{desc}','{file_frame(design, polarity)}'),'2;1');\n"
        f"FILE_NAME('{design.name}_{polarity}.step','{STAMP}',('substrate'),(''),"
        f"'substrate {__version__}','substrate {__version__}','');\n"
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n"
    )


def step_text_blocks(design: Design, polarity: Polarity, features: list[Feature] | None = None):
    """Yield the text of the STEP file in pieces (header, data blocks, trailer)."""
    polarity = Polarity.parse(polarity)
    mirror = polarity.mirrored  # a cast mirrors: see substrate.model.surface.to_part_frame
    topo = topology(design, mirror=mirror)
    feats = features_for(design) if features is None else features
    outline = design.plate_outline
    if mirror:
        feats = [mirrored(f, design.size_mm[0]) for f in feats]
        outline = outline.mirrored_x(design.size_mm[0])
    W = Part21Writer()
    ax, top_plane = axes_and_top_plane(W, design.base_thickness_mm)
    edge_ids, lattice_faces = _lattice_faces(W, design, topo, polarity, ax, top_plane)
    plate_ids = plate_faces(W, design, topo, edge_ids, feats, polarity, ax, top_plane,
                            outline)
    all_faces = np.concatenate([lattice_faces, plate_ids]).astype(np.int64)
    shell = W.add(f"CLOSED_SHELL('',{refs(all_faces)})")
    name = f"{design.name}_{polarity}"
    solid = W.add(f"MANIFOLD_SOLID_BREP('{name}',#{shell})")
    _product(W, name, solid, ax, file_frame(design, polarity))
    yield _header(design, polarity, topo.n_dimples)
    for j in range(0, len(W.lines), _BLOCK_LINES):
        yield "\n".join(W.lines[j : j + _BLOCK_LINES]) + "\n"
    yield "ENDSEC;\nEND-ISO-10303-21;\n"


def write_step(design: Design, path: str | Path, *, polarity: Polarity | None = None,
               features: list[Feature] | None = None) -> tuple[Path, dict]:
    """Write the STEP of ``design`` (one closed solid, mm) atomically; returns the path and
    facts for the manifest.

    ``features`` (fiducial marks, pin holes, in part coordinates) default to the design's
    own. The master is written in its own frame, mirrored (x -> W - x): a cast mirrors, so
    the substrate cast from it, turned face up, is in part coordinates.
    """
    pol = Polarity.parse(polarity or design.polarity)
    path = Path(path)
    with atomic_open(path) as fh:
        for chunk in step_text_blocks(design, pol, features=features):
            fh.write(chunk.encode("ascii"))
    log.info("wrote %s", path)
    return path, {}


#: STEP text per cap (six rim arcs, its sphere, its share of the land faces), measured
STEP_BYTES_PER_CAP = 3000

FORMAT = CadFormat(
    "step", write_step,
    describe=lambda pol, o: f"{pol}: one closed solid, exact spherical faces (AP214, mm)",
    progress=lambda d, pol, o: f"STEP {pol}: {d.dimple_count} caps",
    estimate_bytes=lambda d, o: d.estimated_dimples * STEP_BYTES_PER_CAP, max_bytes=4e9)
