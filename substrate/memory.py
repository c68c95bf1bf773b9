"""How much memory one input may take: a share of the machine's memory, and of the address
space left when the process runs under a limit (``ulimit -v``), whichever is less. The scan
budget (:mod:`substrate.metrology.scan.budget`) and the reflectance budget
(:mod:`substrate.reflectance.budget`) are such shares.
"""

from __future__ import annotations

import os

__all__ = ["machine_memory", "memory_share"]


def machine_memory() -> int | None:
    """The machine's physical memory in bytes (``MemTotal``, else ``os.sysconf``), or None."""
    total = _proc_bytes("/proc/meminfo", "MemTotal:")
    if total is not None:
        return total
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None
    return total if total > 0 else None


def _vm_size() -> int:
    """This process's address space in use (``VmSize``), 0 if unknown."""
    return _proc_bytes("/proc/self/status", "VmSize:") or 0


def _proc_bytes(path: str, key: str) -> int | None:
    """The kB figure on the ``key`` line of a /proc file, in bytes; None if unreadable."""
    try:
        with open(path, encoding="ascii") as fh:
            for line in fh:
                if line.startswith(key):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def memory_share(fraction: float, fallback_bytes: int) -> tuple[int, str]:
    """(``fraction`` of the machine's memory, or of the address space left under the
    process's limit where that is less; what it is a share of). ``fallback_bytes`` stands
    for the machine's share where its memory cannot be read."""
    total = machine_memory()
    out = int(total * fraction) if total else fallback_bytes
    what = f"{fraction:.0%} of this machine's memory"
    try:
        import resource

        soft, unlimited = resource.getrlimit(resource.RLIMIT_AS)[0], resource.RLIM_INFINITY
    except (ImportError, OSError, ValueError):
        soft = unlimited = -1
    if soft != unlimited:
        room = int(max(soft - _vm_size(), 0) * fraction)
        if room < out:
            out, what = room, f"{fraction:.0%} of the address space left under the process's limit"
    return out, what
