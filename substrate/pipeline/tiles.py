"""Tiles: a sheet larger than one file, cut along its lattice into plates built as
independent jobs.

Seam rule. The sheet's lattice is kept (site (0, 0) at the sheet's lattice origin, rows along
x). Seams run between sites: a vertical seam on a line ``x = o_x + (j + 1/4) p`` (a quarter
pitch from every site of both row parities), a horizontal seam on ``y = o_y + (2 j + 1/2) s``
(``s`` the row spacing, so every window is a whole number of lattice periods, ``p`` wide and
``2 s`` high). A dimple belongs to the tile whose window holds its centre. The tile's plate
is the union of the Voronoi cells (hexagons, their edges along the middle of the land) of
every lattice site in its window, cut by the sheet's rectangle: neighbouring tiles abut
exactly (the cells' corners lie on a lattice of their own, ``(o_x + a p / 2, o_y + b s / 3)``
with whole ``a, b``, so both sides of a seam compute the same numbers), every dimple is whole
in exactly one tile (its rim keeps half the land from the seam) and the lattice continues
across seams (each tile fixes ``lattice_origin_mm`` in its own frame). Touching rims
(land 0) would put the seam on the rims; such sheets are refused.

Each tile is a :class:`~substrate.model.design.Design` in its own frame (bounding box
lower-left at (0, 0)): a polygon plate outline, margin 0, the sheet's field (the sheet less
its margin) as its field outline, the sheet's keep-outs, and the sheet's fiducial and pin
features whose centre falls in the tile, passed to the writers as ``features=``. The seams
are placed as evenly as the lattice allows, with the fewest tiles whose bounding boxes all
fit ``tile_size``. :mod:`substrate.pipeline.tile_jobs` builds each tile as a job of its own
and writes the tile index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ..errors import DesignError, OptionError
from ..export.features import Feature, features_for
from ..model.constants import TOL
from ..model.design import Design
from ..model.limits import show
from ..model.outline import (
    Outline,
    moved_pieces,
    polygon,
    polygon_contains,
    polygon_distance,
    rectangle,
)

__all__ = ["Tile", "TilePlan", "plan_tiles", "tile_design", "check_sheet", "check_tile_size",
           "check_tile_lattice", "tile_datums", "join_rule"]

#: Voronoi cell corners of a site, counter-clockwise from 30 deg, in (p/2, s/3) units
_CORNERS = np.array([(1, 1), (0, 2), (-1, 1), (-1, -1), (0, -2), (1, -1)], np.int64)
#: site offsets in the same units of the neighbour across cell edge k (corner k to k+1)
_ACROSS = np.array([(1, 3), (-1, 3), (-2, 0), (-1, -3), (1, -3), (2, 0)], np.int64)
#: a feature must keep this far inside its tile (mm)
_FEATURE_GAP_MM = 1e-3


@dataclass(frozen=True, eq=False)
class Tile:
    """One tile: where it sits on the sheet and what it holds."""

    id: int
    row: int
    column: int
    #: sheet position of the tile frame's origin (its bounding box's lower-left), mm
    offset: tuple[float, float]
    #: its plate outline in the tile frame
    outline: Outline
    #: axial lattice coordinates (sheet lattice) and sheet positions of its dimples
    axial: np.ndarray
    centers: np.ndarray
    #: the sheet's features that fall in it, in the tile frame
    features: tuple[Feature, ...] = ()

    @property
    def name(self) -> str:
        return f"tile-{self.row:03d}-{self.column:03d}"

    @property
    def size(self) -> tuple[float, float]:
        _, _, x1, y1 = self.outline.bbox
        return (x1, y1)


@dataclass(frozen=True, eq=False)
class TilePlan:
    sheet: Design
    tile_size: tuple[float, float]
    #: seam lines (sheet coordinates), interior only
    seams_x: tuple[float, ...]
    seams_y: tuple[float, ...]
    tiles: tuple[Tile, ...]

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of tiles."""
        return (len(self.seams_y) + 1, len(self.seams_x) + 1)


