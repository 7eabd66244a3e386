"""Off-policy evaluation of logged bandit data: IPS, self-normalised IPS, doubly robust.

A log records, for each round, the context, the action the logging policy took, its reward and
the logging propensity ``mu(a_i | x_i)``. Given the target policy's probabilities, each estimator
returns the estimated value and a 95% interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray

__all__ = ["Estimate", "LoggedBandit", "doubly_robust", "ips", "snips"]

_Z = 1.959963984540054


@dataclass(frozen=True, eq=False)
class LoggedBandit:
    """Logged bandit feedback.

    Attributes:
        actions: Logged actions ``(n,)``.
        rewards: Observed rewards ``(n,)``.
        propensities: ``mu(a_i | x_i)`` of the logged actions, in ``(0, 1]``.
        contexts: Optional contexts ``(n, d)``.

    Raises:
        ValueError: For mismatched lengths, a missing column, a non-finite reward, or a propensity
            outside ``(0, 1]`` (the first bad row is named).
    """

    actions: IntArray
    rewards: FloatArray
    propensities: FloatArray
    contexts: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("actions", "rewards", "propensities"):
            if getattr(self, name) is None:
                raise ValueError(f"logged data is missing the column {name!r}")
        a = np.asarray(self.actions)
        r = np.asarray(self.rewards, dtype=np.float64)
        p = np.asarray(self.propensities, dtype=np.float64)
        n = a.shape[0]
        for name, arr in (("rewards", r), ("propensities", p)):
            if arr.shape != (n,):
                raise ValueError(f"column {name!r} has shape {arr.shape}, expected ({n},) like 'actions'")
        if n and (not np.issubdtype(a.dtype, np.integer) or a.min() < 0):
            raise ValueError("actions must be non-negative integers")
        bad = np.flatnonzero(~np.isfinite(r))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: reward {r[bad[0]]} is not finite")
        bad = np.flatnonzero(~((p > 0) & (p <= 1)))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: propensity {p[bad[0]]} is outside (0, 1]")
        object.__setattr__(self, "actions", a.astype(np.int64))
        object.__setattr__(self, "rewards", r)
        object.__setattr__(self, "propensities", p)
        if self.contexts is not None:
            X = np.asarray(self.contexts, dtype=np.float64)
            if X.shape[0] != n:
                raise ValueError(f"contexts have {X.shape[0]} rows, actions {n}")
            object.__setattr__(self, "contexts", X)


@dataclass(frozen=True)
class Estimate:
    """An off-policy estimate with a 95% interval."""

    value: float
    """The estimated value of the target policy."""
    low: float
    """Lower end of the 95% interval."""
    high: float
    """Upper end of the 95% interval."""
    method: str
    """Which estimator."""


def _target(log: LoggedBandit, target: Any) -> tuple[FloatArray, FloatArray | None]:
    """Target probabilities of the logged actions, and of every action when given ``(n, k)``."""
    t = np.asarray(target, dtype=np.float64)
    n = log.actions.size
    if t.shape == (n,):
        return t, None
    if t.ndim == 2 and t.shape[0] == n:
        if log.actions.max() >= t.shape[1]:
            raise ValueError(
                f"a logged action is {int(log.actions.max())} but the target has {t.shape[1]} actions"
            )
        return t[np.arange(n), log.actions], t
    raise ValueError(f"target probabilities must have shape ({n},) or ({n}, k), got {t.shape}")


def ips(log: LoggedBandit, target: Any) -> Estimate:
    """Inverse propensity scoring: ``mean(pi(a|x) / mu(a|x) * r)``; unbiased, interval from the CLT.

    References:
        Horvitz and Thompson, JASA 47 (1952); Dudik, Langford and Li, "Doubly robust policy
        evaluation and learning", ICML 2011.
    """
    pi, _ = _target(log, target)
    terms = pi / log.propensities * log.rewards
    return _clt(terms, "ips")


def snips(log: LoggedBandit, target: Any) -> Estimate:
    """Self-normalised IPS: ``sum(w r) / sum(w)``; consistent, bias O(1/n); delta-method interval.

    References:
        Swaminathan and Joachims, "The self-normalized estimator for counterfactual learning",
        NeurIPS 2015.
    """
    pi, _ = _target(log, target)
    w = pi / log.propensities
    value = float(np.sum(w * log.rewards) / np.sum(w))
    n = w.size
    # Delta method for a ratio of means.
    resid = w * (log.rewards - value)
    se = float(np.sqrt(np.mean(resid**2) / n) / np.mean(w)) if n > 1 else float("nan")
    return Estimate(value, value - _Z * se, value + _Z * se, "snips")


def doubly_robust(log: LoggedBandit, target: Any, reward_model: Any) -> Estimate:
    """Doubly robust: ``mean(sum_a pi(a|x) r_hat(x, a) + w (r - r_hat(x, a_i)))``.

    Unbiased when the propensities are right, whatever the reward model; low variance when the
    model is good.

    Args:
        log: The logged data.
        target: Target probabilities of every action ``(n, k)``.
        reward_model: Predicted reward of every action ``(n, k)``.
    """
    pi_logged, pi_all = _target(log, target)
    if pi_all is None:
        raise ValueError("doubly_robust needs the target's probabilities of every action, shape (n, k)")
    r_hat = np.asarray(reward_model, dtype=np.float64)
    if r_hat.shape != pi_all.shape:
        raise ValueError(f"reward_model must have shape {pi_all.shape}, got {r_hat.shape}")
    n = log.actions.size
    direct = (pi_all * r_hat).sum(axis=1)
    correction = pi_logged / log.propensities * (log.rewards - r_hat[np.arange(n), log.actions])
    return _clt(direct + correction, "doubly_robust")


def _clt(terms: FloatArray, method: str) -> Estimate:
    from bellkit.stats import mean_interval

    mean, half = mean_interval(terms, method="normal")
    value, h = float(mean), float(half)
    return Estimate(value, value - h, value + h, method)
