"""Which reader a reflectance file needs: a PTM (first line ``PTM_...``) or an ``.lp`` stack."""

from __future__ import annotations

import functools
from pathlib import Path

from ..errors import ReflectanceCorrupt, ReflectanceError
from .function import ReflectanceMap
from .lp import fit_lp, read_lp
from .ptm import read_ptm

__all__ = ["read_reflectance"]


def read_reflectance(path: str | Path) -> ReflectanceMap:
    """The grey reflectance functions of a PTM file or of an ``.lp`` image stack.

    The last few files read are kept (keyed by the size and modification time of the file
    and of every image an ``.lp`` names), so the checks before a build and the build itself
    read a capture once.
    """
    path = Path(path)
    if not path.is_file():
        raise ReflectanceError(f"reflectance={path}: no such file")
    with open(path, "rb") as fh:
        is_ptm = fh.read(4) == b"PTM_"
    files = [path]
    if not is_ptm and path.suffix.lower() == ".lp":
        files += [p for p, _ in read_lp(path)]
    stamp = tuple((str(p), p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else (str(p),)
                  for p in files)
    return _read(path, stamp)


@functools.lru_cache(maxsize=2)
def _read(path: Path, stamp: tuple) -> ReflectanceMap:
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head.startswith(b"PTM_"):
        return read_ptm(path).reflectance(path)
    if path.suffix.lower() == ".lp":
        return fit_lp(path)
    raise ReflectanceCorrupt(f"{path}: neither a PTM file (first line PTM_1.2) nor an .lp "
                             "light-position file (suffix .lp)")
