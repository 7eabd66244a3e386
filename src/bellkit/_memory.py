"""How many bytes a request will need, and whether this machine has them, checked before allocating.

A model too big for memory is refused with one line naming the estimate and what is available,
not found out by a ``MemoryError`` (or the kernel's OOM killer) half-way through building it.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

__all__ = ["available_bytes", "fmt_bytes", "memory_limit", "model_bytes", "require_memory"]


def _read_int(path: Path) -> int | None:
    with contextlib.suppress(OSError, ValueError):
        text = path.read_text().strip()
        return None if text == "max" else int(text)
    return None


def _own_cgroups() -> list[tuple[str, str]]:
    """``(controllers, path)`` of each line of ``/proc/self/cgroup`` (``""`` controllers: cgroup v2)."""
    out = []
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            parts = line.split(":", 2)
            if len(parts) == 3:
                out.append((parts[1], parts[2]))
    return out


def _cgroup_rooms() -> list[tuple[int, str]]:
    """Bytes left under each memory limit of this process's cgroups (v2 and v1), with its name.

    cgroup v2: ``memory.max - memory.current`` in this process's own group and every group above
    it; cgroup v1 (many Docker hosts): ``memory.limit_in_bytes - memory.usage_in_bytes``.
    """
    rooms: list[tuple[int, str]] = []
    base = Path("/sys/fs/cgroup")
    for controllers, rel in _own_cgroups() or [("", "/")]:
        if controllers == "":
            folder = base / rel.lstrip("/")
            while True:
                limit, used = _read_int(folder / "memory.max"), _read_int(folder / "memory.current")
                if limit is not None and used is not None:
                    rooms.append((max(limit - used, 0), f"the cgroup limit of {fmt_bytes(limit)}"))
                if folder == base or base not in folder.parents:
                    break
                folder = folder.parent
        elif "memory" in controllers.split(","):
            for folder in (base / "memory" / rel.lstrip("/"), base / "memory"):
                limit = _read_int(folder / "memory.limit_in_bytes")
                used = _read_int(folder / "memory.usage_in_bytes")
                if limit is not None and used is not None and limit < 2**60:  # 2**63 - page: none set
                    rooms.append((max(limit - used, 0), f"the cgroup (v1) limit of {fmt_bytes(limit)}"))
                    break
    return rooms


def _address_space_room() -> tuple[int, str] | None:
    """Bytes of address space left under ``RLIMIT_AS`` (``ulimit -v``), if one is set."""
    try:
        import resource
    except ImportError:  # pragma: no cover - not a POSIX system
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    size = 0
    with contextlib.suppress(OSError, ValueError, IndexError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                size = int(line.split()[1]) * 1024
                break
    return max(soft - size, 0), f"the address-space limit (ulimit -v) of {fmt_bytes(soft)}"


def memory_limit() -> tuple[int, str]:
    """The smallest room this process has now, and what sets it.

    The smallest of the kernel's MemAvailable, every cgroup (v1 and v2) memory limit above this
    process, and the address-space limit (RLIMIT_AS).
    """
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
    rooms = [(avail, "available memory"), *_cgroup_rooms()]
    address = _address_space_room()
    if address is not None:
        rooms.append(address)
    return min(rooms, key=lambda room: room[0])


def available_bytes() -> int:
    """Memory this process can still allocate now (:func:`memory_limit`'s bytes)."""
    return memory_limit()[0]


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
    avail, limit = memory_limit()
    if n_bytes > avail:
        where = "" if limit == "available memory" else f" under {limit}"
        raise ValueError(
            f"{what} needs about {fmt_bytes(n_bytes)} of memory; {fmt_bytes(avail)} is available{where}"
        )
