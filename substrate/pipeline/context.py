"""The state one build carries from stage to stage."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io import sha256_file
from ..model.design import Design
from .options import BuildOptions

__all__ = ["BuildContext", "artifact_entry", "no_progress"]


def no_progress(msg: str) -> None:
    """The default progress callback: says nothing."""


def artifact_entry(out_dir: Path, path: Path, description: str, **meta: Any) -> dict[str, Any]:
    """The manifest entry of a written file: its path in ``out_dir``, sha256, size, facts."""
    path = Path(path)
    entry = {
        "path": path.relative_to(out_dir).as_posix(),
        "sha256": sha256_file(path),
        "bytes": path.stat().st_size,
        "description": description,
    }
    entry.update(meta)
    return entry


@dataclass
class BuildContext:
    """A design, its output folder and options, and what the stages have written so far."""

    design: Design
    out_dir: Path
    options: BuildOptions = field(default_factory=BuildOptions)
    #: manifest role -> entry (path, sha256, bytes, description, facts)
    artifacts: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: more top-level manifest keys
    extra: dict[str, Any] = field(default_factory=dict)
    progress: Callable[[str], None] = no_progress
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def stem(self) -> str:
        return self.design.name

    @property
    def polarities(self) -> tuple[str, ...]:
        return self.options.polarities

    def path(self, name: str) -> Path:
        return self.out_dir / name

    def add(self, role: str, path: Path, description: str, **meta: Any) -> None:
        """Register a written file under a manifest role."""
        if role in self.artifacts:
            raise RuntimeError(f"manifest role {role!r} written twice")
        self.artifacts[role] = artifact_entry(self.out_dir, path, description, **meta)
