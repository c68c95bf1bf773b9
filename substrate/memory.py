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
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None
    return total if total > 0 else None


def _vm_size() -> int:
    """This process's address space in use (``VmSize``), 0 if unknown."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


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
