"""The manifest that indexes an output folder.

The manifest is written last, so a folder with a ``manifest.json`` has every file it lists
complete; an existing manifest is removed before anything else is written (see
:mod:`substrate.pipeline.outdir`), so an interrupted rebuild never leaves a stale index
pointing at half-replaced files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..io import atomic_write_text
from ..version import __version__
from .context import BuildContext
from .outdir import MANIFEST_NAME

__all__ = ["MANIFEST_NAME", "FRAMES", "tool_header", "manifest_dict", "write_manifest",
           "write_json_manifest"]

#: which file uses which coordinates (see substrate.model.surface.to_part_frame)
FRAMES = {
    "part": ("mm from the plate's lower-left corner, x right, y up, seen from above the "
             "substrate as used (face up): dimple centres, fiducials, mask artwork, "
             "reference profiles and the scan check use it"),
    "substrate": "part coordinates",
    "master": ("mirrored, x -> W - x: a cast mirrors, so the substrate moulded on this master "
               "and turned face up lies in part coordinates (master STEP, STL, height maps)"),
}


def tool_header() -> dict[str, Any]:
    """The ``tool`` entry every manifest starts with."""
    return {"tool": {"name": "substrate", "version": __version__}}


def manifest_dict(ctx: BuildContext) -> dict[str, Any]:
    return {
        **tool_header(),
        "design": ctx.design.to_dict(),
        "derived": ctx.design.derived(),
        "polarities": list(ctx.options.polarities),
        "stl_tolerance_um": ctx.options.stl_tolerance_mm * 1e3,
        "frames": FRAMES,
        **ctx.extra,
        "artifacts": dict(sorted(ctx.artifacts.items())),
    }


def write_json_manifest(out_dir: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as the folder's ``manifest.json`` (atomically)."""
    return atomic_write_text(Path(out_dir) / MANIFEST_NAME, json.dumps(data, indent=2) + "\n")


def write_manifest(ctx: BuildContext) -> Path:
    return write_json_manifest(ctx.out_dir, manifest_dict(ctx))
