"""What every scan reader returns (:class:`Scan`) and the checks every scan then passes."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ...errors import ScanCorrupt

__all__ = ["Reader", "Scan", "finish"]


@dataclass(eq=False)
class Scan:
    """One line scan: positions ``x_mm`` (increasing) and heights ``z_um`` (finite)."""

    x_mm: np.ndarray
    z_um: np.ndarray
    format: str
    source: str
    tip_radius_um: float | None = None
    notes: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def points(self) -> int:
        return len(self.x_mm)

    @property
    def length_mm(self) -> float:
        return float(self.x_mm[-1] - self.x_mm[0]) if len(self.x_mm) > 1 else 0.0

    @property
    def step_mm(self) -> float:
        return float(np.median(np.diff(self.x_mm))) if len(self.x_mm) > 1 else 0.0

    @property
    def is_uniform(self) -> bool:
        d = np.diff(self.x_mm)
        return bool(len(d) and np.max(np.abs(d - np.median(d))) <= 1e-6 * abs(np.median(d)))


class Reader(Protocol):
    """One file format: a module with these three names (see ``READERS``)."""

    #: name of the format, for messages
    format: str

    def matches(self, path: Path, raw: bytes) -> bool:
        """Whether the file is in this format (the reader then owns every error it has)."""
        ...

    def read(self, path: Path, raw: bytes, **options: Any) -> Scan:
        """The file's line scan; ``ScanCorrupt`` when it is broken. Options that do not
        apply to the format are ignored."""
        ...


def finish(scan: Scan) -> Scan:
    """Drop undefined points, sort by x, and refuse a scan that is not a profile."""
    x, z = np.asarray(scan.x_mm, float), np.asarray(scan.z_um, float)
    ok = np.isfinite(x) & np.isfinite(z)
    if not ok.all():
        scan.notes.append(f"{int((~ok).sum())} undefined points (dropouts) left out")
        x, z = x[ok], z[ok]
    if len(x) < 3:
        raise ScanCorrupt(f"{scan.source}: only {len(x)} valid points; a line scan needs more")
    if np.any(np.diff(x) < 0):
        order = np.argsort(x, kind="stable")
        x, z = x[order], z[order]
        scan.notes.append("points sorted by x (the file ran backwards or re-entered)")
    if np.any(np.diff(x) == 0):
        raise ScanCorrupt(
            f"{scan.source}: repeated x positions; a profile must advance along x"
        )
    scan.x_mm, scan.z_um = x, z
    return scan
