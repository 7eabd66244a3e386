"""Logged bandit feedback: :class:`BanditLog`, the one type every bandit estimator reads."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.specs import check_count

__all__ = ["BanditLog", "policy_rows"]

_FORMAT, _VERSION = "bellkit.BanditLog", 1


@dataclass(frozen=True, eq=False)
class BanditLog:
    """Logged bandit feedback (OBP's names), with the truth where it is known (synthetic data).

    Attributes:
        action: Logged actions ``(n,)`` in ``0..n_actions-1``.
        reward: Observed rewards ``(n,)``.
        pscore: ``pi_b(a_i | x_i)`` of the logged actions, in ``(0, 1]``.
        context: Contexts ``(n, d)`` (a ``(n,)`` column is one feature), or ``None``.
        n_actions: ``A`` (default: the largest logged action + 1, or ``action_dist``'s width).
        action_dist: The logging policy ``pi_b(. | x_i)`` ``(n, A)``, when known.
        expected_reward: ``q(x_i, a)`` ``(n, A)``, when known.

    Raises:
        ValueError: For a missing column, mismatched lengths, a non-finite reward or context, a
            propensity outside ``(0, 1]``, or an action out of range; the first bad row is named.
    """

    action: IntArray
    reward: FloatArray
    pscore: FloatArray
    context: FloatArray | None = None
    n_actions: int | None = None
    action_dist: FloatArray | None = None
    expected_reward: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("action", "reward", "pscore"):
            if getattr(self, name) is None:
                raise ValueError(f"logged data is missing the column {name!r}")
        a = np.asarray(self.action)
        r = np.asarray(self.reward, dtype=np.float64)
        p = np.asarray(self.pscore, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"action must be one-dimensional, got shape {a.shape}")
        n = a.shape[0]
        for name, arr in (("reward", r), ("pscore", p)):
            if arr.shape != (n,):
                raise ValueError(f"column {name!r} has shape {arr.shape}, expected ({n},) like 'action'")
        if n and (not np.issubdtype(a.dtype, np.integer) or a.min() < 0):
            raise ValueError("actions must be non-negative integers")
        bad = np.flatnonzero(~np.isfinite(r))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: reward {r[bad[0]]} is not finite")
        bad = np.flatnonzero(~((p > 0) & (p <= 1)))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: propensity {p[bad[0]]} is outside (0, 1]")
        a = a.astype(np.int64)
        A = self.n_actions
        if A is None:
            A = self.action_dist.shape[1] if self.action_dist is not None else int(a.max(initial=-1)) + 1
        A = check_count("n_actions", A)
        if n and a.max() >= A:
            row = int(np.argmax(a >= A))
            raise ValueError(f"row {row}: action {a[row]} is out of range 0..{A - 1}")
        X = None
        if self.context is not None:
            X = np.asarray(self.context, dtype=np.float64)
            if X.ndim == 1:
                X = X[:, None]
            if X.shape[0] != n:
                raise ValueError(f"context has {X.shape[0]} rows, action {n}")
            if X.ndim != 2 or not np.isfinite(X).all():
                raise ValueError(f"context must be a finite (n, d) array, got shape {X.shape}")
        for name in ("action_dist", "expected_reward"):
            value = getattr(self, name)
            if value is not None:
                arr = np.asarray(value, dtype=np.float64)
                if arr.shape != (n, A) or not np.isfinite(arr).all():
                    raise ValueError(f"{name} must be a finite ({n}, {A}) array, got shape {arr.shape}")
                object.__setattr__(self, name, arr)
        for name, v in (("action", a), ("reward", r), ("pscore", p), ("context", X), ("n_actions", A)):
            object.__setattr__(self, name, v)

    @property
    def n_rounds(self) -> int:
        """Number of logged rounds."""
        return int(self.action.size)

    def __len__(self) -> int:
        return self.n_rounds

    def __repr__(self) -> str:
        d = "-" if self.context is None else str(self.context.shape[1])
        return f"BanditLog(n_rounds={self.n_rounds}, n_actions={self.n_actions}, dim_context={d})"

    def truth(self, action_dist: Any) -> float:
        """``mean_i sum_a pi_e(a|x_i) q(x_i, a)``: the evaluation policy's value on these contexts.

        Raises:
            ValueError: Without ``expected_reward`` (real logs have no truth) or for a bad shape.
        """
        if self.expected_reward is None:
            raise ValueError("this log has no expected_reward, so the truth is unknown")
        pi = policy_rows(action_dist, self.n_rounds, int(self.n_actions or 0))
        return float(np.mean(np.sum(pi * self.expected_reward, axis=1)))

    @classmethod
    def from_any(cls, data: Any) -> BanditLog:
        """A :class:`BanditLog` from itself or a mapping with OBP's keys.

        Raises:
            ValueError: For anything else, or a mapping without ``action``, ``reward``, ``pscore``.
        """
        if isinstance(data, BanditLog):
            return data
        if isinstance(data, Mapping):
            missing = [k for k in ("action", "reward", "pscore") if data.get(k) is None]
            if missing:
                raise ValueError(f"logged data is missing {missing}; it needs action, reward and pscore")
            return cls(
                data["action"],
                data["reward"],
                data["pscore"],
                data.get("context"),
                data.get("n_actions"),
                data.get("action_dist"),
                data.get("expected_reward"),
            )
        raise ValueError(
            f"logged data must be a BanditLog or a mapping of columns, got {type(data).__name__}"
        )

    def save(self, path: str | Path) -> None:
        """Write a ``.npz`` (arrays only; loading never runs code).

        Raises:
            ValueError: For another suffix.
        """
        from bellkit._files import atomic_output

        p = Path(path)
        if p.suffix != ".npz":
            raise ValueError(f"a bandit log is saved as .npz, got {p.suffix!r}")
        cols = {
            k: getattr(self, k)
            for k in ("action", "reward", "pscore", "context", "action_dist", "expected_reward")
            if getattr(self, k) is not None
        }
        with atomic_output(p) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                format=np.array(_FORMAT),
                version=np.array(_VERSION),
                n_actions=np.array(self.n_actions),
                **cols,
            )

    @classmethod
    def load(cls, path: str | Path) -> BanditLog:
        """Read a log written by :meth:`save` (validated whole before it is returned).

        Raises:
            ValueError: For a malformed file or an invalid row.
        """
        from bellkit.mdp.io import read_npz

        data: dict[str, Any] = read_npz(Path(path), _FORMAT, _VERSION)
        try:
            return cls.from_any({**data, "n_actions": int(data["n_actions"])})
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None


def policy_rows(action_dist: Any, n: int, A: int, name: str = "action_dist") -> FloatArray:
    """The evaluation policy ``pi_e(. | x_i)`` as ``(n, A)`` probabilities (OBP's ``(n, A, 1)`` too).

    Raises:
        ValueError: For another shape, or the first row that is not a distribution over the actions.
    """
    pi = np.asarray(action_dist, dtype=np.float64)
    if pi.ndim == 3 and pi.shape[2] == 1:  # OBP's (n, A, 1)
        pi = pi[:, :, 0]
    if pi.shape != (n, A):
        raise ValueError(f"{name} must have shape ({n}, {A}) (rounds, actions), got {pi.shape}")
    # Row sums by a matrix-vector product (one fast pass; a NaN or an infinity makes its sum fail too).
    bad = ~(np.abs(pi @ np.ones(A) - 1.0) <= 1e-6)
    if bad.any() or pi.min() < 0:
        row = int(np.argmax(bad | (pi.min(axis=1) < 0)))
        raise ValueError(f"{name} row {row} is not a probability distribution over the {A} actions")
    return pi
