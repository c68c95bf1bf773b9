"""A written file, as the build's manifest lists it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Artifact"]


@dataclass(frozen=True)
class Artifact:
    """A written file for the manifest: role, path, description, facts."""

    role: str
    path: Path
    description: str
    facts: dict[str, Any] = field(default_factory=dict)
