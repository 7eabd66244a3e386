"""A POMDP policy as alpha-vectors, with the bounds its solver proved.

A value function over beliefs that is piecewise linear and convex is ``V(b) = max_k alpha_k . b``;
each vector carries the action whose value it is, so the policy acts ``argmax``'s action (Sondik
1971; Kaelbling, Littman and Cassandra 1998).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from html import escape
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.choice import greedy

__all__ = ["AlphaVectorPolicy"]

POLICY_FORMAT = "bellkit.AlphaVectorPolicy"
POLICY_FORMAT_VERSION = 1


@dataclass(frozen=True)
class AlphaVectorPolicy:
    """``V(b) = max_k vectors[k] . b``, acting ``actions[argmax_k]``.

    Attributes:
        vectors: ``(K, S)`` alpha-vectors.
        actions: ``(K,)`` the action of each vector.
        method: The solver that made them (``"incremental-pruning"``, ``"qmdp"``, ...).
        lower: A proven lower bound on ``V*(b0)`` (``-inf`` where the solver proves none).
        upper: A proven upper bound on ``V*(b0)`` (``inf`` where the solver proves none).
        iterations: The solver's epochs or sweeps.
        converged: Whether the solver met its stopping rule (rather than a limit).
        bound: ``sup_b |V(b) - V*(b)|`` proven at the end (``inf`` where none is).
        log: The solver's progress rows ``(iteration, seconds, lower, upper, vectors)``.
    """

    vectors: FloatArray
    actions: IntArray
    method: str
    lower: float = -np.inf
    upper: float = np.inf
    iterations: int = 0
    converged: bool = True
    bound: float = np.inf
    log: tuple[tuple[float, ...], ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        vectors = np.atleast_2d(np.asarray(self.vectors, dtype=np.float64))
        actions = np.asarray(self.actions, dtype=np.int64).reshape(-1)
        if vectors.shape[0] != actions.shape[0] or vectors.shape[0] == 0:
            raise ValueError(
                f"{vectors.shape[0]} vectors and {actions.shape[0]} actions: one action per vector"
            )
        vectors.flags.writeable = False
        actions.flags.writeable = False
        object.__setattr__(self, "vectors", vectors)
        object.__setattr__(self, "actions", actions)

    @property
    def n_vectors(self) -> int:
        """How many alpha-vectors."""
        return int(self.vectors.shape[0])

    @property
    def gap(self) -> float:
        """``upper - lower`` at the initial belief: what the solver proved, not what it hopes."""
        return float(self.upper - self.lower)

    def values(self, beliefs: Any) -> FloatArray:
        """``V(b)`` for each row of ``beliefs`` ``(n, S)``."""
        B = np.atleast_2d(np.asarray(beliefs, dtype=np.float64))
        return np.asarray((B @ self.vectors.T).max(axis=1))

    def value(self, belief: Any) -> float:
        """``V(b) = max_k alpha_k . b``."""
        return float(self.values(belief)[0])

    def best(self, belief: Any) -> int:
        """The index of the maximising vector (ties to the lowest index)."""
        return int(greedy((np.asarray(belief, dtype=np.float64) @ self.vectors.T)[None, :])[0])

    def actions_for(self, beliefs: Any) -> IntArray:
        """The action at each row of ``beliefs`` ``(n, S)`` (ties to the lowest vector index)."""
        B = np.atleast_2d(np.asarray(beliefs, dtype=np.float64))
        return np.asarray(self.actions[greedy(B @ self.vectors.T)])

    def action(self, belief: Any) -> int:
        """The action of the maximising vector at ``belief``."""
        return int(self.actions[self.best(belief)])

    def save(self, path: str | Path) -> None:
        """Write the vectors, actions and bounds to ``.npz`` (no pickle; the log is not kept)."""
        from bellkit.mdp.io import write_npz

        write_npz(
            path,
            {
                "format": np.array(POLICY_FORMAT),
                "version": np.array(POLICY_FORMAT_VERSION),
                "vectors": self.vectors,
                "actions": self.actions,
                "method": np.array(self.method),
                "bounds": np.array([self.lower, self.upper, self.bound]),
                "iterations": np.array(self.iterations),
                "converged": np.array(self.converged),
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> AlphaVectorPolicy:
        """Read a policy written by :meth:`save`; never executes code from the file."""
        from bellkit.mdp.io import read_npz

        data = read_npz(path, POLICY_FORMAT, POLICY_FORMAT_VERSION)
        missing = [k for k in ("vectors", "actions", "method", "bounds") if k not in data]
        if missing:
            raise ValueError(f"{path}: missing field {missing[0]!r} in the saved AlphaVectorPolicy")
        lower, upper, bound = (float(x) for x in data["bounds"])
        return cls(
            data["vectors"], data["actions"], str(data["method"]), lower=lower, upper=upper, bound=bound,
            iterations=int(data.get("iterations", np.array(0))), converged=bool(data.get("converged", True)),
        )  # fmt: skip

    def __repr__(self) -> str:
        return (
            f"AlphaVectorPolicy({self.method}: {self.n_vectors} vectors, V*(b0) in "
            f"[{self.lower:.6g}, {self.upper:.6g}], {self.iterations} iterations)"
        )

    def _repr_html_(self) -> str:
        """A card: the solver, the proven bounds, and the vectors by action (each vector, for few states)."""
        from bellkit._display import card, num, table

        facts = [
            ("solver", escape(self.method)),
            ("V*(b0) in", f"[{num(self.lower)}, {num(self.upper)}]"),
            ("gap", num(self.gap)),
            ("vectors", f"{self.n_vectors:,}"),
            ("iterations", f"{self.iterations:,}" + ("" if self.converged else " (stopped at a limit)")),
        ]
        acts, counts = np.unique(self.actions, return_counts=True)
        parts = [
            table(
                ["action", "vectors"],
                [[str(int(a)), f"{int(c):,}"] for a, c in zip(acts, counts, strict=True)],
            )
        ]
        S = self.vectors.shape[1]
        if S <= 8:
            rows = [
                [str(int(a)), *(num(x) for x in v)] for v, a in zip(self.vectors, self.actions, strict=True)
            ]
            parts.append(
                table(["action", *(f"s{s}" for s in range(S))], rows, "the vectors", total=len(rows))
            )
        return card("AlphaVectorPolicy", facts, *parts)