# -- the plan ------------------------------------------------------------------------------
def check_sheet(sheet: Design) -> None:
    """Refuse sheets the seam rule cannot cut, with one line naming the rule."""
    if getattr(sheet, "panel", None) is not None:
        raise DesignError("panel: a panel of parts is not tiled (its parts are the pieces); "
                          "tile a plain sheet")
    if sheet.land_mm <= TOL.length_mm:
        raise DesignError(f"land_mm={sheet.land_mm:g}: tiles need land between the rims (the "
                          "seams run along the middle of the land); touching rims are not tiled")
    if sheet.lattice_angle_deg != 0:
        raise DesignError(f"lattice_angle_deg={sheet.lattice_angle_deg:g}: tiles are cut "
                          "for rows along x (lattice_angle_deg = 0) only")
    o = sheet.plate_outline
    if not o.is_axis_rectangle:
        raise DesignError(f"outline shape {o.shape!r}: tiles are cut from a plain rectangular "
                          "sheet only")
    if sheet.dimple_count == 0:
        raise DesignError("the sheet holds no dimple: nothing to tile")


def _seams(length: float, limit: float, origin: float, period: float, phase: float,
           slack: float, blocked: list[tuple[float, float]], what: str) -> list[float]:
    """Interior seam lines on ``origin + (j + phase) period``, as evenly spaced as the
    lattice allows and clear of the ``blocked`` intervals (features), the fewest such that
    every piece (plus ``slack`` per seam side) is at most ``limit`` long."""
    if length <= limit:
        return []

    def clear(x: float) -> bool:
        return all(x + slack < lo or x - slack > hi for lo, hi in blocked)

    n0 = max(2, math.ceil(length / limit))
    for n in range(n0, n0 + int(length / period) + 2):
        seams = []
        for k in range(1, n):
            j0 = round((length * k / n - origin) / period - phase)
            for dj in sorted(range(-n - 2, n + 3), key=abs):
                x = origin + (j0 + dj + phase) * period
                if clear(x) and (not seams or x > seams[-1] + slack):
                    seams.append(x)
                    break
        edges = [0.0, *seams, length]
        if len(seams) != n - 1 or any(b - a <= slack for a, b in pairwise(edges)):
            continue
        widths = [b - a + slack * ((i > 0) + (i < n - 1))
                  for i, (a, b) in enumerate(pairwise(edges))]
        if max(widths) <= limit + TOL.length_mm:
            return seams
    raise OptionError(f"tile-size: no cut of the {length:g} mm {what} along the lattice "
                      f"clear of the marks gives pieces of at most {limit:g} mm")


def check_tile_size(sheet: Design, tile_size: tuple[float, float]) -> tuple[float, float]:
    """The tile size as floats; an OptionError unless each side is at least two pitches."""
    w, h = tile_size
    p = sheet.pitch_mm
    for v, side in ((w, "width"), (h, "height")):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise OptionError(f"tile-size {side}={v!r} must be a finite number > 0 (mm)")
        if v < 2 * p:
            raise OptionError(f"tile-size {side}={v:g} must be at least two pitches "
                              f"({2 * p:g} mm) so that a tile holds a whole lattice period")
    return float(w), float(h)


def _cells_outline(o: np.ndarray, p: float, s: float, window, box) -> np.ndarray:
    """(M, 2) corners (sheet coordinates, counter-clockwise) of the union of the Voronoi
    cells of the lattice sites whose centre lies in ``window`` (x0, y0, x1, y1, open) and in
    ``box`` (the sheet grown by two pitches), cut by nothing yet."""
    x0, y0 = max(window[0], box[0]), max(window[1], box[1])
    x1, y1 = min(window[2], box[2]), min(window[3], box[3])
    # site positions in (p/2, s/3) units: a = 2q + r, b = 3r
    r = np.arange(math.floor((y0 - o[1]) / s) - 1, math.ceil((y1 - o[1]) / s) + 2)
    a_lo = math.floor(2 * (x0 - o[0]) / p) - 2
    a_hi = math.ceil(2 * (x1 - o[0]) / p) + 2
    a = np.arange(a_lo, a_hi + 1)
    aa, rr = np.meshgrid(a, r)
    keep = (aa - rr) % 2 == 0  # a site: a and r of the same parity

    def inside(ai, bi):
        x, y = o[0] + ai * p / 2, o[1] + bi * s / 3
        return (x > x0) & (x < x1) & (y > y0) & (y < y1)

    sa, sb = aa[keep], 3 * rr[keep]
    m = inside(sa, sb)
    sa, sb = sa[m], sb[m]
    nxt: dict[tuple[int, int], tuple[int, int]] = {}
    for k in range(6):
        out = ~inside(sa + _ACROSS[k, 0], sb + _ACROSS[k, 1])
        c0 = np.stack([sa + _CORNERS[k, 0], sb + _CORNERS[k, 1]], axis=1)[out]
        c1 = np.stack([sa + _CORNERS[(k + 1) % 6, 0], sb + _CORNERS[(k + 1) % 6, 1]],
                      axis=1)[out]
        for u, v in zip(map(tuple, c0.tolist()), map(tuple, c1.tolist()), strict=True):
            if u in nxt:
                raise RuntimeError("tile outline: two boundary edges leave one corner")
            nxt[u] = v
    start = min(nxt)
    loop = [start]
    v = nxt.pop(start)
    while v != start:
        loop.append(v)
        v = nxt.pop(v)
    if nxt:
        raise RuntimeError("tile outline: the cells do not form one loop")
    ab = np.array(loop, float)
    return np.column_stack([o[0] + ab[:, 0] * p / 2, o[1] + ab[:, 1] * s / 3])


