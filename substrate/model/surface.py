"""The analytic surface of a built part: the one source of truth for heights.

Every other representation (STEP, STL, height maps, profilometer references, tolerance
bands) is checked against, or sampled from, :func:`surface_height`.
"""

from __future__ import annotations

import numpy as np

from .design import Design
from .polarity import Polarity

__all__ = ["surface_height", "nearest_dimple", "to_part_frame", "file_height"]


def nearest_dimple(design: Design, x, y) -> tuple[np.ndarray, np.ndarray]:
    """Index of the dimple whose lattice site is nearest each point, and the distance (mm).

    The index is -1 (distance inf) where the nearest site of the infinite lattice holds no
    dimple of the design; such a point lies inside no rim, since a rim (radius <= p/2) lies
    inside its site's hexagonal cell.
    """
    lat = design.lattice
    pts = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float)), axis=-1)
    ax = lat.nearest_site(pts)
    idx = lat.index_of(ax)
    d = pts - lat.position(ax)
    dist = np.where(idx >= 0, np.hypot(d[..., 0], d[..., 1]), np.inf)
    return idx, dist


def surface_height(design: Design, x, y, polarity: Polarity | None = None) -> np.ndarray:
    """Height z (mm, part coordinates) of the top surface at plan positions (x, y).

    The plate top is at ``base_thickness_mm``; a master's caps rise above it, a substrate's
    dimples sink below it by up to the sag.

    Examples
    --------
    >>> from substrate import preset
    >>> d = preset("1.0mm")
    >>> cx, cy = d.lattice.centers[0]
    >>> round(float(surface_height(d, cx, cy, Polarity.MASTER)) - d.base_thickness_mm, 6)
    0.157649
    """
    sign = Polarity.parse(polarity or design.polarity).sign
    _, rho = nearest_dimple(design, x, y)
    return design.base_thickness_mm + sign * design.cap.height(rho)


def to_part_frame(design: Design, polarity: Polarity, x, y):
    """Coordinates in a polarity's file frame -> part coordinates.

    Part coordinates are those of the substrate as used, face up: the frame of the mask,
    the fiducial list and the scan check. The master's files (STEP, STL, height maps,
    previews) are mirrored, x -> W - x, because a cast mirrors: the substrate moulded on the
    master and turned face up lies in part coordinates, its asymmetric marks reading right.
    """
    if polarity == Polarity.MASTER:
        return design.size_mm[0] - np.asarray(x, float), np.asarray(y, float)
    return np.asarray(x, float), np.asarray(y, float)


def file_height(design: Design, x, y, polarity: Polarity) -> np.ndarray:
    """Height at (x, y) of the polarity's file frame (mirrored for the master)."""
    px, py = to_part_frame(design, polarity, x, y)
    return surface_height(design, px, py, polarity)
