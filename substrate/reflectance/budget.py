"""The memory a reflectance input may take: estimated from its header before anything of its
size is allocated, and refused in one line above the budget.

The budget is ``BUDGET_FRACTION`` of the machine's physical memory, and of
the address space left when the process runs under a limit (``ulimit -v``), or what
``SUBSTRATE_MEMORY_BUDGET`` (bytes) says; ``--allow-large`` (``allow_large=True``) lifts it.
"""

from __future__ import annotations

import os

from ..errors import ReflectanceError
from ..memory import memory_share

__all__ = ["BUDGET_FRACTION", "memory_budget", "check_memory"]

#: share of the physical memory one input may take
BUDGET_FRACTION = 0.4
#: the budget when the machine's memory cannot be read
_FALLBACK_BYTES = 4 << 30


def _budget() -> tuple[int, str]:
    """(bytes one reflectance input may take, what they are a share of)."""
    env = os.environ.get("SUBSTRATE_MEMORY_BUDGET", "")
    if env.isdigit() and len(env) < 20:
        return int(env), "SUBSTRATE_MEMORY_BUDGET"
    return memory_share(BUDGET_FRACTION, _FALLBACK_BYTES)


def memory_budget() -> int:
    """Bytes one reflectance input may take (module doc)."""
    return _budget()[0]


def check_memory(path, need: int, what: str, allow_large: bool = False) -> None:
    """Refuse ``need`` bytes for ``what`` of ``path`` above the budget, unless allowed."""
    budget, why = _budget()
    if need > budget and not allow_large:
        raise ReflectanceError(
            f"{path}: reading {what} needs about {need / 2**30:.1f} GiB of memory, above "
            f"the budget of {budget / 2**30:.1f} GiB ({why}); use a smaller capture or "
            "--allow-large")
