"""STEP (ISO 10303-21, AP214 AUTOMOTIVE_DESIGN) of the master or the substrate, written directly.

Why not OCC's STEP writer: it costs 0.8 to 1.2 ms per cap on this machine (see
``shared/CAD-NOTES.md``), a minute for an A4 sheet, and it has to be fed a B-rep that OCC
must first assemble. The part is a plate plus N identical caps whose topology is known
exactly (:mod:`substrate.export.topology`), so the entities are written from the lattice
with numpy and string formatting: one MANIFOLD_SOLID_BREP whose CLOSED_SHELL holds one
SPHERICAL_SURFACE face per cap, the planar land and border faces and the plate's sides and
bottom; every edge is shared by exactly two faces. The output is checked by reading it
back with OCC (STEPControl_Reader, BRepCheck_Analyzer, volume) in ``tests/test_cad.py``.

The file is deterministic: a fixed time stamp, entity numbers in a fixed order.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..io import atomic_open
from ..model.design import Design
from ..model.polarity import Polarity
from ..version import __version__
from .features import features_for, mirrored
from .topology import Topology, topology

log = logging.getLogger(__name__)

__all__ = ["write_step", "step_text_blocks"]

_STAMP = "2000-01-01T00:00:00"  # fixed: the same design must give the same bytes


def _f(values) -> list[str]:
    """STEP REALs: fixed point, always with a decimal point (``1.`` , ``-0.25``)."""
    return [("%.10f" % v).rstrip("0") for v in np.asarray(values, float).ravel()]


def _pts(xyz: np.ndarray) -> list[str]:
    s = _f(xyz)
    return [f"({s[3 * i]},{s[3 * i + 1]},{s[3 * i + 2]})" for i in range(len(xyz))]


def _refs(ids) -> str:
    ids = list(ids)
    out = []
    for j in range(0, len(ids), 12):  # keep lines short for picky readers
        out.append(",".join(f"#{int(i)}" for i in ids[j : j + 12]))
    return "(" + ",\n  ".join(out) + ")"


class _Writer:
    """Numbers entities in the order they are added."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.next = 1

    def add(self, body: str) -> int:
        i = self.next
        self.lines.append(f"#{i}={body};")
        self.next += 1
        return i

    def loop(self, items) -> int:
        """An EDGE_LOOP of (edge id, forward) pairs, with its ORIENTED_EDGEs."""
        ids = [self.add(f"ORIENTED_EDGE('',*,*,#{e},{'.T.' if fw else '.F.'})") for e, fw in items]
        return self.add(f"EDGE_LOOP('',{_refs(ids)})")

    def block(self, bodies: list[str]) -> np.ndarray:
        """Add many entities; returns their ids."""
        i0 = self.next
        self.lines.extend(f"#{i0 + j}={b};" for j, b in enumerate(bodies))
        self.next += len(bodies)
        return np.arange(i0, self.next)


