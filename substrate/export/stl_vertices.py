"""Where the STL's cap vertices go: on the sphere (``inscribed``, every facet inside it: the
mesh lies on average about 0.5 um inside a 1 um-tolerance sphere), or pushed out to a sphere
``delta`` larger so that the chordal error is centred on the true surface (``centred``: mean
signed deviation about 0, the largest either way within the tolerance), for use as an
inspection reference.

Rim vertices stay on the rim circle in both (they are shared with the land). The deviation
is the radial distance ``|p - c| - R`` from the sphere of centre ``c`` (positive outside),
averaged over the cap's facets by area with Dunavant's 7-point rule (exact to degree 5; the
deviation over a facet is nearly quadratic); its bounds are exact: outside at most the
largest vertex radius less R, inside at most R less the smallest distance from ``c`` to a
facet's plane.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np

__all__ = ["Placement", "PLACEMENTS", "PLACED", "deviation_stats", "centre_vertices"]

#: where the cap vertices go (the STL's ``--stl-vertices``)
Placement = Literal["inscribed", "centred"]
PLACEMENTS: tuple[Placement, ...] = get_args(Placement)
#: how a file's manifest entry says where its vertices are
PLACED = {"inscribed": "vertices on the sphere",
          "centred": "chordal error centred on the sphere (inspection reference)"}


def _dunavant7() -> tuple[np.ndarray, np.ndarray]:
    """Barycentric points and weights of Dunavant's degree-5 rule on a triangle."""
    a1, b1, w1 = 0.059715871789770, 0.470142064105115, 0.132394152788506
    a2, b2, w2 = 0.797426985353087, 0.101286507323456, 0.125939180544827
    pts = [(1 / 3, 1 / 3, 1 / 3)]
    for a, b in ((a1, b1), (a2, b2)):
        pts += [(a, b, b), (b, a, b), (b, b, a)]
    return np.array(pts), np.array([0.225] + [w1] * 3 + [w2] * 3)


def deviation_stats(vertices: np.ndarray, faces: np.ndarray, radius: float,
                    centre: np.ndarray) -> dict[str, float]:
    """Area-weighted mean and RMS of the signed radial deviation of the facets from the
    sphere (mm), and exact bounds on the largest outward and inward deviation."""
    tri = vertices[faces]  # (F, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    bary, wk = _dunavant7()
    pts = np.einsum("kj,fjx->fkx", bary, tri)  # (F, K, 3)
    dev = np.linalg.norm(pts - centre, axis=2) - radius
    fa = area / area.sum()
    mean = float(((dev * wk).sum(axis=1) * fa).sum())
    rms = float(np.sqrt(((dev**2 * wk).sum(axis=1) * fa).sum()))
    out = float(np.linalg.norm(vertices[np.unique(faces)] - centre, axis=1).max() - radius)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    plane = np.abs(np.einsum("fx,fx->f", tri[:, 0] - centre, n))
    inward = float(radius - plane.min())
    return {"mean_mm": mean, "rms_mm": rms, "max_outward_mm": max(out, 0.0),
            "max_inward_mm": max(inward, 0.0)}


def centre_vertices(vertices: np.ndarray, faces: np.ndarray, n_rim: int, radius: float,
                    centre: np.ndarray, iterations: int = 6) -> tuple[np.ndarray, float]:
    """Vertices with every non-rim vertex moved radially to ``radius + delta``, ``delta``
    chosen so that the area-weighted mean deviation is zero; returns them and ``delta``."""
    out = vertices.copy()
    d = out[n_rim:] - centre
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    delta = 0.0
    for _ in range(iterations):
        out[n_rim:] = centre + unit * (radius + delta)
        delta -= deviation_stats(out, faces, radius, centre)["mean_mm"]
    out[n_rim:] = centre + unit * (radius + delta)
    return out, delta
