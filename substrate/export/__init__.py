"""Writers: one module per output format.

Every writer in :data:`WRITERS` has one signature,
``write(design, path, *, polarity, **options) -> (path, meta)``: it writes ``path``
atomically (temporary file, then rename) and returns facts for the manifest. Writers of
other artefacts (reference profiles, the mask template, previews, the spec sheet) live beside
them; the build stages in :mod:`substrate.pipeline.stages` call them all.
"""

from .gds_levels import write_grayscale_gds
from .gridsag import write_sag_xyz, write_zemax_grid_sag
from .heightmap import write_heightmap_png
from .step import write_step
from .stl import write_stl

#: format name -> writer, ``(design, path, *, polarity, **options) -> (path, meta)``
WRITERS = {
    "step": write_step,
    "stl": write_stl,
    "heightmap_png": write_heightmap_png,
    "zemax_grid_sag": write_zemax_grid_sag,
    "sag_xyz": write_sag_xyz,
    "grayscale_gds": write_grayscale_gds,
}

__all__ = ["WRITERS", "write_grayscale_gds", "write_heightmap_png", "write_sag_xyz",
           "write_step", "write_stl", "write_zemax_grid_sag"]
