"""Type aliases shared across bellkit."""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
IntArray: TypeAlias = npt.NDArray[np.int64]
BoolArray: TypeAlias = npt.NDArray[np.bool_]

#: Every public entry point that draws random numbers takes one of these.
Seed: TypeAlias = int | np.random.Generator | np.random.SeedSequence | None


def as_any(x: Any) -> Any:
    """Identity, typed ``Any`` (for values from untyped libraries)."""
    return x
