"""Binary STL of the master or the substrate, with a guaranteed chordal tolerance.

The mesh follows the same face layout as the STEP (:mod:`substrate.export.topology`): one
triangulated cap template, instanced at every lattice centre by translation, two land
templates (up and down triangles), one border face triangulated with its holes, the plate's
sides and bottom. Rim vertices are computed once per dimple with the same float32
operations everywhere they are used, so caps and land faces share them bit for bit and the
mesh is watertight without any merging tolerance; with touching rims the tangent point is
the midpoint of the two centres, the same number for both caps.

The tolerance is a guarantee, not a setting passed on to a mesher: every cap triangle has
its vertices on the sphere, so the sphere lies within ``R - sqrt(R^2 - rho^2)`` of the
triangle, ``rho`` being the triangle's circumradius; the rim polygon's sagitta bounds the
gap at the rim. :func:`cap_template` refines until both bounds, plus the float32 rounding
of the largest coordinate, stay below the tolerance; :func:`write_stl` reports the bound.
"""

from __future__ import annotations

import logging
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import DesignError, OptionError
from ..io import atomic_open
from ..model.design import Design
from ..model.polarity import Polarity
from .features import Feature, features_for, mirrored
from .formats import CadFormat
from .stl_vertices import PLACED, PLACEMENTS, Placement, centre_vertices, deviation_stats
from .topology import topology

log = logging.getLogger(__name__)

__all__ = ["FORMAT", "CapTemplate", "cap_template", "estimate_bytes", "stl_header",
           "stl_records", "write_stl"]

RECORD = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
_CHUNK_TRIANGLES = 1 << 16  # records per write


@dataclass(frozen=True, eq=False)
class CapTemplate:
    """Triangulated cap around (0, 0), apex up, rim at z = 0; rim vertices first."""

    vertices: np.ndarray  # (V, 3) float64; vertices[:n_rim] are the rim, counter-clockwise
    faces: np.ndarray  # (F, 3) int, counter-clockwise seen from +z
    n_rim: int  # multiple of 6; rim vertex k * n_rim / 6 points to lattice neighbour k
    deviation_mm: float  # bound on the distance of the true cap from the mesh
    placement: Placement = "inscribed"  # see substrate.export.stl_vertices
    mean_deviation_mm: float = 0.0  # area-weighted signed deviation (+ outside the sphere)
    rms_deviation_mm: float = 0.0

    @property
    def per_arc(self) -> int:
        return self.n_rim // 6


