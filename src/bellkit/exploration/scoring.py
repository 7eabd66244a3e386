"""What an exploration run is scored against: the chain the agent lives in, exact gains, the ceiling.

The agents only sample the model; these read it whole. :func:`restart_model` is the continuing
chain (a terminal state restarts the episode), :func:`policy_gains` and :func:`optimal_gain` its
exact gains, :func:`optimal_total_reward` the expected total of an optimal policy (the ceiling).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, IntArray
from bellkit.choice import epsilon_greedy_probabilities
from bellkit.mdp.model import FiniteMDP
from bellkit.planning.average_reward import gain_vector
from bellkit.specs import check_count

__all__ = [
    "gain_vector",
    "optimal_gain",
    "optimal_total_reward",
    "policy_chain",
    "policy_gains",
    "restart_model",
]


def restart_model(mdp: FiniteMDP) -> FiniteMDP:
    """The continuing chain an agent lives in: entering a terminal state restarts from ``mdp.initial``.

    Sparse: a row that can enter a terminal state gets that probability spread as ``mdp.initial``.
    """
    term = mdp.terminal
    if not term.any():
        return mdp
    T = sp.csr_array(mdp.to_dense().T_flat if mdp.uniform is not None else mdp.csr())
    into = np.asarray(T[:, np.flatnonzero(term)].sum(axis=1)).ravel()
    keep = sp.csr_array(T @ sp.diags_array((~term).astype(np.float64)))
    restart = sp.csr_array(sp.csr_array(into[:, None]) @ sp.csr_array(mdp.initial[None, :]))
    T2 = sp.csr_array(keep + restart)
    T2.eliminate_zeros()
    return FiniteMDP(T2, mdp.R, mdp.gamma, initial=mdp.initial, allowed=mdp.allowed)


def policy_chain(T_flat: Any, R: FloatArray, bits: IntArray, epsilon: float) -> tuple[Any, FloatArray]:
    """``(P_pi, r_pi)`` of the policy in force: ``epsilon`` uniform, else uniform over the set ``bits``."""
    S, A = R.shape
    pi = epsilon_greedy_probabilities((bits[:, None] >> np.arange(A)[None, :]) & 1, epsilon)
    rows = np.repeat(np.arange(S), A)
    weights = sp.csr_array((pi.ravel(), (rows, np.arange(S * A))), shape=(S, S * A))
    return sp.csr_array(weights @ T_flat), np.einsum("sa,sa->s", pi, R)


def policy_gains(mdp: FiniteMDP, policy: IntArray) -> FloatArray:
    """The exact gain from each state of a deterministic ``policy`` ``(S,)`` on the restarting chain."""
    model = restart_model(mdp)
    bits = (np.int64(1) << np.asarray(policy, dtype=np.int64)).astype(np.int64)
    return gain_vector(*policy_chain(sp.csr_array(model.csr()), np.asarray(model.R), bits, 0.0))


def optimal_gain(mdp: FiniteMDP) -> FloatArray:
    """The optimal gain from each state of the restarting chain (:func:`restart_model`), exactly.

    Relative value iteration finds an optimal policy; its gain vector is then computed exactly.

    Raises:
        ValueError: If relative value iteration does not settle (a periodic or multichain optimum).
    """
    from bellkit.planning.average_reward import relative_value_iteration

    model = restart_model(mdp).replace(gamma=1.0)
    try:
        sol = relative_value_iteration(model, tol=1e-9)
    except ValueError as exc:
        raise ValueError(f"the optimal gain of this model is not known: {exc}") from None
    return policy_gains(model, sol.policy)


def optimal_total_reward(mdp: FiniteMDP, steps: int, horizon: int | None = None) -> float:
    """The expected total reward of an optimal (non-stationary) policy over ``steps`` steps: the ceiling.

    Continuing: backward induction over ``steps`` undiscounted steps of the restarting chain, from
    the initial distribution; once the increments ``V_{n+1} - V_n`` are the same in every state (to
    1e-12 of the reward scale) each further step adds exactly that gain, and the rest is added at
    once. Episodic: ``steps // horizon`` episodes of the optimal episode value (plus the optimum of
    the last, partial episode).

    Raises:
        ValueError: For a step count or horizon that is not a positive integer.
    """
    from bellkit.planning import backward_induction

    steps = int(check_count("steps", steps))
    if horizon is not None:
        horizon = int(check_count("horizon", horizon))
        model = mdp.replace(gamma=1.0)
        full, part = divmod(steps, horizon)
        value = full * float(model.initial @ backward_induction(model, horizon).V)
        if part:
            value += float(model.initial @ backward_induction(model, part).V)
        return value
    model = restart_model(mdp)
    T = sp.csr_array(model.to_dense().T_flat) if model.uniform is not None else sp.csr_array(model.csr())
    R = np.asarray(model.R)
    S, A = R.shape
    scale = max(1.0, float(np.abs(R).max()))
    V = np.zeros(S)
    for n in range(steps):
        V_next = (R + (T @ V).reshape(S, A)).max(axis=1)
        step = V_next - V
        V = V_next
        if step.max() - step.min() <= 1e-12 * scale:
            return float(model.initial @ V) + (steps - n - 1) * float(step.mean())
    return float(model.initial @ V)
