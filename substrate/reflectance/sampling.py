"""From the image to the part: the image on the dimple field, one area-averaged reflectance
function per dimple, and per film sample of a dimple the lighting direction it controls.

**Film samples** are the mask sampling template's (``substrate.export.mask_template``): an
``N x N`` grid over the dimple's diameter-sized square, row 0 at its +y edge, column 0 at its
-x edge, samples at pixel centres; sample ``j = row * N + col`` controls the primary
direction ``l1`` (Eq. 6: a cap point at plan distance ``rho`` answers light at
``2 asin(rho / R)`` from the normal, from the far side of the axis) and blocks its echo
``l2`` too (Eq. 8-9). Quantised by the nearest-sample rule, the echo relation is kept two
ways: ``echo_index``, the sample over the cap point of each sample's echo (the template's
``echo_point_mm``), and ``entry_index``, the sample where the light of each sample's own
primary direction enters the ink plane on its way down (the same relation seen from the
direction: the light of ``l1`` of sample ``d`` is blocked at ``d`` and at ``entry(d)``).

**Placement**: the image, aspect kept, centred on the dimple field (the box of the rims):
``fit`` puts all of it inside the field, ``fill`` covers the field with it (cropping), a
number is the size of one image pixel in mm. Image x runs along part +x, image y (up) along
part +y: the image is seen from above as the viewer sees the part, and the light vector's
image components ``(u, v)`` are its part components ``(l_x, l_y)``.

**Per dimple** the coefficients are averaged over the dimple's hexagonal cell (the Voronoi
cell of its lattice site, which tiles the field): the cell is cut into horizontal strips
whose widths follow its edges (each strip's area exact), and each strip is integrated
exactly over the image taken as constant per pixel, with a summed-area table. Image area
outside the picture counts as black; ``coverage`` is the share of the cell on the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ReflectanceError
from ..model.design import Design
from ..optics import Film, echo_map
from .function import ReflectanceMap, basis

__all__ = ["SampleGrid", "sample_grid", "ink_offset", "Placement", "place_image", "FITS",
           "dimple_coefficients", "targets"]

FITS = ("fit", "fill")
#: strips per linear piece of the hexagon's width profile
STRIPS = 4


@dataclass(frozen=True, eq=False)
class SampleGrid:
    """One dimple's film samples (identical for every dimple of a design)."""

    samples: int
    pixel_mm: float
    diameter_mm: float
    #: (N, N, 2) sample centre relative to the dimple centre (mm)
    local_xy_mm: np.ndarray
    #: (N, N) the sample lies over the cap and controls a primary direction
    inside: np.ndarray
    #: (N, N, 3) primary direction l1 (unit, towards the light, part axes); NaN off the cap
    primary: np.ndarray
    #: (N, N, K, 3) echo directions l2; NaN-padded
    echo: np.ndarray
    #: (N, N, K) flat index of the sample over each echo's cap point (-1: none on the cap)
    echo_index: np.ndarray
    #: (N, N) flat index of the sample the light of each primary direction enters through
    #: (-1: off the cap samples' square, or no primary)
    entry_index: np.ndarray

    @property
    def flat(self) -> int:
        return self.samples * self.samples

    def cap_indices(self) -> np.ndarray:
        """Flat indices of the samples over the cap, in row-major order."""
        return np.flatnonzero(self.inside.ravel())

    def index_at(self, x_mm, y_mm) -> np.ndarray:
        """Flat sample index at local plan positions (-1 outside the square)."""
        n, p, half = self.samples, self.pixel_mm, self.diameter_mm / 2
        col = np.floor((np.asarray(x_mm) + half) / p)
        row = np.floor((half - np.asarray(y_mm)) / p)
        ok = (col >= 0) & (col < n) & (row >= 0) & (row < n)
        return np.where(ok, row * n + col, -1).astype(np.int64)


