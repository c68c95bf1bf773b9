"""The memory a scan file may take to read, estimated before it is read.

Reading a file costs a multiple of what it holds: the bytes, the decoded text, the parsed
numbers, the heights as doubles. The estimate (:func:`estimate_bytes`) is that multiple of
the file's size, or for a ZIP container (x3p, ...) of its members' inflated sizes as the
archive's directory states them (a 1.75 MB x3p may inflate to gigabytes). A file whose
estimate is over the budget is refused in one line before it is read; the budget is
:data:`MEMORY_FRACTION` of the machine's memory, and of the address space left when the
process runs under a limit (``ulimit -v``). ``substrate check --allow-large`` lifts it.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from ...errors import ScanError
from ...memory import memory_share

__all__ = ["MEMORY_FRACTION", "TEXT_FACTOR", "STREAMED_FACTOR", "BINARY_FACTOR", "INFLATED_FACTOR",
           "POINT_BYTES", "allow_large", "budget_bytes", "check_grid", "check_memory",
           "estimate_bytes"]

#: share of the machine's memory (and of the address space left) a scan may take
MEMORY_FRACTION = 0.5
#: peak memory of reading a text scan, per byte of the file (bytes, text, numbers, columns)
TEXT_FACTOR = 6.0
#: per byte of a text table read in chunks (the columns, their scaled copies), and the
#: chunk's own working memory (bytes; bench/bench_text_read.py: 1.6 x a 107 MB file)
STREAMED_FACTOR, STREAMED_CHUNK_BYTES = 2.5, 128 << 20
#: per byte of a binary file (the bytes, the heights as read, as doubles, NaN-filled)
BINARY_FACTOR = 5.0
#: per inflated byte of a ZIP container's members (the member read whole, then as doubles)
INFLATED_FACTOR = 4.0
#: bytes per point of a grid a header announces (as read, as doubles, NaN-filled, scaled)
POINT_BYTES = 32
#: most members of a ZIP container looked at
_MAX_MEMBERS = 10_000

_STATE = {"allow_large": False}


def allow_large(on: bool = True) -> None:
    """Lift (or restore) the budget: the caller knows the machine has the room."""
    _STATE["allow_large"] = bool(on)


def budget_bytes() -> tuple[int, str]:
    """(the budget in bytes, what it is a share of); 4 GB where the machine's memory cannot
    be read."""
    return memory_share(MEMORY_FRACTION, int((8 << 30) * MEMORY_FRACTION))


def _inflated(path: Path) -> int | None:
    """The members' inflated sizes, as the ZIP directory states them; None if unreadable."""
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (OSError, zipfile.BadZipFile, ValueError, EOFError):
        return None
    if len(infos) > _MAX_MEMBERS:
        raise ScanError(f"{path}: a ZIP container of {len(infos):,} members is not a scan "
                        f"file (at most {_MAX_MEMBERS:,})")
    return sum(max(i.file_size, 0) for i in infos)


def estimate_bytes(path: Path, head: bytes, size: int, *, text: bool,
                   streamed: bool = False) -> tuple[int, str]:
    """(peak memory to read the file, in bytes; what the estimate is based on);
    ``streamed``: a text table the reader parses in chunks."""
    if head.startswith(b"PK\x03\x04"):
        inflated = _inflated(path)
        if inflated is not None:
            return (int(size + INFLATED_FACTOR * inflated),
                    f"its ZIP members inflate to {_gb(inflated)}")
    if streamed:
        return (int(STREAMED_FACTOR * size + STREAMED_CHUNK_BYTES),
                f"a text table of {_gb(size)} read in chunks")
    factor = TEXT_FACTOR if text else BINARY_FACTOR
    return int(factor * size), f"{'text' if text else 'binary data'} of {_gb(size)}"


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e8 else f"{n / 1e6:.3g} MB"


def check_memory(path: Path, head: bytes, size: int, *, text: bool,
                 streamed: bool = False) -> None:
    """Refuse, in one line, a file whose reading would take more than the budget."""
    if _STATE["allow_large"]:
        return
    need, why = estimate_bytes(path, head, size, text=text, streamed=streamed)
    budget, what = budget_bytes()
    if need > budget:
        raise ScanError(f"{path}: reading it would take about {_gb(need)} of memory ({why}), "
                        f"over the budget of {_gb(budget)} ({what}); pass --allow-large "
                        "if the machine has the room")


def check_grid(path: Path, shape: tuple[int, ...], shown_path: str) -> None:
    """Refuse, before the reader allocates it, a grid whose header announces more points
    than the budget holds (a header's sizes are numbers from the file: bounded here)."""
    n = 1
    for k in shape:
        if not isinstance(k, int) or k < 0:
            raise ScanError(f"{shown_path}: the header gives a grid of {shape!r} points")
        n *= k
    if _STATE["allow_large"]:
        return
    need = n * POINT_BYTES
    budget, what = budget_bytes()
    if need > budget:
        raise ScanError(f"{shown_path}: its header announces a grid of "
                        f"{' x '.join(map(str, shape))} points, about {_gb(need)} to read, over "
                        f"the budget of {_gb(budget)} ({what}); pass --allow-large if the "
                        "machine has the room")
