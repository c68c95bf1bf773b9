"""The build pipeline: options, the context the stages share, the stages, the manifest."""

from .builder import build
from .context import BuildContext
from .manifest import MANIFEST_NAME, manifest_dict, write_manifest
from .options import FORMATS, BuildOptions
from .outdir import claim_out_dir
from .stages import STAGES

__all__ = ["BuildContext", "BuildOptions", "FORMATS", "MANIFEST_NAME", "STAGES", "build",
           "claim_out_dir", "manifest_dict", "write_manifest"]