def sample_grid(design: Design, samples: int = 32, film: Film | None = None) -> SampleGrid:
    """The template's grid for ``design`` with primary and echo directions (module doc)."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not (
            2 <= samples <= 256):
        raise ReflectanceError(f"film-samples={samples!r} must be a whole number in 2..256")
    film = film or Film()
    d = design.dimple_diameter_mm
    pixel = d / samples
    g = (np.arange(samples) + 0.5) * pixel - d / 2
    x, y = np.meshgrid(g, g[::-1])  # row 0 at +y
    e = echo_map(design, x, y, film)
    grid = SampleGrid(samples=int(samples), pixel_mm=pixel, diameter_mm=d,
                      local_xy_mm=np.stack([x, y], axis=-1), inside=e.inside,
                      primary=e.primary, echo=e.echo,
                      echo_index=np.full(e.echo.shape[:-1], -1, np.int64),
                      entry_index=np.full(x.shape, -1, np.int64))
    pts = e.echo_point_mm
    idx = grid.index_at(np.nan_to_num(pts[..., 0], nan=1e9), np.nan_to_num(pts[..., 1], nan=1e9))
    on_cap = np.zeros_like(idx, dtype=bool)
    on_cap[idx >= 0] = e.inside.ravel()[idx[idx >= 0]]
    object.__setattr__(grid, "echo_index", np.where(on_cap & np.isfinite(pts[..., 0]), idx, -1))
    s1 = e.primary_point_mm
    entry = s1[..., :2] + ink_offset(s1, e.primary, film)
    ent = grid.index_at(np.nan_to_num(entry[..., 0], nan=1e9),
                        np.nan_to_num(entry[..., 1], nan=1e9))
    object.__setattr__(grid, "entry_index", np.where(e.inside, ent, -1))
    return grid


def ink_offset(s: np.ndarray, d: np.ndarray, film: Film) -> np.ndarray:
    """Plan offset (..., 2) from cap point ``s`` (local mm) to where the ray along unit ``d``
    meets the ink plane: up to the rim plane, then through the air gap and the film."""
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.hypot(d[..., 0], d[..., 1])
        polar = np.arctan2(h, d[..., 2])
        dist = -s[..., 2] * h / d[..., 2] + film.lateral_mm(polar)
        ux = np.where(h > 0, d[..., 0] / np.where(h > 0, h, 1), 0.0)
        uy = np.where(h > 0, d[..., 1] / np.where(h > 0, h, 1), 0.0)
    return np.stack([ux * dist, uy * dist], axis=-1)


@dataclass(frozen=True)
class Placement:
    """Image pixels -> part millimetres: pixel ``(col, row)`` (row 0 at the top) covers
    ``x in [x0 + col s, x0 + (col + 1) s]``, ``y in [y_top - (row + 1) s, y_top - row s]``."""

    mm_per_px: float
    x0_mm: float
    y_top_mm: float
    width_px: int
    height_px: int
    fit: str

    def to_image(self, x_mm, y_mm) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coordinates (column, row) of part positions."""
        s = self.mm_per_px
        return (np.asarray(x_mm) - self.x0_mm) / s, (self.y_top_mm - np.asarray(y_mm)) / s

    def to_dict(self) -> dict:
        return {"fit": self.fit, "mm_per_image_px": self.mm_per_px,
                "image_px": [self.width_px, self.height_px],
                "image_mm": [self.width_px * self.mm_per_px, self.height_px * self.mm_per_px],
                "top_left_mm": [self.x0_mm, self.y_top_mm]}


def field_box(design: Design) -> tuple[float, float, float, float]:
    """The dimple field: the box of the rims (x0, y0, x1, y1), part mm."""
    c = design.lattice.centers
    r = design.cap.rim_radius_mm
    lo, hi = c.min(axis=0) - r, c.max(axis=0) + r
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def parse_fit(fit: str | float) -> str | float:
    """``fit``, ``fill`` or a positive number (mm per image pixel)."""
    if isinstance(fit, str) and fit in FITS:
        return fit
    try:
        s = float(fit)
    except (TypeError, ValueError):
        s = math.nan
    if not (math.isfinite(s) and s > 0):
        raise ReflectanceError(f"image-fit={fit!r} must be fit, fill or a pixel size in mm > 0")
    return s


def place_image(design: Design, width_px: int, height_px: int,
                fit: str | float = "fit") -> Placement:
    """Where the image lies on the part (module doc)."""
    if len(design.lattice) == 0:
        raise ReflectanceError(f"design {design.name!r} has no dimples to print on")
    fit = parse_fit(fit)
    x0, y0, x1, y1 = field_box(design)
    fw, fh = x1 - x0, y1 - y0
    if fit == "fit":
        s = min(fw / width_px, fh / height_px)
    elif fit == "fill":
        s = max(fw / width_px, fh / height_px)
    else:
        s = float(fit)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    return Placement(mm_per_px=s, x0_mm=cx - width_px * s / 2, y_top_mm=cy + height_px * s / 2,
                     width_px=int(width_px), height_px=int(height_px),
                     fit=fit if isinstance(fit, str) else "scale")