def _circumradius(p: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    b = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    c = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    return a * b * c / np.maximum(2 * area2, 1e-300)


def _zip_rings(i0: int, n0: int, a0: float, i1: int, n1: int, a1: float
               ) -> list[tuple[int, int, int]]:
    """Triangles between an inner ring (n0 vertices) and an outer ring, counter-clockwise."""
    tris = []
    t0 = a0 + 2 * np.pi * np.arange(n0 + 1) / n0
    t1 = a1 + 2 * np.pi * np.arange(n1 + 1) / n1
    i = j = 0
    while i < n0 or j < n1:
        # advance on the ring whose next vertex comes first in angle
        if j < n1 and (i >= n0 or t1[j + 1] <= t0[i + 1]):
            tris.append((i0 + i % n0, i1 + j % n1, i1 + (j + 1) % n1))
            j += 1
        else:
            tris.append((i0 + i % n0, i1 + j % n1, i0 + (i + 1) % n0))
            i += 1
    return tris


def _placed(verts: np.ndarray, faces: np.ndarray, nr: int, R: float, a: float,
            dev_rim: float, tol_mm: float, placement: str) -> CapTemplate | None:
    """The template with its vertices placed, or None when its bound exceeds ``tol_mm``."""
    verts = verts.copy()
    verts[:, 2] -= R * math.cos(a)  # rim plane at z = 0
    verts[:nr, 2] = 0.0
    centre = np.array([0.0, 0.0, -R * math.cos(a)])
    if placement == "centred":
        verts, _ = centre_vertices(verts, faces, nr, R, centre)
    st = deviation_stats(verts, faces, R, centre)
    dev = max(st["max_outward_mm"], st["max_inward_mm"], dev_rim)
    if dev > tol_mm:
        return None
    return CapTemplate(vertices=verts, faces=faces, n_rim=nr, deviation_mm=dev,
                       placement=placement, mean_deviation_mm=st["mean_mm"],
                       rms_deviation_mm=st["rms_mm"])


@lru_cache(maxsize=16)
def cap_template(radius_mm: float, half_angle_rad: float, tol_mm: float,
                 angle0_rad: float = 0.0, placement: Placement = "inscribed") -> CapTemplate:
    """The coarsest ring triangulation of the cap whose deviation bound is <= ``tol_mm``,
    its vertices on the sphere (``inscribed``) or centring the error on it (``centred``)."""
    if placement not in PLACEMENTS:
        raise OptionError(f"stl-vertices={placement!r} must be one of {', '.join(PLACEMENTS)}")
    R, a = radius_mm, half_angle_rad
    r = R * math.sin(a)
    if tol_mm <= 0:
        raise OptionError(f"STL tolerance {tol_mm} mm must be > 0")
    # rim polygon sagitta <= tol (the gap between rim chord and rim circle)
    n_rim = 6 * max(1, math.ceil(math.pi / math.acos(max(-1.0, 1 - tol_mm / r)) / 6))
    s = math.sqrt(max(2 * R * tol_mm - tol_mm**2, 1e-30)) * 1.6  # start: edge ~ 1.6 rho_max
    for _ in range(200):
        L = max(1, math.ceil(a * R / s))
        psi = a * np.arange(1, L + 1) / L
        counts = [max(6, math.ceil(2 * math.pi * R * math.sin(p) / s)) for p in psi[:-1]]
        counts.append(max(n_rim, 6 * math.ceil(2 * math.pi * r / s / 6)))
        nr = counts[-1]
        # vertices: rim first (so that rim index j is vertex j), then inner rings, apex last
        rings = []
        offs = [0.5 * (li % 2) * 2 * np.pi / c for li, c in enumerate(counts)]
        offs[-1] = 0.0
        for p, c, o in zip(psi, counts, offs, strict=True):
            t = angle0_rad + o + 2 * np.pi * np.arange(c) / c
            rings.append(np.column_stack([R * math.sin(p) * np.cos(t), R * math.sin(p) * np.sin(t),
                                          np.full(c, R * math.cos(p))]))
        order = [L - 1] + list(range(L - 1))
        start = {}
        pos = 0
        for li in order:
            start[li] = pos
            pos += counts[li]
        apex = pos
        verts = np.concatenate([rings[li] for li in order] + [np.array([[0.0, 0.0, R]])])
        tris = [(apex, start[0] + j, start[0] + (j + 1) % counts[0]) for j in range(counts[0])]
        for li in range(L - 1):
            tris += _zip_rings(start[li], counts[li], angle0_rad + offs[li],
                               start[li + 1], counts[li + 1], angle0_rad + offs[li + 1])
        faces = np.array(tris, dtype=np.int64)
        rho = _circumradius(verts[faces]).max()
        dev_cap = R - math.sqrt(max(R * R - rho * rho, 0.0))
        dev_rim = r * (1 - math.cos(math.pi / nr))
        if max(dev_cap, dev_rim) <= tol_mm:
            tpl = _placed(verts, faces, nr, R, a, dev_rim, tol_mm, placement)
            if tpl is not None:
                return tpl
        s *= 0.95
    raise DesignError(f"cannot mesh the cap within {tol_mm * 1e3:g} um")  # pragma: no cover


def _triangulate(polys: list[np.ndarray]) -> np.ndarray:
    """Triangles (indices into the concatenated loops) of an outer loop and its holes.

    Every vertex is kept, so a polygon with n vertices and h holes gives n + 2h - 2
    triangles, each counter-clockwise seen from +z. Ear clipping (mapbox earcut) is tried
    first: 30x faster than manifold3d's triangulator on the border face of an A4 sheet
    (7 ms against 230 ms for 35,000 vertices). Earcut silently drops vertices that become
    collinear when it bridges holes (a vernier comb's bars on one line do that), which would
    leave T-junctions; when its result does not use every vertex in n + 2h - 2 triangles,
    manifold3d's triangulator, which keeps every edge, is used instead.
    """
    import mapbox_earcut

    pts = np.concatenate([np.asarray(p, float) for p in polys])
    n, h = len(pts), len(polys) - 1
    rings = np.cumsum([len(p) for p in polys]).astype(np.uint32)
    tri = np.asarray(mapbox_earcut.triangulate_float64(pts, rings), np.int64).reshape(-1, 3)
    used = np.zeros(n, bool)
    used[tri.ravel()] = True
    if len(tri) != n + 2 * h - 2 or not used.all():
        import manifold3d

        log.debug("earcut dropped vertices; triangulating %d vertices with manifold3d", n)
        tri = np.asarray(manifold3d.triangulate([np.ascontiguousarray(p, float) for p in polys]),
                         np.int64)
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    cw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]) < 0
    tri[cw] = tri[cw][:, ::-1]
    return tri


