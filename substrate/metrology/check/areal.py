"""Areal maps checked in 3-D (placeholder while the module is written)."""

from __future__ import annotations

from typing import Any


def check_map(m: Any, design: Any, **kw: Any) -> Any:
    from ...errors import ScanCorrupt

    raise ScanCorrupt(f"{m.source}: areal maps are not checked yet")
