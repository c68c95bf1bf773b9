"""Which reader a reflectance file needs: a PTM (first line ``PTM_...``) or an ``.lp`` stack."""

from __future__ import annotations

from pathlib import Path

from ..errors import ReflectanceCorrupt, ReflectanceError
from .function import ReflectanceMap
from .lp import fit_lp
from .ptm import read_ptm

__all__ = ["read_reflectance"]


def read_reflectance(path: str | Path) -> ReflectanceMap:
    """The grey reflectance functions of a PTM file or of an ``.lp`` image stack."""
    path = Path(path)
    if not path.is_file():
        raise ReflectanceError(f"reflectance={path}: no such file")
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head.startswith(b"PTM_"):
        return read_ptm(path).reflectance(path)
    if path.suffix.lower() == ".lp":
        return fit_lp(path)
    raise ReflectanceCorrupt(f"{path}: neither a PTM file (first line PTM_1.2) nor an .lp "
                             "light-position file (suffix .lp)")