def _cell_strips(design: Design) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal strips of the hexagonal cell: y bottom, y top, half-width (mm, local)."""
    p = design.pitch_mm
    if design.lattice_angle_deg == 0:  # neighbours along x: pointy top
        r = p / math.sqrt(3)
        knots = [(-r, 0.0), (-r / 2, p / 2), (r / 2, p / 2), (r, 0.0)]
    else:  # neighbours along y: flat top
        r = p / math.sqrt(3)
        knots = [(-p / 2, r / 2), (0.0, r), (p / 2, r / 2)]
    ys, ye, hw = [], [], []
    for (ya, wa), (yb, wb) in zip(knots[:-1], knots[1:], strict=True):
        n = 1 if wa == wb else STRIPS
        t = np.linspace(0.0, 1.0, n + 1)
        y = ya + (yb - ya) * t
        w = wa + (wb - wa) * (t[:-1] + t[1:]) / 2  # the mean width: the strip's area is exact
        ys += y[:-1].tolist()
        ye += y[1:].tolist()
        hw += w.tolist()
    return np.array(ys), np.array(ye), np.array(hw)


def _sat_corners(shape: tuple[int, int], x: np.ndarray, y: np.ndarray) -> tuple:
    """Where ``x, y`` (pixel units) fall in a summed-area table of ``shape``: the lower
    corner's indices and the bilinear weights (the same for every coefficient's table)."""
    h, w = shape[0] - 1, shape[1] - 1
    x = np.clip(x, 0, w)
    y = np.clip(y, 0, h)
    i = np.minimum(np.floor(x).astype(np.int64), w - 1)
    j = np.minimum(np.floor(y).astype(np.int64), h - 1)
    fx, fy = x - i, y - j
    return i, j, fx, fy


def _sat_integral(sat: np.ndarray, corners: tuple) -> np.ndarray:
    """Integral of the piecewise-constant image over [0, x] x [0, y] (pixel units): the
    bilinear interpolation of its summed-area table ``sat`` (h + 1, w + 1, ...), exact."""
    i, j, fx, fy = corners
    if sat.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    s00, s01 = sat[j, i], sat[j, i + 1]
    s10, s11 = sat[j + 1, i], sat[j + 1, i + 1]
    return (s00 * (1 - fx) * (1 - fy) + s01 * fx * (1 - fy) + s10 * (1 - fx) * fy
            + s11 * fx * fy)


def dimple_coefficients(rmap: ReflectanceMap, design: Design, placement: Placement
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Per dimple the cell-averaged coefficients (M, 6) and the share of the cell on the
    image (M,) (module doc)."""
    c = design.lattice.centers
    ys, ye, hw = _cell_strips(design)
    s = placement.mm_per_px
    # strip rectangles in image pixels, (M, S)
    cx = c[:, 0:1]
    cy = c[:, 1:2]
    xa, yt = placement.to_image(cx - hw, cy + ye)
    xb, yb = placement.to_image(cx + hw, cy + ys)
    w, h = placement.width_px, placement.height_px
    area_px = np.sum(2 * hw * (ye - ys)) / (s * s)
    on = ((np.clip(xb, 0, w) - np.clip(xa, 0, w)) * (np.clip(yb, 0, h) - np.clip(yt, 0, h)))
    coverage = on.sum(axis=1) / area_px
    sat = np.zeros((h + 1, w + 1, 6))
    np.cumsum(np.cumsum(rmap.coefficients, axis=0), axis=1, out=sat[1:, 1:])
    total = np.zeros((len(c), 6))
    for x, y, sign in ((xb, yb, 1), (xa, yb, -1), (xb, yt, -1), (xa, yt, 1)):
        total += sign * _sat_integral(sat, _sat_corners(sat.shape, x, y)).sum(axis=1)
    return total / area_px, coverage


def targets(coefficients: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Reflectance (M, J) of each dimple for each unit light vector (J, 3), clipped to [0, 1]."""
    b = basis(directions[:, 0], directions[:, 1])  # (J, 6)
    r = coefficients @ b.T
    return np.minimum(np.maximum(r, 0.0, out=r), 1.0, out=r)
