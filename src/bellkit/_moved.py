"""Old import paths that work for one release after a move, each with a ``DeprecationWarning``.

A module that lost its contents keeps a module-level ``__getattr__`` made by :func:`forward`: each
name it used to hold is fetched from its new home, with a warning naming that home; a retired name
raises ``AttributeError`` saying what replaces it. ``CHANGELOG.md`` lists every move.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["forward"]

REMOVED_IN = "0.3.0"


def forward(
    old: str, moved: Mapping[str, str], retired: Mapping[str, str] | None = None, stacklevel: int = 2
) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``old`` that forwards ``moved`` names and explains ``retired`` ones.

    Args:
        old: The old module's name (``__name__``).
        moved: ``name -> "new.module"`` or ``"new.module:new_name"`` where the name changed.
        retired: ``name -> what to use instead``.
        stacklevel: Of the warning: 2 names the line that used the old name, when the module's
            ``__getattr__`` is the returned function itself (3 when it is called from another).
    """
    retired = dict(retired or {})

    def module_getattr(name: str) -> Any:
        if name in moved:
            home, _, new_name = moved[name].partition(":")
            new_name = new_name or name
            warnings.warn(
                f"{old}.{name} has moved to {home}.{new_name}; the old path goes in bellkit {REMOVED_IN}",
                DeprecationWarning,
                stacklevel=stacklevel,
            )
            return getattr(importlib.import_module(home), new_name)
        if name in retired:
            raise AttributeError(f"{old}.{name} was retired in bellkit 0.2.0: {retired[name]}")
        raise AttributeError(f"module {old!r} has no attribute {name!r}")

    return module_getattr
