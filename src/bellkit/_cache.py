"""Where bellkit's libraries keep their caches, when the usual places cannot be written.

numba keeps compiled kernels (``cache=True``) beside the package, JAX keeps compiled programs
under ``~/.cache``, and matplotlib keeps its font list under ``~/.config``. Installed read-only
(a system site-packages, a container image) and run by a user without a writable home, each of
those places fails: numba refuses to compile (``no locator available``), matplotlib warns at every
start. This module picks one writable folder instead, once:

1. ``$BELLKIT_CACHE_DIR`` when set;
2. else ``$XDG_CACHE_HOME/bellkit``, or ``~/.cache/bellkit``;
3. else ``bellkit-UID`` in the temporary folder (created private, and used only when it is a
   real folder this user owns).

numba's cache moves there only when the package's own folder is not writable, matplotlib's only
when its default is not; a setting the user made (``NUMBA_CACHE_DIR``, ``MPLCONFIGDIR``) always
wins. When no folder at all can be written, numba's kernels compile without a cache (each process
compiles them again) and a note says so once on stderr.
"""

from __future__ import annotations

import functools
import os
import stat
import sys
import tempfile
from pathlib import Path

#: bellkit's installed package folder, where numba's in-tree cache (``__pycache__``) goes.
PACKAGE_DIR = Path(__file__).resolve().parent


def _writable_dir(path: Path) -> bool:
    """Whether ``path`` is (or can be made) a folder this process can write in."""
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:
        return False
    return path.is_dir() and os.access(path, os.W_OK | os.X_OK)


def _private_dir(path: Path) -> bool:
    """Whether ``path`` is a real folder owned by this user, creating it (mode 0700) when absent.

    A folder in the shared temporary folder is used only when nobody else could have planted it
    (no symlink, our own uid), so another user cannot read or poison the cache.
    """
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        info = path.lstat()
    except OSError:
        return False
    owner_ok = not hasattr(os, "getuid") or info.st_uid == os.getuid()
    return stat.S_ISDIR(info.st_mode) and owner_ok and os.access(path, os.W_OK | os.X_OK)


@functools.lru_cache(maxsize=1)
def cache_root() -> Path | None:
    """Bellkit's writable cache folder (see the module docstring), or ``None`` when there is none."""
    setting = os.environ.get("BELLKIT_CACHE_DIR")
    if setting:
        path = Path(setting).expanduser()
        return path if _writable_dir(path) else None
    xdg = os.environ.get("XDG_CACHE_HOME")
    try:
        home_cache = Path(xdg) if xdg else Path.home() / ".cache"
    except RuntimeError:  # no HOME and no password entry
        home_cache = None
    if home_cache is not None and _writable_dir(home_cache / "bellkit"):
        return home_cache / "bellkit"
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    fallback = Path(tempfile.gettempdir()) / f"bellkit-{uid}"
    return fallback if _private_dir(fallback) else None


def _in_tree_writable() -> bool:
    """Whether numba can write its cache beside bellkit's sources (``__pycache__`` folders)."""
    pycache = PACKAGE_DIR / "__pycache__"
    target = pycache if pycache.is_dir() else PACKAGE_DIR
    return os.access(target, os.W_OK | os.X_OK)


@functools.lru_cache(maxsize=1)
def numba_cache() -> bool:
    """Whether bellkit's kernels may use ``cache=True``; points numba at :func:`cache_root` if needed.

    Call it before the first ``@njit(cache=...)`` runs (the kernel modules pass its value).
    """
    if os.environ.get("NUMBA_CACHE_DIR") or _in_tree_writable():
        return True
    root = cache_root()
    if root is None:
        print(
            "bellkit: note: no writable folder for numba's cache (set BELLKIT_CACHE_DIR); "
            "kernels are compiled again in each process",
            file=sys.stderr,
        )
        return False
    folder = str(root / "numba")
    os.environ["NUMBA_CACHE_DIR"] = folder
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba was imported before bellkit: it has read its settings already
        config.CACHE_DIR = folder  # type: ignore[attr-defined]
    return True


def _matplotlib_default_writable() -> bool:
    xdg = os.environ.get("XDG_CONFIG_HOME")
    try:
        folder = (Path(xdg) if xdg else Path.home() / ".config") / "matplotlib"
    except RuntimeError:
        return False
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    return existing.is_dir() and os.access(existing, os.W_OK | os.X_OK)


def configure_matplotlib() -> None:
    """Give matplotlib a writable config folder when its default cannot be written (no MPLCONFIGDIR)."""
    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules or _matplotlib_default_writable():
        return
    root = cache_root()
    if root is not None and _writable_dir(root / "matplotlib"):
        os.environ["MPLCONFIGDIR"] = str(root / "matplotlib")