def _feature_entities(W: _Writer, f, t: float, polarity: str, dirs: dict) -> tuple[int, int | None, list[int]]:
    """Entities of one extrusion feature; returns (border loop, bottom loop or None, faces)."""
    from .features import Line

    z0, z1 = t, f.z1(t, polarity)
    pieces = f.pieces
    m = len(pieces)
    starts = np.array([p.start for p in pieces], float)
    p0 = W.block([f"CARTESIAN_POINT('',{q})" for q in _pts(np.column_stack([starts, np.full(m, z0)]))])
    p1 = W.block([f"CARTESIAN_POINT('',{q})" for q in _pts(np.column_stack([starts, np.full(m, z1)]))])
    v0 = W.block([f"VERTEX_POINT('',#{i})" for i in p0])
    v1 = W.block([f"VERTEX_POINT('',#{i})" for i in p1])
    dz, dx = dirs["z"], dirs["x"]

    def piece_edges(z: float, pp, vv) -> list[int]:
        out = []
        for j, pc in enumerate(pieces):
            jn = (j + 1) % m
            if isinstance(pc, Line):
                d = np.subtract(pc.p1, pc.p0)
                d = d / np.hypot(*d)
                a, b = _f(d)
                di = W.add(f"DIRECTION('',({a},{b},0.))")
                vec = W.add(f"VECTOR('',#{di},1.)")
                ln = W.add(f"LINE('',#{pp[j]},#{vec})")
            else:
                c = W.add(f"CARTESIAN_POINT('',{_pts(np.array([[pc.c[0], pc.c[1], z]]))[0]})")
                ax = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{dz},#{dx})")
                ln = W.add(f"CIRCLE('',#{ax},{_f([pc.r])[0]})")
            out.append(W.add(f"EDGE_CURVE('',#{vv[j]},#{vv[jn]},#{ln},.T.)"))
        return out

    e0 = piece_edges(z0, p0, v0)
    e1 = piece_edges(z1, p1, v1)
    vvec = W.add(f"VECTOR('',#{dz if z1 > z0 else dirs['-z']},1.)")
    ve = []
    for j in range(m):
        ln = W.add(f"LINE('',#{p0[j]},#{vvec})")
        ve.append(W.add(f"EDGE_CURVE('',#{v0[j]},#{v1[j]},#{ln},.T.)"))
    same = ".T." if z1 > z0 else ".F."  # a boss faces out of its outline, a recess or hole in

    loop = W.loop
    faces = []
    for j, pc in enumerate(pieces):
        if isinstance(pc, Line):
            d = np.subtract(pc.p1, pc.p0)
            d = d / np.hypot(*d)
            nx, ny = _f([d[1], -d[0]])
            ddx, ddy = _f(d)
            n_id = W.add(f"DIRECTION('',({nx},{ny},0.))")
            r_id = W.add(f"DIRECTION('',({ddx},{ddy},0.))")
            ax = W.add(f"AXIS2_PLACEMENT_3D('',#{p0[j]},#{n_id},#{r_id})")
            surf = W.add(f"PLANE('',#{ax})")
        else:
            am = 0.5 * (pc.a0 + pc.a1) + np.pi  # seam opposite the arc
            rx, ry = _f([np.cos(am), np.sin(am)])
            r_id = W.add(f"DIRECTION('',({rx},{ry},0.))")
            c = W.add(f"CARTESIAN_POINT('',{_pts(np.array([[pc.c[0], pc.c[1], z0]]))[0]})")
            ax = W.add(f"AXIS2_PLACEMENT_3D('',#{c},#{dz},#{r_id})")
            surf = W.add(f"CYLINDRICAL_SURFACE('',#{ax},{_f([pc.r])[0]})")
        lp = loop([(e0[j], True), (ve[(j + 1) % m], True), (e1[j], False), (ve[j], False)])
        fb = W.add(f"FACE_OUTER_BOUND('',#{lp},.T.)")
        faces.append(W.add(f"ADVANCED_FACE('',(#{fb}),#{surf},{same})"))
    border_loop = loop([(e0[j], False) for j in reversed(range(m))])
    if f.kind == "hole":
        return border_loop, loop([(e1[j], True) for j in range(m)]), faces
    o = W.add(f"CARTESIAN_POINT('',(0.,0.,{_f([z1])[0]}))")
    ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{dz},#{dx})")
    pl = W.add(f"PLANE('',#{ax})")
    lp = loop([(e1[j], True) for j in range(m)])
    fb = W.add(f"FACE_OUTER_BOUND('',#{lp},.T.)")
    faces.append(W.add(f"ADVANCED_FACE('',(#{fb}),#{pl},.T.)"))
    return border_loop, None, faces


