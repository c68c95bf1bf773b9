"""The part as an object of the user's own tools: a CadQuery ``Workplane``, a ``trimesh.Trimesh``.

Nothing here models the surface a second time; each object is what a writer writes:

- :func:`to_cadquery` holds the STEP writer's B-rep. :mod:`substrate.export.step` writes the
  Part-21 text straight from the lattice and never holds an OCC shape, so that text
  (:func:`~substrate.export.step.step_text_blocks`, the bytes of the ``.step`` file) is read
  into OCC in memory, from a byte buffer (``STEPControl_Reader.ReadStream``, no temporary
  file): the same faces, edges and exact surfaces (one sphere per cap) as the file.
- :func:`to_trimesh` holds the STL writer's mesh (:func:`~substrate.export.stl.stl_records`):
  the same triangles in the same order with the same float32 coordinates, its vertices
  merged where their bits are equal (the mesher shares rim vertices bit for bit, so no
  merging tolerance is needed and the mesh is watertight).

Both use the writers' frame: the substrate in part coordinates (plate corner at the origin,
bottom at z = 0, top at z = ``base_thickness_mm``); the master mirrored (x -> W - x), as a
cast mirrors. CadQuery, OCP and trimesh are imported on call.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ExportError
from ..model.design import Design
from ..model.polarity import Polarity
from .features import Feature
from .step import step_text_blocks
from .stl import stl_records
from .stl_vertices import Placement

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    import cadquery
    import trimesh

__all__ = ["to_cadquery", "to_trimesh"]


def to_cadquery(design: Design, *, polarity: Polarity | None = None,
                features: list[Feature] | None = None) -> cadquery.Workplane:
    """A CadQuery ``Workplane`` holding the part as one valid closed solid (mm).

    The solid is the STEP writer's B-rep, read from the STEP text in memory (no file is
    written). ``polarity`` is ``master`` or ``substrate`` (default: the design's own);
    ``features`` (fiducial marks, pin holes, in part coordinates) default to the design's,
    as in :func:`~substrate.export.step.write_step`. OCC's STEP reader is the cost:
    about 10 ms per cap (the 1,817 caps of the 1.0mm preset: 25 s, against 0.5 s for the
    text), so seconds for a coupon and many minutes for a sheet.
    ``docs/cadquery.md`` adds mounting holes to it and exports the STEP.
    """
    import cadquery as cq
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    pol = Polarity.parse(polarity or design.polarity)
    text = "".join(step_text_blocks(design, pol, features=features)).encode("ascii")
    reader = STEPControl_Reader()
    if reader.ReadStream(f"{design.name}_{pol}.step", io.BytesIO(text)) != IFSelect_RetDone:
        raise ExportError(f"OCC could not read the STEP of {design.name} ({pol})")
    reader.TransferRoots()
    solids = cq.Shape.cast(reader.OneShape()).Solids()
    if len(solids) != 1:  # pragma: no cover - the writer writes one MANIFOLD_SOLID_BREP
        raise ExportError(f"the STEP of {design.name} ({pol}) holds {len(solids)} solids, not 1")
    return cq.Workplane("XY").add(solids[0])


def to_trimesh(design: Design, *, polarity: Polarity | None = None, tolerance_mm: float = 1e-3,
               features: list[Feature] | None = None,
               vertices: Placement = "inscribed") -> trimesh.Trimesh:
    """A watertight ``trimesh.Trimesh`` of the part (mm): the STL writer's mesh, no file.

    ``tolerance_mm`` is the chordal tolerance the STL writer guarantees (default 1 um, as
    :func:`~substrate.export.stl.write_stl`); ``vertices`` cap vertices on the sphere
    (``inscribed``) or centring the error on it (``centred``). The bound the mesh meets is
    in ``mesh.metadata["deviation_bound_mm"]``.
    """
    import trimesh

    pol = Polarity.parse(polarity or design.polarity)
    records, bound = stl_records(design, polarity=pol, tolerance_mm=tolerance_mm,
                                 features=features, vertices=vertices)
    unique, index = _merge_equal(records["v"].reshape(-1, 3))
    mesh = trimesh.Trimesh(vertices=unique.astype(np.float64), faces=index.reshape(-1, 3),
                           process=False)
    mesh.metadata.update(name=f"{design.name}_{pol}", polarity=pol, units="mm",
                         chordal_tolerance_mm=tolerance_mm, deviation_bound_mm=bound)
    return mesh


def _merge_equal(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of (K, 3) float32 ``corners`` and each corner's row among them.

    Equal coordinates are one vertex, with no tolerance: the mesher computes a shared
    vertex once, so its copies have the same bits. Rows are sorted by their bits (adding
    +0.0 first turns -0.0 into 0.0), 5x faster than ``numpy.unique(axis=0)``.
    """
    bits = np.ascontiguousarray(corners + np.float32(0.0)).view(np.uint32)
    order = np.lexsort((bits[:, 2], bits[:, 1], bits[:, 0]))
    ordered = bits[order]
    first = np.empty(len(ordered), bool)
    first[:1] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=first[1:])
    index = np.empty(len(ordered), np.int64)
    index[order] = np.cumsum(first) - 1
    return corners[order[first]], index