def _normals(tri: np.ndarray) -> np.ndarray:
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(ln > 0, ln, 1.0)


def _view(buf: np.ndarray, k: int, shape: tuple) -> np.ndarray:
    """The vertices of the first ``k`` records of ``buf`` as an array of ``shape``, in place."""
    v = buf[:k]["v"].view()
    v.shape = shape  # raises instead of copying
    return v


def check_stl_tolerance(design: Design, tol_mm: float) -> float:
    """Refuse a chordal tolerance float32 coordinates cannot honour on this plate; returns
    the part of the budget float32 rounding takes (mm)."""
    w, h = design.size_mm
    # float32 rounding of a coordinate as large as the plate: leave it out of the budget
    largest = np.float32(max(w, h, design.base_thickness_mm))
    slack = 2 * math.sqrt(3) * float(np.spacing(largest))
    if tol_mm <= 2 * slack:
        raise OptionError(
            f"stl-tolerance-um={tol_mm * 1e3:g} must be > {2e3 * slack:.3g} um on a "
            f"{w:g} x {h:g} mm plate (float32 STL coordinates)"
        )
    return slack


class _Mesh:
    """The mesh of one polarity, produced in chunks of triangles (float32 vertices)."""

    def __init__(self, design: Design, polarity: Polarity, tol_mm: float,
                 features: list[Feature] | None = None, placement: Placement = "inscribed"):
        self.d = design
        self.polarity = polarity
        mirror = polarity.mirrored  # a cast mirrors: see substrate.model.surface.to_part_frame
        feats = features_for(design) if features is None else features
        self.features = [mirrored(f, design.size_mm[0]) for f in feats] if mirror else feats
        outline = design.plate_outline
        self.outline = outline.mirrored_x(design.size_mm[0]) if mirror else outline
        self.topo = topology(design, mirror=mirror)
        self.sign = polarity.sign
        cap = design.cap
        slack = check_stl_tolerance(design, tol_mm)
        self.tol_eff = tol_mm - slack
        self.tpl = cap_template(cap.radius_mm, cap.half_angle_rad, self.tol_eff,
                                math.radians(design.lattice_angle_deg), placement)
        self.deviation_mm = self.tpl.deviation_mm + slack
        self.m = self.tpl.per_arc
        self.t = design.base_thickness_mm
        tv = self.tpl.vertices.copy()
        tv[:, 2] *= self.sign
        self.off32 = tv.astype(np.float32)  # offsets of template vertices from the rim centre
        c = np.column_stack([self.topo.centers, np.full(len(self.topo.centers), self.t)])
        self.c32 = c.astype(np.float32)
        # with touching rims, tangent points: midpoint of the two centres (same bits both sides)
        self.tangent = None
        if self.topo.touching and len(c):
            nb = self.topo.nb
            ok = nb >= 0
            mid = 0.5 * (self.c32[:, None, :] + self.c32[np.maximum(nb, 0)])
            self.tangent = (ok, mid.astype(np.float32))
        self._land = self._land_templates()
        self.outline_xy = self.outline.polyline(self.tol_eff)
        self.regions = self.topo.border_regions([f.pieces[0].start for f in self.features])
        # the border face's triangulation runs beside the caps; its size is known beforehand
        self._pool = ThreadPoolExecutor(max_workers=1)
        self._border_future = self._pool.submit(self._border_mesh)
        self._border_count = self._border_count_expected()

    @property
    def _border(self) -> np.ndarray:
        tri = self._border_future.result()
        if len(tri) != self._border_count:  # pragma: no cover - a bug, not a user error
            raise RuntimeError(f"border face: {len(tri)} triangles, expected {self._border_count}")
        return tri

    def _border_count_expected(self) -> int:
        """Triangles of the border faces, features, walls and bottom, counted without
        triangulating.

        A polygon with n vertices in all and h holes triangulates, without new vertices, into
        n + 2h - 2 triangles; a wall has two per outline edge.
        """
        loop_n = [len(self._loop_points(lp)[0]) for lp in self.topo.border_loops]
        feat_n = [len(f.polyline(self.tol_eff)) for f in self.features]
        k_out = len(self.outline_xy)
        total = 0
        for outer, holes, members in self.regions:
            n = (k_out if outer is None else loop_n[outer]) + sum(loop_n[j] for j in holes)
            n += sum(feat_n[m] for m in members)
            total += n + 2 * (len(holes) + len(members)) - 2
        n_bot, h_bot, other = k_out, 0, 2 * k_out  # the bottom; the walls
        for f, k in zip(self.features, feat_n, strict=True):
            other += 2 * k
            if f.kind == "hole":
                n_bot += k
                h_bot += 1
            else:
                other += k - 2
        return total + (n_bot + 2 * h_bot - 2) + other

    # -- rim vertex positions (float32), the shared currency of caps, land and border ------
    def rim_vertex(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Positions of rim vertex j (0..n_rim-1) of dimples i, exactly as the caps have them."""
        i = np.asarray(i)
        j = np.asarray(j) % self.tpl.n_rim
        p = self.c32[i] + self.off32[j]
        if self.tangent is not None:
            ok, mid = self.tangent
            k = j // self.m
            is_t = (j % self.m == 0) & ok[i, k]
            if is_t.any():
                p = np.where(is_t[..., None], mid[i, k], p)
        return p

    def _land_templates(self):
        """Per sector k in (0, 1): (owner (F,3) in {0:P,1:Q,2:S}, rim index (F,3))."""
        m, nr = self.m, self.tpl.n_rim
        r = self.d.cap.rim_radius_mm
        p = self.d.pitch_mm
        dirs = self.topo.directions
        out = {}
        for k in (0, 1):
            centres = np.array([[0.0, 0.0], p * dirs[k], p * dirs[(k + 1) % 6]])
            seq = []  # (owner, rim index) around the loop, counter-clockwise
            for owner, kk in ((1, (k + 3)), (2, (k + 5)), (0, (k + 1))):
                idx = [(kk * m - s) % nr for s in range(m + 1)]
                if self.topo.touching:
                    idx = idx[:-1]  # the arc's end is the next arc's start (tangent point)
                seq += [(owner, j) for j in idx]
            seq = np.array(seq)
            ang = np.radians(self.d.lattice_angle_deg) + 2 * np.pi * seq[:, 1] / nr
            xy = centres[seq[:, 0]] + r * np.column_stack([np.cos(ang), np.sin(ang)])
            tris = _triangulate([xy])
            out[k] = (seq[tris, 0], seq[tris, 1])
        return out

    def _loop_points(self, loop: list[tuple[int, bool]]) -> tuple[np.ndarray, np.ndarray]:
        """Dimple and rim index of every vertex of a border loop, in loop order."""
        topo, m = self.topo, self.m
        di, dj = [], []
        for e, fwd in loop:
            if e < topo.n_arcs:
                i, k = divmod(e, 6)
                js = [k * m + s for s in range(m + 1)]
                if not fwd:
                    js = js[::-1]
                di += [i] * m
                dj += js[:-1]  # the end vertex starts the next piece
            else:  # a segment: its start vertex only
                s = e - topo.n_arcs
                i, k = int(topo.seg_i[s]), int(topo.seg_k[s])
                if fwd:
                    di.append(i)
                    dj.append(k * m)
                else:
                    di.append(int(topo.nb[i, k]))
                    dj.append(((k + 3) % 6) * m)
        return np.array(di, np.int64), np.array(dj, np.int64)

    def _border_mesh(self) -> np.ndarray:
        """(F, 3, 3) float32 triangles of the border faces, features, walls and bottom."""
        t = self.t
        xy = self.outline_xy
        ct = np.column_stack([xy, np.full(len(xy), t)]).astype(np.float32)
        cb = np.column_stack([xy, np.zeros(len(xy))]).astype(np.float32)
        rims = [self.rim_vertex(*self._loop_points(lp)) for lp in self.topo.border_loops]
        tris, tops, bot3 = [], [], [cb]
        for f in self.features:
            fxy = f.polyline(self.tol_eff)
            z1 = f.z1(t, self.polarity)
            a = np.column_stack([fxy, np.full(len(fxy), t)]).astype(np.float32)
            b = np.column_stack([fxy, np.full(len(fxy), z1)]).astype(np.float32)
            tops.append(a[::-1])  # a hole in its border face: clockwise
            an, bn = np.roll(a, -1, axis=0), np.roll(b, -1, axis=0)
            # walls, counter-clockwise seen from outside the solid (as the plate's sides)
            tris += [np.stack([a, an, bn], axis=1), np.stack([a, bn, b], axis=1)]
            if f.kind == "hole":
                bot3.append(b[::-1])
            else:
                tris.append(b[_triangulate([fxy])])
        faces = [([ct if outer is None else rims[outer]] + [rims[j] for j in holes]
                  + [tops[m] for m in members], False) for outer, holes, members in self.regions]
        for loops, flip in (*faces, (bot3, True)):
            pts = np.concatenate(loops)
            tri = pts[_triangulate([lp[:, :2].astype(float) for lp in loops])]
            tris.append(tri[:, ::-1] if flip else tri)  # the bottom faces -z
        cbn, ctn = np.roll(cb, -1, axis=0), np.roll(ct, -1, axis=0)
        tris += [np.stack([cb, cbn, ctn], axis=1), np.stack([cb, ctn, ct], axis=1)]
        return np.concatenate(tris).astype(np.float32)

    # -- counts and chunks ----------------------------------------------------------------
    def count(self) -> int:
        n = len(self.topo.centers)
        nt = sum(int((self.topo.tri_k == k).sum()) * len(self._land[k][0]) for k in (0, 1))
        return n * len(self.tpl.faces) + nt + self._border_count

    def _caps_per_chunk(self) -> int:
        return max(1, min(len(self.topo.centers), _CHUNK_TRIANGLES // len(self.tpl.faces)))

    def _buffers(self) -> list[np.ndarray]:
        """Two record buffers, each large enough for the largest chunk."""
        F = len(self.tpl.faces)
        nl = max([len(self._land[k][0]) for k in (0, 1)] + [1])
        need = max(self._caps_per_chunk() * F, min(_CHUNK_TRIANGLES, len(self.topo.tri_p) * nl),
                   self._border_count)
        bufs = [np.empty(need, RECORD), np.empty(need, RECORD)]
        for b in bufs:
            b["a"] = 0
        return bufs

    def chunks(self):
        """Fill STL records chunk by chunk, alternating between two record buffers.

        Yields ``(i, records)``: the filled prefix of buffer ``i``. The next chunk goes into
        the other buffer, so a caller may write buffer ``i`` while the next one is filled,
        provided it waits for that write before taking the chunk after (see write_stl).
        Vertices are added straight into the records through a 9-float view of each
        triangle (3 vertices x 3 coordinates); normals are filled once per buffer.
        Order: the caps, the land triangles of sector 0 then 1, then the border face with
        the features, the sides and the bottom.
        """
        bufs = self._buffers()
        turn = yield from self._cap_chunks(bufs, 0)
        for k in (0, 1):
            turn = yield from self._land_chunks(bufs, turn, k)
        tri = self._border
        self._pool.shutdown()
        out = bufs[turn][: len(tri)]
        out["v"] = tri
        out["n"] = _normals(tri.astype(float)).astype(np.float32)
        yield turn, out

    def _cap_chunks(self, bufs: list[np.ndarray], turn: int):
        """The caps: the template translated to each centre, a batch of caps per chunk."""
        n = len(self.topo.centers)
        if not n:
            return turn
        F = len(self.tpl.faces)
        per = self._caps_per_chunk()
        tri9 = self.off32[self.tpl.faces].reshape(F, 9)
        cap_n = _normals(self.tpl.vertices[self.tpl.faces] * np.array([1, 1, self.sign]))
        cap_n = cap_n.astype(np.float32)
        c9 = np.tile(self.c32, 3)  # (N, 9): the centre under each of the 3 vertices
        for buf in bufs:
            buf["n"][: per * F] = np.broadcast_to(cap_n, (per, F, 3)).reshape(-1, 3)
        if self.tangent is not None:
            ok, mid = self.tangent
            m = self.m
            fi, ci = np.nonzero((self.tpl.faces < self.tpl.n_rim) & (self.tpl.faces % m == 0))
            kk = self.tpl.faces[fi, ci] // m
        with ThreadPoolExecutor(max_workers=1) as halves:  # numpy drops the GIL: two cores add
            for i0 in range(0, n, per):
                i1 = min(n, i0 + per)
                buf = bufs[turn]
                k = i1 - i0
                v9 = _view(buf, k * F, (k, F, 9))
                h = k // 2
                other = halves.submit(np.add, c9[i0 + h:i1, None, :], tri9[None], out=v9[h:])
                np.add(c9[i0:i0 + h, None, :], tri9[None], out=v9[:h])
                other.result()
                if self.tangent is not None:
                    v4 = _view(buf, k * F, (k, F, 3, 3))
                    sel = ok[i0:i1][:, kk]  # (K, slots)
                    v4[:, fi, ci] = np.where(sel[..., None], mid[i0:i1][:, kk], v4[:, fi, ci])
                yield turn, buf[: k * F]
                turn ^= 1
        return turn

    def _land_chunks(self, bufs: list[np.ndarray], turn: int, k: int):
        """The land triangles of sector ``k``: its template filled from the three centres."""
        sel = np.nonzero(self.topo.tri_k == k)[0]
        if not len(sel):
            return turn
        owner, rim = self._land[k]
        fl = len(owner)
        offs = self.off32[rim].reshape(fl, 9)  # (Fl, 9) offsets from the owning rim centre
        o9 = np.repeat(owner, 3, axis=1)  # owner of each of the 9 floats
        x9 = np.tile(np.arange(3), 3)  # coordinate of each of the 9 floats
        tang = None
        if self.topo.touching:
            # tangent slots: the midpoint of the owner and the neighbour it faces
            partner = self._land_partner(k)
            tang = (rim % self.m == 0)  # (Fl, 3)
            p9 = np.repeat(partner, 3, axis=1)
            t9 = np.repeat(tang, 3, axis=1)
        p = self.topo.tri_p[sel]
        pqs = np.stack([p, self.topo.nb[p, k], self.topo.nb[p, (k + 1) % 6]], axis=1)
        up = np.array([0, 0, 1], np.float32)
        per_t = max(1, _CHUNK_TRIANGLES // fl)
        for a_ in range(0, len(sel), per_t):
            b_ = min(len(sel), a_ + per_t)
            C = self.c32[pqs[a_:b_]]  # (K, 3 dimples, 3 coords)
            nk = b_ - a_
            buf = bufs[turn]
            out = _view(buf, nk * fl, (nk, fl, 9))
            np.add(C[:, o9, x9], offs[None], out=out)
            if tang is not None:
                mids = 0.5 * (C[:, o9, x9] + C[:, p9, x9])
                out[:] = np.where(t9[None], mids, out)
            buf["n"][: nk * fl] = up
            yield turn, buf[: nk * fl]
            turn ^= 1
        return turn

    def _land_partner(self, k: int) -> np.ndarray:
        """For each land-template slot, the triangle corner (0 P, 1 Q, 2 S) its rim direction
        faces."""
        owner, rim = self._land[k]
        dirs = (rim // self.m) % 6  # rim direction of the slot (tangent slots only matter)
        # corner c's neighbours inside the triangle, by lattice direction
        facing = {0: {k: 1, (k + 1) % 6: 2}, 1: {(k + 3) % 6: 0, (k + 2) % 6: 2},
                  2: {(k + 4) % 6: 0, (k + 5) % 6: 1}}
        out = np.zeros_like(owner)
        for idx in np.ndindex(owner.shape):
            out[idx] = facing[int(owner[idx])].get(int(dirs[idx]), int(owner[idx]))
        return out


def stl_header(design: Design, polarity: Polarity, tolerance_mm: float,
               vertices: Placement) -> bytes:
    """The 80-byte header: polarity, units, frame, tolerance, then the name (cut to fit).
    It starts with "substrate", never "solid" (readers take that for an ASCII STL); the
    master's says MIRRORED (x = W - x_part: a cast mirrors), the substrate's part coords."""
    if polarity == Polarity.MASTER:
        frame = f"MIRRORED x={design.size_mm[0]:.6g}-x_part"  # type: ignore[index]
    else:
        frame = "part coords"
    text = (f"substrate {polarity} STL mm, {frame}, tol {tolerance_mm * 1e3:g} um"
            + (", centred" if vertices == "centred" else "") + f": {design.name}")
    raw = text.encode("ascii", "replace")[:80]
    return raw.ljust(80, b" ")


def write_stl(design: Design, path: str | Path, *, polarity: Polarity | None = None,
              tolerance_mm: float = 1e-3, features: list[Feature] | None = None,
              vertices: Placement = "inscribed") -> tuple[Path, dict]:
    """Write the binary STL atomically; returns the path and facts for the manifest.

    ``features`` (fiducial marks, pin holes, in part coordinates) default to the design's
    own. The master is written mirrored (x -> W - x), like the STEP. ``vertices``: cap
    vertices on the sphere (``inscribed``) or centring the chordal error on it (``centred``,
    for inspection; :mod:`substrate.export.stl_vertices`).
    """
    pol = Polarity.parse(polarity or design.polarity)
    mesh = _Mesh(design, pol, tolerance_mm, features=features, placement=vertices)
    total = mesh.count()
    path = Path(path)
    header = stl_header(design, pol, tolerance_mm, vertices)
    written = 0
    with atomic_open(path) as fh, ThreadPoolExecutor(max_workers=1) as pool:
        fh.write(header)
        fh.write(np.uint32(total).tobytes())
        pending: list = [None, None]  # the write in flight from each of the two buffers
        # the kernel copies one buffer to the file while numpy fills the other (both drop the GIL)
        for i, out in mesh.chunks():
            pending[i] = pool.submit(fh.write, out.view(np.uint8).data)
            written += len(out)
            if pending[1 - i] is not None:
                pending[1 - i].result()  # the generator fills that buffer next
                pending[1 - i] = None
        for f in pending:
            if f is not None:
                f.result()
        if written != total:  # pragma: no cover - a bug, not a user error; no file is left
            raise RuntimeError(f"STL triangle count {written} != header {total}")
    info = {
        "triangles": total,
        "chordal_tolerance_um": tolerance_mm * 1e3,
        "deviation_bound_um": mesh.deviation_mm * 1e3,
        "cap_triangles": int(len(mesh.tpl.faces)),
        "rim_segments": int(mesh.tpl.n_rim),
        "vertex_placement": mesh.tpl.placement,
        "mean_deviation_um": mesh.tpl.mean_deviation_mm * 1e3,
        "rms_deviation_um": mesh.tpl.rms_deviation_mm * 1e3,
    }
    log.info("wrote %s: %d triangles", path, total)
    return path, info


def stl_records(design: Design, *, polarity: Polarity, tolerance_mm: float,
                features: list[Feature] | None = None, vertices: Placement = "inscribed"
                ) -> tuple[np.ndarray, float]:
    """The triangle records :func:`write_stl` writes after its 84-byte header (same mesher,
    same order, same bits), in memory; and the deviation bound (mm)."""
    mesh = _Mesh(design, Polarity.parse(polarity), tolerance_mm, features=features,
                 placement=vertices)
    out = np.empty(mesh.count(), RECORD)
    k = 0
    for _, chunk in mesh.chunks():  # the chunks reuse two buffers: copy each out
        out[k : k + len(chunk)] = chunk
        k += len(chunk)
    return out, mesh.deviation_mm



def estimate_bytes(design: Design, tolerance_mm: float) -> int:
    """Bytes of one polarity's STL, from the cap template alone (before the lattice)."""
    tpl = cap_template(design.cap.radius_mm, design.cap.half_angle_rad, tolerance_mm)
    return 84 + 50 * design.estimated_dimples * (len(tpl.faces) + 2 * tpl.n_rim)


FORMAT = CadFormat(
    "stl", write_stl, describe=lambda pol, o: f"{pol}: binary STL, watertight, "
    f"{PLACED[o.stl_vertices]}",
    progress=lambda d, pol, o: f"STL {pol}: chordal tolerance {o.stl_tolerance_mm * 1e3:g} um",
    kwargs=lambda o: {"tolerance_mm": o.stl_tolerance_mm, "vertices": o.stl_vertices},
    check=lambda d, o: check_stl_tolerance(d, o.stl_tolerance_mm) and None,
    estimate_bytes=lambda d, o: estimate_bytes(d, o.stl_tolerance_mm), max_bytes=8e9)
