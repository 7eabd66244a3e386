"""Strict JSON (RFC 8259) from bellkit's values: the CLI's ``--format json`` and the explorer's answers.

:func:`jsonable` turns numpy values into plain Python and non-finite floats into ``None``;
:func:`dumps` writes the result with ``allow_nan=False``, so NaN and infinities can never reach
the text.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable"]


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON data: non-finite floats become ``None``, numpy values plain Python."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON: {value!r}")


def dumps(value: Any, indent: int | None = None, separators: tuple[str, str] | None = None) -> str:
    """One strict JSON document of ``jsonable(value)``."""
    return json.dumps(jsonable(value), allow_nan=False, indent=indent, separators=separators)
