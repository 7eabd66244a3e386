"""The grid of a sweep, its run keys and labels: what names a configuration and a run."""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from typing import Any

from bellkit import seeding
from bellkit._types import Seed

__all__ = ["canonical_config", "config_label", "expand_grid", "run_key", "spawn_seeds"]


def expand_grid(grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The configurations of a grid: the product of a ``{name: values}`` mapping, or a list as given.

    Raises:
        ValueError: For an empty grid or a value list that is empty or a bare string.
    """
    if isinstance(grid, Mapping):
        for name, values in grid.items():
            if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or len(values) == 0:
                raise ValueError(f"grid[{name!r}] must be a non-empty list of values, got {values!r}")
        names = list(grid)
        configs = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())]
    else:
        configs = [dict(c) for c in grid]
    if not configs:
        raise ValueError("the grid has no configurations")
    return configs


def spawn_seeds(n: int, root_seed: Seed = 0) -> list[int]:
    """``n`` run seeds: :func:`bellkit.seeding.spawn_seeds` of ``root_seed`` with 63 bits (for SQLite)."""
    return seeding.spawn_seeds(root_seed, n, bits=63)


def run_key(config: Mapping[str, Any], seed_index: int, seed: int) -> str:
    """A stable identity for a run: a hash of its config (canonical JSON), seed index and seed."""
    text = json.dumps([dict(config), int(seed_index), int(seed)], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def canonical_config(config: Mapping[str, Any]) -> str:
    """A config as canonical JSON (tuples and lists alike), as the store keeps it."""
    return json.dumps(dict(config), sort_keys=True, default=str)


def config_label(config: Mapping[str, Any]) -> str:
    """A short readable label: ``alpha=0.1, epsilon=0.3``."""
    return ", ".join(f"{k}={v}" for k, v in config.items()) or "(default)"
