"""What a CAD format is to a build: the one record a writer module declares so that the build
stages, the tiles, ``--formats``, its help text and the size guards all follow from
:data:`substrate.export.WRITERS` without naming the format.

A format module ends with ``FORMAT = CadFormat(...)``; adding it to ``WRITERS`` is the only
other line a new format needs (see ARCHITECTURE.md, "Where to add").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.design import Design
from ..model.polarity import Polarity

__all__ = ["CadFormat"]


def _nothing(*args: Any) -> dict[str, Any]:
    return {}


def _no_check(design: Design, options: Any) -> None:
    return None


@dataclass(frozen=True)
class CadFormat:
    """A per-polarity CAD file a build (and every tile) writes when ``--formats`` names it.

    ``options`` is the build's options (:class:`substrate.pipeline.BuildOptions` or a tile
    job): the callables read the attributes their format needs from it.
    """

    #: the ``--formats`` name; also the file suffix and the role ``<polarity>_<name>``
    name: str
    #: ``write(design, path, *, polarity, features, **kwargs) -> (path, meta)``; ``meta``
    #: goes into the file's manifest entry
    write: Callable[..., tuple[Path, dict[str, Any]]]
    #: ``(polarity, options) -> str``: the manifest description of the file
    describe: Callable[[str, Any], str]
    #: ``(design, polarity, options) -> str``: the progress line before it is written
    progress: Callable[[Design, str, Any], str]
    #: ``options -> kwargs`` of ``write`` beyond design, path, polarity and features
    kwargs: Callable[[Any], dict[str, Any]] = _nothing
    #: ``(design, options) -> None``: raise an OptionError the build must refuse up front
    check: Callable[[Design, Any], None] = _no_check
    #: ``(design, options) -> bytes`` of one polarity's file, before anything is built
    estimate_bytes: Callable[[Design, Any], float] | None = None
    #: the size cap of one file (bytes) unless ``--allow-large``; the help text names it
    max_bytes: float | None = None

    def role(self, polarity: Polarity) -> str:
        return f"{polarity}_{self.name}"

    def file_name(self, stem: str, polarity: Polarity) -> str:
        return f"{stem}_{polarity}.{self.name}"

    def write_for(self, design: Design, path: Path, polarity: Polarity, features: list,
                  options: Any) -> tuple[Path, dict[str, Any]]:
        """Write one polarity's file as the build's ``options`` ask."""
        return self.write(design, path, polarity=polarity, features=features,
                          **self.kwargs(options))
