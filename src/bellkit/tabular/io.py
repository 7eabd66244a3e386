"""Q-tables on disk: a documented ``.npz`` that bellkit and plain numpy both read (no pickle)."""

from __future__ import annotations

import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._files import atomic_output
from bellkit._types import FloatArray, IntArray
from bellkit.mdp.io import read_npz
from bellkit.tabular.parsing import spec_text
from bellkit.tabular.result import TabularResult

_FORMAT, _VERSION = "bellkit.QTable", 1

__all__ = ["QTable", "load_q_table", "save_q_table"]


@dataclass(frozen=True, eq=False)
class QTable:
    """A saved Q-table.

    Attributes:
        Q: ``(n_seeds, S, A)`` action values.
        policy: ``(n_seeds, S)`` greedy actions (ties to the lowest index).
        seeds: Integer seed of each run.
        env: Name of the env or model it was learned on.
        config: The learner's configuration, as plain JSON values.
    """

    Q: FloatArray
    policy: IntArray
    seeds: tuple[int, ...]
    env: str
    config: dict[str, Any]


def save_q_table(path: str | Path, result: TabularResult, env: str) -> None:
    """Write ``result``'s tables to ``path`` (fields documented in ``docs/file-formats.md``)."""
    # Plain values as they are; step sizes and exploration as their spec strings ("count:0.6"),
    # which parse back to the same objects (never a repr).
    config = {
        f.name: (v if isinstance(v, (int, float, str, type(None))) else spec_text(v))
        for f in fields(result.config)
        for v in [getattr(result.config, f.name)]
    }
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            format=np.array(_FORMAT),
            version=np.array(_VERSION),
            Q=result.Q_seeds,
            policy=result.policy.reshape(result.n_seeds, -1),
            seeds=np.array(result.seeds, dtype=np.uint64),
            env=np.array(env),
            config=np.array(json.dumps(config)),
        )


def load_q_table(path: str | Path) -> QTable:
    """Read a file written by :func:`save_q_table`; never executes code from the file.

    Raises:
        ValueError: If it is not a bellkit Q-table or a field is missing or malformed.
    """
    data = read_npz(path, _FORMAT, _VERSION)
    for key in ("Q", "policy", "seeds", "env", "config"):
        if key not in data:
            raise ValueError(f"{path}: missing field {key!r} in the saved Q-table")
    Q = np.asarray(data["Q"], dtype=np.float64)
    if Q.ndim != 3 or data["policy"].shape != Q.shape[:2]:
        raise ValueError(
            f"{path}: Q must be (n_seeds, S, A) and policy (n_seeds, S); "
            f"got {Q.shape} and {data['policy'].shape}"
        )
    try:
        config = json.loads(str(data["config"]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: field 'config' is not valid JSON: {exc}") from None
    return QTable(
        Q, data["policy"].astype(np.int64), tuple(int(s) for s in data["seeds"]), str(data["env"]), config
    )