def _clip(pts: np.ndarray, axis: int, value: float, keep_below: bool) -> np.ndarray:
    """Sutherland-Hodgman: the polygon cut by the line ``xy[axis] = value``; crossing points
    are computed from the segment's end points in sorted order, so the same in every tile."""
    out = []
    n = len(pts)
    for i in range(n):
        a, b = pts[i], pts[(i + 1) % n]
        ia = (a[axis] <= value) if keep_below else (a[axis] >= value)
        ib = (b[axis] <= value) if keep_below else (b[axis] >= value)
        if ia:
            out.append(a)
        if ia != ib:
            u, v = (a, b) if tuple(a) < tuple(b) else (b, a)
            t = (value - u[axis]) / (v[axis] - u[axis])
            c = u + t * (v - u)
            c[axis] = value
            out.append(c)
    return np.array(out)


def _simplified(pts: np.ndarray) -> np.ndarray:
    """Without repeated corners and corners on a straight run."""
    keep = np.ones(len(pts), bool)
    for _ in range(2):
        q = pts[keep]
        prev, nxt = np.roll(q, 1, axis=0), np.roll(q, -1, axis=0)
        dup = np.hypot(*(q - prev).T) < 1e-9
        cross = ((q[:, 0] - prev[:, 0]) * (nxt[:, 1] - q[:, 1])
                 - (q[:, 1] - prev[:, 1]) * (nxt[:, 0] - q[:, 0]))
        straight = np.abs(cross) < 1e-12
        idx = np.nonzero(keep)[0]
        keep[idx[dup | straight]] = False
    return pts[keep]


def _tile_polygon(sheet: Design, window) -> np.ndarray:
    """(M, 2) corners of a tile's plate, sheet coordinates."""
    lat = sheet.lattice
    W, H = sheet.size_mm
    p, s = sheet.pitch_mm, sheet.pitch_mm * math.sqrt(3) / 2
    g = 2 * p
    pts = _cells_outline(lat.origin, p, s, window, (-g, -g, W + g, H + g))
    for axis, value, below in ((0, 0.0, False), (0, W, True), (1, 0.0, False), (1, H, True)):
        pts = _clip(pts, axis, value, below)
    return _simplified(pts)


def _moved(f: Feature, dx: float, dy: float) -> Feature:
    return Feature(f.id, moved_pieces(f.pieces, dx, dy), f.kind, f.height_mm)



def _assign_features(features: list[Feature], polys: list[np.ndarray]
                     ) -> list[list[Feature]]:
    """The sheet's features by tile (sheet coordinates): the tile holding the centre of the
    feature's bounding box, which must hold the whole feature."""
    out: list[list[Feature]] = [[] for _ in polys]
    if not features:
        return out
    lines = [f.polyline(1e-3) for f in features]
    centres = np.array([(pl.min(axis=0) + pl.max(axis=0)) / 2 for pl in lines])
    owner = np.full(len(features), -1)
    for k, poly in enumerate(polys):
        owner[(owner < 0) & polygon_contains(poly, centres)] = k
    for f, pl, k in zip(features, lines, owner, strict=True):
        if k < 0 or not polygon_contains(polys[k], pl).all() \
                or polygon_distance(polys[k], pl).min() < _FEATURE_GAP_MM:
            raise DesignError(f"feature {f.id} of the sheet crosses a seam between tiles: "
                              "choose another --tile-size")
        out[k].append(f)
    return out


