"""Writers: one module per output format.

:data:`WRITERS` is the registry of the CAD formats, the files a build writes once per
polarity when ``--formats`` names them. Each module declares its
:class:`~substrate.export.formats.CadFormat` (writer, file name, manifest description,
options, size guard) as ``FORMAT``; the build stages, the tiles, ``--formats`` and its help
all read this registry, so a new CAD format is its module plus one line here. Every writer
has one signature, ``write(design, path, *, polarity, **options) -> (path, meta)``: it
writes ``path`` atomically (temporary file, then rename) and returns facts for the
manifest. Writers of the other artefacts (height map, sag tables, grayscale GDSII,
reference profiles, the mask template, previews, the spec sheet) live beside them, each
called by its own stage in :mod:`substrate.pipeline.stages`.
"""

from . import step, stl
from .formats import CadFormat
from .gds_levels import write_grayscale_gds
from .gridsag import write_sag_xyz, write_zemax_grid_sag
from .heightmap import write_heightmap_png
from .step import write_step
from .stl import write_stl

#: ``--formats`` name -> :class:`CadFormat`, in the order a build writes them (one line each)
WRITERS: dict[str, CadFormat] = {f.name: f for f in (
    step.FORMAT,
    stl.FORMAT,
)}

__all__ = ["WRITERS", "CadFormat", "write_grayscale_gds", "write_heightmap_png",
           "write_sag_xyz", "write_step", "write_stl", "write_zemax_grid_sag"]
