"""A persistent cache of compiled XLA programs, so that a second run does not compile again.

XLA takes about a second per program on a small CPU; a DQN run compiles a handful. JAX can keep
compiled programs on disk (``jax_compilation_cache_dir``); bellkit turns that on for its deep
learners unless the user has configured it already, the way its tabular learner keeps numba's
cache. The directory is ``$BELLKIT_XLA_CACHE`` if set, else ``xla`` in bellkit's cache folder
(``~/.cache/bellkit/xla``; :func:`bellkit._cache.cache_root` says where it goes without a writable
home); ``BELLKIT_XLA_CACHE=off`` disables it, and so does having no writable folder at all. A
cached program is only reused for the same program, JAX version and machine, so results are
unchanged.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

from bellkit._cache import cache_root


def cache_dir() -> Path | None:
    """Where bellkit keeps compiled programs, or None when ``BELLKIT_XLA_CACHE=off``."""
    setting = os.environ.get("BELLKIT_XLA_CACHE", "")
    if setting.lower() in ("off", "0", "none", "false"):
        return None
    if setting:
        return Path(setting).expanduser()
    root = cache_root()
    return None if root is None else root / "xla"


def enable() -> None:
    """Point JAX's persistent compilation cache at :func:`cache_dir`, unless the user set one."""
    if getattr(jax.config, "jax_compilation_cache_dir", None):
        return
    path = cache_dir()
    if path is None:
        return
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # a read-only home: run without the cache
    jax.config.update("jax_compilation_cache_dir", str(path))  # type: ignore[no-untyped-call]
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # type: ignore[no-untyped-call]