def step_text_blocks(design: Design, polarity: str, topo: Topology | None = None,
                     features: list | None = None):
    """Yield the text of the STEP file in pieces (header, data blocks, trailer)."""
    polarity = Polarity.parse(polarity).value
    mirror = polarity == "master"  # a cast mirrors: see substrate.surface.to_part_frame
    topo = topo or topology(design, mirror=mirror)
    cap = design.cap
    w_mm, h_mm = design.size_mm
    t = design.base_thickness_mm
    n = topo.n_dimples
    sign = 1.0 if polarity == "master" else -1.0
    W = _Writer()

    # -- shared directions and the top plane --------------------------------------------
    dz = W.add("DIRECTION('',(0.,0.,1.))")
    dx = W.add("DIRECTION('',(1.,0.,0.))")
    dmz = W.add("DIRECTION('',(0.,0.,-1.))")
    o_top = W.add(f"CARTESIAN_POINT('',(0.,0.,{_f([t])[0]}))")
    top_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{o_top},#{dz},#{dx})")
    top_plane = W.add(f"PLANE('',#{top_ax})")

    # -- rim vertices -------------------------------------------------------------------
    vxyz = np.column_stack([topo.vertex_xy, np.full(len(topo.vertex_xy), t)])
    p_ids = W.block([f"CARTESIAN_POINT('',{p})" for p in _pts(vxyz)])
    vp_ids = W.block([f"VERTEX_POINT('',#{i})" for i in p_ids])

    # -- per dimple: sphere and rim circle -----------------------------------------------
    c = topo.centers
    zc = t + sign * (cap.sag_mm - cap.radius_mm)  # sphere centre below (master) / above
    sph_c = W.block([f"CARTESIAN_POINT('',{p})" for p in _pts(np.column_stack([c, np.full(n, zc)]))])
    rim_c = W.block([f"CARTESIAN_POINT('',{p})" for p in _pts(np.column_stack([c, np.full(n, t)]))])
    # sphere axis horizontal, seam meridian pointing away from the cap: the cap face then
    # holds no pole and no seam, a plain patch of the (u, v) domain around the equator
    seam = dmz if polarity == "master" else dz
    sph_ax = W.block([f"AXIS2_PLACEMENT_3D('',#{i},#{dx},#{seam})" for i in sph_c])
    rim_ax = W.block([f"AXIS2_PLACEMENT_3D('',#{i},#{dz},#{dx})" for i in rim_c])
    R = _f([cap.radius_mm])[0]
    r = _f([cap.rim_radius_mm])[0]
    sph = W.block([f"SPHERICAL_SURFACE('',#{i},{R})" for i in sph_ax])
    circ = W.block([f"CIRCLE('',#{i},{r})" for i in rim_ax])

    # -- edges: arcs, then straight segments between rims ---------------------------------
    v0, v1 = topo.edge_vertices()
    na = topo.n_arcs
    arc_circle = np.repeat(circ, 6)
    e_arc = W.block([
        f"EDGE_CURVE('',#{vp_ids[a]},#{vp_ids[b]},#{cc},.T.)"
        for a, b, cc in zip(v0[:na], v1[:na], arc_circle)
    ])
    if topo.n_segments:
        seg_dirs = W.block([
            f"DIRECTION('',({d[0]},{d[1]},0.))" for d in (_f(topo.directions[k]) for k in range(3))
        ])
        seg_vec = W.block([f"VECTOR('',#{i},1.)" for i in seg_dirs])
        lines = W.block([
            f"LINE('',#{p_ids[a]},#{seg_vec[k]})" for a, k in zip(v0[na:], topo.seg_k)
        ])
        e_seg = W.block([
            f"EDGE_CURVE('',#{vp_ids[a]},#{vp_ids[b]},#{ln},.T.)"
            for a, b, ln in zip(v0[na:], v1[na:], lines)
        ])
        edge_ids = np.concatenate([e_arc, e_seg])
    else:
        edge_ids = e_arc

    def oe(edges: np.ndarray, fwd: np.ndarray) -> np.ndarray:
        return W.block([
            f"ORIENTED_EDGE('',*,*,#{edge_ids[e]},{'.T.' if f else '.F.'})"
            for e, f in zip(np.ravel(edges), np.ravel(fwd))
        ])

    def faces_from_loops(oe_ids: np.ndarray, per: int, surf, same_sense: str) -> np.ndarray:
        groups = oe_ids.reshape(-1, per)
        loops = W.block([f"EDGE_LOOP('',{_refs(g)})" for g in groups])
        bounds = W.block([f"FACE_OUTER_BOUND('',#{lp},.T.)" for lp in loops])
        surfs = np.broadcast_to(np.asarray(surf), (len(bounds),))
        return W.block([f"ADVANCED_FACE('',(#{b}),#{s},{same_sense})" for b, s in zip(bounds, surfs)])

    # -- cap faces: the six arcs, counter-clockwise seen from above -----------------------
    cap_oe = oe(np.arange(na), np.ones(na, bool))
    cap_faces = faces_from_loops(cap_oe, 6, sph, ".T." if polarity == "master" else ".F.")

    # -- land triangles ------------------------------------------------------------------
    te, tf = topo.triangle_loops
    if len(te):
        tri_faces = faces_from_loops(oe(te, tf), te.shape[1], top_plane, ".T.")
    else:
        tri_faces = np.zeros(0, np.int64)

    # -- plate: corners, edges, border face, sides, bottom --------------------------------
    corners = np.array([(0, 0), (w_mm, 0), (w_mm, h_mm), (0, h_mm)], float)
    cb = W.block([f"CARTESIAN_POINT('',{p})" for p in _pts(np.column_stack([corners, np.zeros(4)]))])
    ct = W.block([f"CARTESIAN_POINT('',{p})" for p in _pts(np.column_stack([corners, np.full(4, t)]))])
    vb = W.block([f"VERTEX_POINT('',#{i})" for i in cb])
    vt = W.block([f"VERTEX_POINT('',#{i})" for i in ct])
    side_dir = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    sd = W.block([f"DIRECTION('',({a},{b},0.))" for a, b in (_f(v) for v in side_dir)])
    vec_h = W.block([f"VECTOR('',#{i},1.)" for i in sd])
    vec_z = W.add(f"VECTOR('',#{dz},1.)")

    def line_edge(p_start: int, v_start: int, v_end: int, vec: int) -> int:
        ln = W.add(f"LINE('',#{p_start},#{vec})")
        return W.add(f"EDGE_CURVE('',#{v_start},#{v_end},#{ln},.T.)")

    te_ = [line_edge(ct[j], vt[j], vt[(j + 1) % 4], vec_h[j]) for j in range(4)]
    be_ = [line_edge(cb[j], vb[j], vb[(j + 1) % 4], vec_h[j]) for j in range(4)]
    ve_ = [line_edge(cb[j], vb[j], vt[j], vec_z) for j in range(4)]

    loop = W.loop
    outer = loop([(te_[j], True) for j in range(4)])
    bounds = [W.add(f"FACE_OUTER_BOUND('',#{outer},.T.)")]
    for lp in topo.border_loops:
        li = loop([(int(edge_ids[e]), f) for e, f in lp])
        bounds.append(W.add(f"FACE_BOUND('',#{li},.T.)"))
    feats = features_for(design) if features is None else features
    if mirror:
        feats = [mirrored(f, w_mm) for f in feats]
    dirs = {"z": dz, "x": dx, "-z": dmz}
    bottom_holes, feat_faces = [], []
    for ft in feats:
        b_loop, h_loop, ff = _feature_entities(W, ft, t, polarity, dirs)
        bounds.append(W.add(f"FACE_BOUND('',#{b_loop},.T.)"))
        if h_loop is not None:
            bottom_holes.append(W.add(f"FACE_BOUND('',#{h_loop},.T.)"))
        feat_faces += ff
    border = W.add(f"ADVANCED_FACE('',{_refs(bounds)},#{top_plane},.T.)")
    bottom_ax = W.add(f"AXIS2_PLACEMENT_3D('',#{cb[0]},#{dmz},#{dx})")
    bottom_pl = W.add(f"PLANE('',#{bottom_ax})")
    bl = loop([(be_[j], False) for j in (3, 2, 1, 0)])
    bottom_b = W.add(f"FACE_OUTER_BOUND('',#{bl},.T.)")
    bottom = W.add(f"ADVANCED_FACE('',{_refs([bottom_b, *bottom_holes])},#{bottom_pl},.T.)")
    outward = [3, 0, 1, 2]  # side j runs along +dir j; its outward normal is dir j - 90 deg
    sides = []
    for j in range(4):
        ax = W.add(f"AXIS2_PLACEMENT_3D('',#{cb[j]},#{sd[outward[j]]},#{sd[j]})")
        pl = W.add(f"PLANE('',#{ax})")
        lp = loop([(be_[j], True), (ve_[(j + 1) % 4], True), (te_[j], False), (ve_[j], False)])
        fb = W.add(f"FACE_OUTER_BOUND('',#{lp},.T.)")
        sides.append(W.add(f"ADVANCED_FACE('',(#{fb}),#{pl},.T.)"))

    all_faces = np.concatenate([cap_faces, tri_faces, [border, bottom], sides, feat_faces]).astype(np.int64)
    shell = W.add(f"CLOSED_SHELL('',{_refs(all_faces)})")
    solid = W.add(f"MANIFOLD_SOLID_BREP('{design.name}_{polarity}',#{shell})")

    # -- product structure, units ----------------------------------------------------------
    o = W.add("CARTESIAN_POINT('',(0.,0.,0.))")
    ax0 = W.add(f"AXIS2_PLACEMENT_3D('',#{o},#{dz},#{dx})")
    u_len = W.add("( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )")
    u_ang = W.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
    u_sr = W.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
    unc = W.add(f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#{u_len},"
                "'distance_accuracy_value','confusion accuracy')")
    ctx = W.add(f"( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc})) "
                f"GLOBAL_UNIT_ASSIGNED_CONTEXT((#{u_len},#{u_ang},#{u_sr})) "
                "REPRESENTATION_CONTEXT('Context #1','3D Context with UNIT and UNCERTAINTY') )")
    rep = W.add(f"ADVANCED_BREP_SHAPE_REPRESENTATION('{design.name}_{polarity}',(#{ax0},#{solid}),#{ctx})")
    app = W.add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')")
    W.add(f"APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{app})")
    pc = W.add(f"PRODUCT_CONTEXT('',#{app},'mechanical')")
    prod = W.add(f"PRODUCT('{design.name}_{polarity}','{design.name}_{polarity}','',(#{pc}))")
    pdf = W.add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
    pdc = W.add(f"PRODUCT_DEFINITION_CONTEXT('part definition',#{app},'design')")
    pd = W.add(f"PRODUCT_DEFINITION('design','',#{pdf},#{pdc})")
    pds = W.add(f"PRODUCT_DEFINITION_SHAPE('','',#{pd})")
    W.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})")
    W.add(f"PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{prod}))")

    desc = (f"{polarity} of {design.name}: {n} spherical caps d={design.dimple_diameter_mm:g} mm "
            f"R={cap.radius_mm:.6f} mm sag={cap.sag_mm * 1e3:.3f} um pitch={design.pitch_mm:g} mm")
    yield (
        "ISO-10303-21;\nHEADER;\n"
        f"FILE_DESCRIPTION(('{desc}'),'2;1');\n"
        f"FILE_NAME('{design.name}_{polarity}.step','{_STAMP}',('substrate'),(''),"
        f"'substrate {__version__}','substrate {__version__}','');\n"
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n"
    )
    step = 200_000
    for j in range(0, len(W.lines), step):
        yield "\n".join(W.lines[j : j + step]) + "\n"
    yield "ENDSEC;\nEND-ISO-10303-21;\n"


def write_step(design: Design, path: str | Path, *, polarity: str | None = None,
               features: list | None = None) -> tuple[Path, dict]:
    """Write the STEP of ``design`` (one closed solid, mm) atomically; returns the path and
    facts for the manifest.

    ``features`` (fiducial marks, pin holes, in part coordinates) default to the design's
    own. The master is written in its own frame, mirrored (x -> W - x): a cast mirrors, so
    the substrate cast from it, turned face up, is in part coordinates.
    """
    pol = Polarity.parse(polarity or design.polarity).value
    path = Path(path)
    with atomic_open(path) as fh:
        for chunk in step_text_blocks(design, pol, features=features):
            fh.write(chunk.encode("ascii"))
    log.info("wrote %s", path)
    return path, {}
