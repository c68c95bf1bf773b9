"""The naive CadQuery route that ``bench_cad.py`` compares the project's exporters with.

One boolean of the plate with a compound of all spheres, then OCC's own STEP and STL
writers, exactly as a CadQuery user would write it::

    plate = cq.Workplane().box(W, H, t, centered=False)
    part = plate.pushPoints(centres_xyz).sphere(R, clean=False)  # one fuse: plate + compound
    part = part.clean()                                          # CadQuery's default clean
    cq.exporters.export(part, "x.step")
    BRepMesh_IncrementalMesh(shape, 1e-3, False, 0.5, True)      # absolute 1 um, in parallel
    StlAPI_Writer (binary).Write(shape, "x.stl")

Each sphere's centre is at ``z = t + sag - R``, so the part of it above the plate top is
the cap (master polarity). ``cq.exporters.export(..., tolerance=1e-3)`` would be relative
to the edge size, not an absolute 1 um, hence the explicit mesher call.

This module is not part of the library: it is imported by the benchmark's worker process
only (``import cadquery`` costs 1 to 2 s and about 480 MB, kept out of the measured runs).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from substrate.model.design import Design

__all__ = ["naive_route"]

#: OCC mesher: absolute linear deflection (mm), angular deflection (rad)
LINEAR_DEFLECTION_MM = 1e-3
ANGULAR_DEFLECTION_RAD = 0.5


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def naive_route(design: Design, workdir: str | Path, *, keep: bool = False) -> dict:
    """Build the master with one CadQuery boolean and export STEP and STL at 1 um.

    Parameters
    ----------
    design : Design
        Its lattice centres, cap and plate are used; fiducials and pin holes are not built.
    workdir : path
        Folder for ``naive.step`` and ``naive.stl`` (deleted afterwards unless ``keep``).

    Returns
    -------
    dict
        Wall and CPU seconds of each step (``boolean``, ``clean``, ``step_write``, ``mesh``,
        ``stl_write``), file sizes, solid and face counts, triangle count.
    """
    import cadquery as cq
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.StlAPI import StlAPI_Writer

    workdir = Path(workdir)
    cap = design.cap
    w_mm, h_mm = design.size_mm
    t_mm = design.base_thickness_mm
    z_centre = t_mm + cap.sag_mm - cap.radius_mm
    pts = [(float(x), float(y), z_centre) for x, y in design.lattice.centers]
    res: dict = {"caps": len(pts), "wall_s": {}, "cpu_s": {}}

    def rec(name, fn):
        out, wall, cpu = _timed(fn)
        res["wall_s"][name] = wall
        res["cpu_s"][name] = cpu
        return out

    plate = cq.Workplane().box(w_mm, h_mm, t_mm, centered=False)
    part = rec("boolean", lambda: plate.pushPoints(pts).sphere(cap.radius_mm, clean=False))
    part = rec("clean", lambda: part.clean())
    shape = part.val()
    res["solids"] = len(shape.Solids())
    res["faces"] = len(shape.Faces())

    step_path = workdir / "naive.step"
    rec("step_write", lambda: cq.exporters.export(part, str(step_path)))
    res["step_bytes"] = step_path.stat().st_size

    stl_path = workdir / "naive.stl"
    rec("mesh", lambda: BRepMesh_IncrementalMesh(
        shape.wrapped, LINEAR_DEFLECTION_MM, False, ANGULAR_DEFLECTION_RAD, True))

    def write_stl():
        w = StlAPI_Writer()
        w.ASCIIMode = False  # binary, like the project's writer
        if not w.Write(shape.wrapped, str(stl_path)):
            raise RuntimeError("StlAPI_Writer failed")

    rec("stl_write", write_stl)
    res["stl_bytes"] = stl_path.stat().st_size
    res["triangles"] = (res["stl_bytes"] - 84) // 50
    if not keep:
        for p in (step_path, stl_path):
            os.unlink(p)
    w = res["wall_s"]
    res["step_route_s"] = w["boolean"] + w["clean"] + w["step_write"]
    res["stl_route_s"] = w["boolean"] + w["clean"] + w["mesh"] + w["stl_write"]
    return res