def plan_tiles(sheet: Design, tile_size: tuple[float, float]) -> TilePlan:
    """Cut ``sheet`` into tiles whose bounding boxes fit ``tile_size`` (W, H mm)."""
    check_sheet(sheet)
    tw, th = check_tile_size(sheet, tile_size)
    lat = sheet.lattice
    W, H = sheet.size_mm
    p, s = sheet.pitch_mm, sheet.pitch_mm * math.sqrt(3) / 2
    feats = features_for(sheet)
    boxes = [(f.polyline(1e-3).min(axis=0) - _FEATURE_GAP_MM,
              f.polyline(1e-3).max(axis=0) + _FEATURE_GAP_MM) for f in feats]
    sx = _seams(W, tw, lat.origin[0], p, 0.25, p / 4,
                [(lo[0], hi[0]) for lo, hi in boxes], "sheet width")
    sy = _seams(H, th, lat.origin[1], 2 * s, 0.25, s / 6,
                [(lo[1], hi[1]) for lo, hi in boxes], "sheet height")
    col = np.searchsorted(np.asarray(sx), lat.centers[:, 0])
    row = np.searchsorted(np.asarray(sy), lat.centers[:, 1])
    ex, ey = [-math.inf, *sx, math.inf], [-math.inf, *sy, math.inf]
    polys, cells = [], []
    for r in range(len(ey) - 1):
        for c in range(len(ex) - 1):
            pts = _tile_polygon(sheet, (ex[c], ey[r], ex[c + 1], ey[r + 1]))
            polys.append(pts)
            cells.append((r, c, np.nonzero((row == r) & (col == c))[0]))
    feats = _assign_features(feats, polys)
    tiles = []
    for k, ((r, c, idx), pts) in enumerate(zip(cells, polys, strict=True)):
        if not len(idx):
            raise DesignError(f"tile {k} (row {r}, column {c}) would hold no dimple: choose "
                              "a larger --tile-size")
        off = (float(pts[:, 0].min()), float(pts[:, 1].min()))
        local = pts - np.asarray(off)
        local[np.abs(local) < 1e-12] = 0.0
        outline = polygon(local)
        tiles.append(Tile(k, r, c, off, outline, lat.axial[idx], lat.centers[idx],
                          tuple(_moved(f, -off[0], -off[1]) for f in feats[k])))
    _check_tile_names(sheet, tiles[-1])
    return TilePlan(sheet, (tw, th), tuple(sx), tuple(sy), tuple(tiles))


def _check_tile_names(sheet: Design, last: Tile) -> None:
    """Every tile's design name (``<sheet>-tRRR-CCC``, the longest the last tile's) is a
    legal design name: refused when the sheet is planned, not when a job builds it."""
    name = f"{sheet.name}-t{last.row:03d}-{last.column:03d}"
    try:
        sheet.replace(name=name)
    except DesignError:
        extra = len(name) - len(sheet.name)
        raise DesignError(f"name={show(sheet.name, 30)} ({len(sheet.name)} characters): tiles "
                          f"are named <name>-tRRR-CCC ({name[-extra:]!r} here) and a design "
                          f"name has at most 80 characters: give the sheet a name of at most "
                          f"{80 - extra}") from None


# -- one tile as a design --------------------------------------------------------------------
def _sheet_field(sheet: Design) -> tuple[Outline, float]:
    """The sheet's field outline and clearance as a tile sees them: the sheet less its
    margin (grown by the clearance, which the tile applies again) when it has none."""
    if sheet.field_outline is not None:
        return sheet.field_outline, sheet.clearance_mm
    W, H = sheet.size_mm
    m, c = sheet.margin_mm, sheet.clearance_mm
    w, h = W - 2 * (m - c), H - 2 * (m - c)
    spec = {"shape": "rectangle", "size_mm": [w, h], "origin_mm": [m - c, m - c]}
    return rectangle(w, h, x0=m - c, y0=m - c, spec=spec), c


def tile_design(plan: TilePlan, tile: Tile) -> Design:
    """Tile ``tile`` as a design of its own (its frame: bounding box lower-left at 0, 0)."""
    sheet = plan.sheet
    dx, dy = -tile.offset[0], -tile.offset[1]
    fo, clearance = _sheet_field(sheet)
    w, h = tile.size
    kos = []
    for k in sheet.keep_outs:
        x0, y0, x1, y1 = k.bbox
        if x1 + dx > -1 and y1 + dy > -1 and x0 + dx < w + 1 and y0 + dy < h + 1:
            kos.append(k.translated(dx, dy))
    base = sheet.to_dict()
    for key in ("size_mm", "rows", "columns", "outline", "field_outline", "keep_outs",
                "lattice_origin_mm"):
        base.pop(key, None)
    o = sheet.lattice.origin
    base.update(name=f"{sheet.name}-t{tile.row:03d}-{tile.column:03d}", outline=tile.outline,
                margin_mm=0.0, fiducial_kind="none", pin_holes=False,
                field_outline=fo.translated(dx, dy), keep_outs=tuple(kos),
                clearance_mm=clearance, lattice_origin_mm=(o[0] + dx, o[1] + dy))
    return Design.from_dict(base, source=f"tile {tile.id}")


