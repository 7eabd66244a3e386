"""How many bytes a request will need, and whether this machine has them, checked before allocating.

A model too big for memory is refused with one line naming the estimate and what is available,
not found out by a ``MemoryError`` (or the kernel's OOM killer) half-way through building it.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["available_bytes", "fmt_bytes", "model_bytes", "require_memory"]


def _cgroup_room() -> int | None:
    """Bytes left under this process's cgroup (v2) memory limit, if it has one."""
    with contextlib.suppress(OSError, ValueError):
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
            return max(int(limit) - used, 0)
    return None


def available_bytes() -> int:
    """Memory available to this process now: the kernel's MemAvailable, capped by a cgroup limit."""
    avail: int | None = None
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):  # pragma: no cover - not a POSIX system
            avail = 2**62
    room = _cgroup_room()
    return avail if room is None else min(avail, room)


def fmt_bytes(n: float) -> str:
    """``n`` bytes in words: ``1.5 GB``."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def model_bytes(n_states: int, n_actions: int, nnz: int) -> int:
    """Peak bytes to build a sparse model and plan on it.

    ``T``'s CSR arrays (8-byte probabilities, 4- or 8-byte indices, 8-byte row pointers), ``R``, and
    what a planner holds beside them (``Q`` and a few value vectors); Python ints, so no overflow.
    """
    pairs = int(n_states) * int(n_actions)
    index = 4 if n_states < 2**31 else 8
    model = int(nnz) * (8 + index) + (pairs + 1) * 8 + pairs * 8
    planning = 2 * pairs * 8 + 4 * int(n_states) * 8
    return model + planning


def require_memory(n_bytes: int, what: str) -> None:
    """Refuse ``what`` when it needs more than the memory available now.

    Raises:
        ValueError: Naming the estimate and what is available.
    """
    avail = available_bytes()
    if n_bytes > avail:
        raise ValueError(
            f"{what} needs about {fmt_bytes(n_bytes)} of memory; {fmt_bytes(avail)} is available"
        )
