"""Running a POMDP policy with exact belief tracking, to check its bounds against what it earns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.pomdp.model import FinitePOMDP
from bellkit.seeding import make_rng
from bellkit.specs import check_count
from bellkit.stats import Interval, mean_interval

__all__ = ["Simulation", "simulate"]


@dataclass(frozen=True)
class Simulation:
    """Discounted returns of a policy's episodes and their mean's interval."""

    returns: FloatArray
    """The discounted return of each episode."""
    value: Interval
    """Their mean with its Student-t interval."""
    horizon: int
    """Steps per episode (an episode also ends in a terminal state)."""
    truncation: float
    """``gamma^H max|R| / (1 - gamma)``: how much the cut at the horizon can leave out."""


def simulate(
    pomdp: FinitePOMDP,
    policy: Any,
    episodes: int = 1000,
    horizon: int | None = None,
    seed: Seed = None,
    confidence: float = 0.95,
) -> Simulation:
    """Run ``policy`` (anything with ``action(belief)``) from the initial belief, tracking it exactly.

    Each step draws the hidden ``s' ~ T[s, a]`` and ``o ~ Z[a, s']`` and updates the belief by
    Bayes' rule (:meth:`FinitePOMDP.belief_update`); the return is ``sum_t gamma^t R(s_t, a_t)``.

    Args:
        pomdp: The model.
        policy: An :class:`~bellkit.pomdp.AlphaVectorPolicy` or any object with ``action(b)``.
        episodes: How many episodes (at least 2, for an interval).
        horizon: Steps per episode; default the ``H`` with ``gamma^H max|R| / (1 - gamma) < 1e-3``.
        seed: Seed of the draws; same seed, same returns.
        confidence: Coverage of the interval.
    """
    episodes = check_count("episodes", episodes, low=2)
    g = pomdp.gamma
    r_max = float(np.abs(pomdp.R).max()) or 1.0
    if horizon is None:
        if g >= 1.0:
            raise ValueError("give a horizon: at gamma = 1 an episode need not end")
        horizon = max(1, int(np.ceil(np.log(1e-3 * (1 - g) / r_max) / np.log(g)))) if g > 0 else 1
    horizon = check_count("horizon", horizon)
    rng = make_rng(seed)
    from bellkit.pomdp.bounds import dynamics

    T, _ = dynamics(pomdp)
    T_all = np.stack(T)  # (A, S, S)
    T_cum = np.cumsum(T_all, axis=2)  # row s of action a, cumulated
    Z_cum = np.cumsum(pomdp.Z, axis=2)  # (A, S, O)
    choose = getattr(policy, "actions_for", None)
    n = episodes
    s = _draw(np.broadcast_to(np.cumsum(pomdp.initial), (n, pomdp.n_states)), rng.random(n))
    B = np.tile(pomdp.initial, (n, 1))
    returns, discount = np.zeros(n), 1.0
    alive = ~pomdp.terminal[s]
    for _ in range(horizon):
        if not alive.any():
            break
        a = np.asarray(choose(B) if choose is not None else [policy.action(b) for b in B], dtype=np.int64)
        returns += np.where(alive, discount * pomdp.R[s, a], 0.0)
        s = _draw(T_cum[a, s], rng.random(n))
        o = _draw(Z_cum[a, s], rng.random(n))
        predicted = np.empty_like(B)
        for act in np.unique(a):  # B @ T_a per action taken: no (n, S, S) gather per step
            rows = a == act
            predicted[rows] = B[rows] @ T_all[act]
        joint = predicted * pomdp.Z[a, :, o]
        total = joint.sum(axis=1, keepdims=True)
        B = np.where(total > 0, joint / np.where(total > 0, total, 1.0), B)  # finished episodes keep theirs
        alive &= ~pomdp.terminal[s]
        discount *= g
    mean, half = mean_interval(returns, confidence=confidence)
    value = Interval(float(mean), float(mean - half), float(mean + half), confidence)
    truncation = g**horizon * r_max / (1 - g) if g < 1 else float("nan")
    return Simulation(returns, value, horizon, float(truncation))


def _draw(cum: FloatArray, u: FloatArray) -> Any:
    """Row ``i``'s index drawn by ``u[i]`` from the cumulated probabilities ``cum[i]``."""
    return np.minimum((cum < u[:, None]).sum(axis=1), cum.shape[1] - 1)