def check_tile_lattice(d: Design, tile: Tile) -> None:
    """The tile's own lattice must be exactly the sheet's dimples the plan gave it (the
    same sites: the tile's lattice origin is the sheet's site (0, 0))."""
    lat = d.lattice
    got, want = lat.axial, tile.axial
    same = len(got) == len(want)
    if same:
        i, j = np.lexsort(got.T[::-1]), np.lexsort(want.T[::-1])
        same = bool((got[i] == want[j]).all()) and float(np.abs(
            lat.centers[i] + np.asarray(tile.offset) - tile.centers[j]).max(initial=0)) < 1e-6
    if not same:
        raise DesignError(f"tile {tile.id}: its plate holds {len(got)} dimples, the sheet puts "
                          f"{len(want)} there (a field outline or keep-out the seam rule cannot "
                          "follow); tile a sheet whose field lies inside its margin")




# -- what an order needs of each tile: its own datums, the seam and the join -----------------
def tile_datums(tile: Tile) -> dict[str, object]:
    """The datum frame every tile carries, whatever marks of the sheet it holds: A the back
    face, B the line through the centres of dimples D1 and D2 (the first and last dimple of
    the tile's lowest row), C the centre of D1; tile-frame coordinates (mm). Interior tiles
    hold no mark of the sheet (their plate is dimples and land): their datum features are
    dimples, which the optical CMM that checks positions finds anyway."""
    c = tile.centers - np.asarray(tile.offset)
    low = np.nonzero(np.abs(c[:, 1] - c[:, 1].min()) < 1e-9)[0]
    d1 = low[np.argmin(c[low, 0])]
    d2 = low[np.argmax(c[low, 0])] if len(low) > 1 else int(np.argmax(
        np.hypot(*(c - c[d1]).T)))
    pt = [[float(v) for v in c[i]] for i in (d1, d2)]
    return {"scheme": "dimples", "A": "the back face (z = 0), on three supports",
            "B": "the line through the centres of dimples D1 and D2",
            "C": "the centre of dimple D1 (the origin of the A|B|C frame)",
            "D1_mm": pt[0], "D2_mm": pt[1],
            "D1_sheet_mm": [pt[0][0] + tile.offset[0], pt[0][1] + tile.offset[1]],
            "D2_sheet_mm": [pt[1][0] + tile.offset[0], pt[1][1] + tile.offset[1]],
            "marks": list(dict.fromkeys(f.id.split(".")[0] for f in tile.features))}


def join_rule(sheet: Design) -> dict[str, object]:
    """How tiles are made and joined, with the tolerances that keep every rim whole: a seam
    runs half the land (``land/2``) from the nearest rims, so a seam edge may deviate by at
    most half of that (``land/4``) and still leave land at every rim; the sheet's own
    outline tolerance applies only to the edges that are the sheet's."""
    land_um = sheet.land_mm * 1e3
    o, t = sheet.order, sheet.tolerances
    edge = land_um / 4
    return {
        "seam_to_rim_um": land_um / 2,
        "seam_edge_tolerance_um": edge,
        "sheet_edge_tolerance_mm": o.outline_tol_mm,
        "gap_max_um": 2 * edge,
        "step_max_um": t.sag_um,
        "pitch_across_seam_um": t.pitch_um,
        "text": (f"Seam edges (every edge that is not the sheet's) are cut along the middle of "
                 f"the land, {land_um / 2:g} um from the nearest rims, within +/- {edge:g} um "
                 f"(not the sheet's +/- {o.outline_tol_mm:g} mm, which applies to the "
                 "sheet's own edges only: it would cut into the dimples). Tiles are butted "
                 "seam to seam on one flat carrier, back faces (A) on the carrier, and bonded "
                 f"there: gap at any seam <= {2 * edge:g} um, step between the land of two "
                 f"tiles <= {t.sag_um:g} um, and the lattice runs on across each seam: the "
                 f"pitch between neighbours across a seam within +/- {t.pitch_um:g} um, every "
                 "dimple of the joined sheet within the sheet's position tolerance of its "
                 "sheet coordinates (tiles.csv offset + tile frame). Each tile is made and "
                 "inspected alone in its own A|B|C frame (dimples D1, D2 of its lowest row); "
                 "the sheet's marks are on the tiles that hold them."),
    }
