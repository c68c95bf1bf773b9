"""``substrate build``: run the stages for one design and index what they wrote."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

from ..model.design import Design
from .context import BuildContext, no_progress
from .manifest import write_manifest
from .options import BuildOptions
from .outdir import claim_out_dir
from .stages import STAGES

log = logging.getLogger(__name__)

__all__ = ["build"]


def build(
    design: Design,
    out_dir: str | Path,
    options: BuildOptions | None = None,
    *,
    force: bool = False,
    progress: Callable[[str], None] = no_progress,
) -> BuildContext:
    """Build every stage for ``design`` into ``out_dir``; returns the context (manifest data).

    Every check runs before the first file is written.

    Examples
    --------
    >>> import substrate
    >>> ctx = substrate.build(substrate.preset("1.0mm"), "out/demo")  # doctest: +SKIP
    >>> ctx.artifacts["master_step"]["path"]  # doctest: +SKIP
    'reflectance-1.0mm_master.step'
    """
    options = options or BuildOptions()
    options.check(design)
    with claim_out_dir(out_dir, force=force, stem=design.name) as out:
        ctx = BuildContext(design=design, out_dir=out, options=options, progress=progress)
        for i, (name, fn) in enumerate(STAGES, 1):
            progress(f"stage {i}/{len(STAGES)}: {name}")
            t0 = time.perf_counter()
            fn(ctx)
            ctx.timings[name] = time.perf_counter() - t0
            log.info("stage %s: %.2f s", name, ctx.timings[name])
        write_manifest(ctx)
    return ctx
