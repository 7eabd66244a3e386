"""The Bellman operators as small pure functions (numpy reference implementations).

Greedy choice (``greedy``, ``improve``, ``row_max``, the tie tolerance) is :mod:`bellkit.choice`'s,
importable from here too.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, IntArray
from bellkit.choice import TIE_TOLERANCE, first_true, greedy, improve, masked, row_max
from bellkit.mdp.model import FiniteMDP

__all__ = [
    "TIE_TOLERANCE",
    "bellman_optimality",
    "check_policy",
    "first_true",
    "greedy",
    "improve",
    "masked_rewards",
    "policy_model",
    "policy_uniform",
    "q_backup",
    "row_max",
    "state_values",
]


def masked_rewards(mdp: FiniteMDP) -> FloatArray:
    """``R`` with ``-inf`` for disallowed actions, so that a max over actions never picks them."""
    return masked(mdp.R, mdp.allowed)


def q_backup(mdp: FiniteMDP, V: FloatArray, R: FloatArray | None = None) -> FloatArray:
    """``Q(s, a) = R(s, a) + gamma * sum_s' T(s, a, s') V(s')``; 0 at terminal states.

    Args:
        mdp: The model.
        V: Values ``(S,)`` (entries of terminal states are treated as 0).
        R: Rewards to use (default: ``masked_rewards(mdp)``).
    """
    V = np.where(mdp.terminal, 0.0, V) if mdp.terminal.any() else V
    Q = (masked_rewards(mdp) if R is None else R) + mdp.gamma * mdp.expected_next(V)
    if mdp.terminal.any():
        Q[mdp.terminal] = 0.0
    return Q


def state_values(Q: FloatArray) -> FloatArray:
    """``V(s) = max_a Q(s, a)``."""
    return row_max(Q)


def bellman_optimality(mdp: FiniteMDP, V: FloatArray) -> FloatArray:
    """The optimality operator ``(L V)(s) = max_a Q(s, a)`` with ``Q = q_backup(mdp, V)``."""
    return state_values(q_backup(mdp, V))


def initial_policy_of(mdp: FiniteMDP, policy: Any) -> IntArray:
    """A policy iteration's given starting policy, which must be deterministic ``(S,)``.

    Raises:
        ValueError: For a stochastic one or one :func:`check_policy` refuses.
    """
    det, _ = check_policy(mdp, policy)
    if det is None:
        raise ValueError("initial_policy must be deterministic, shape (S,)")
    return det


def check_policy(mdp: FiniteMDP, policy: Any) -> tuple[IntArray | None, FloatArray | None]:
    """Validate a deterministic ``(S,)`` or stochastic ``(S, A)`` policy.

    Returns:
        ``(deterministic, None)`` or ``(None, stochastic)``.

    Raises:
        ValueError: Naming the first state with an out-of-range, disallowed or non-normalised
            action choice.
    """
    S, A = mdp.n_states, mdp.n_actions
    arr = np.asarray(policy)
    free = ~mdp.terminal
    if arr.ndim == 1:
        if arr.shape != (S,):
            raise ValueError(f"a deterministic policy must have shape ({S},), got {arr.shape}")
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(f"a deterministic policy must hold integer action indices, got dtype {arr.dtype}")
        bad = np.flatnonzero(free & ((arr < 0) | (arr >= A)))
        if bad.size:
            s = int(bad[0])
            raise ValueError(f"policy[{s}] = {arr[s]} is not an action index in 0..{A - 1}")
        pol = np.where(free, arr, 0).astype(np.int64)
        if mdp.allowed is not None:
            bad = np.flatnonzero(free & ~mdp.allowed[np.arange(S), pol])
            if bad.size:
                s = int(bad[0])
                raise ValueError(
                    f"policy[{s}] = {pol[s]} is not an allowed action in state {mdp.state_label(s)}"
                )
        return pol, None
    if arr.shape != (S, A):
        raise ValueError(f"a stochastic policy must have shape ({S}, {A}), got {arr.shape}")
    pi = np.asarray(arr, dtype=np.float64)
    if not np.isfinite(pi).all():
        s = int(np.argwhere(~np.isfinite(pi))[0][0])
        raise ValueError(f"policy row {s} has non-finite entries: {pi[s]}")
    if pi.min() < 0:
        s = int(np.argwhere(pi < 0)[0][0])
        raise ValueError(f"policy row {s} has a negative probability: {pi[s]}")
    sums = pi.sum(axis=1)
    bad = np.flatnonzero(free & (np.abs(sums - 1.0) > 1e-8))
    if bad.size:
        s = int(bad[0])
        raise ValueError(f"policy row {s} sums to {float(sums[s]):.12g}, not 1")
    if mdp.allowed is not None:
        bad = np.flatnonzero(free & ((pi > 0) & ~mdp.allowed).any(axis=1))
        if bad.size:
            s = int(bad[0])
            raise ValueError(f"policy row {s} gives probability to a disallowed action")
    return None, pi


def policy_model(mdp: FiniteMDP, policy: Any) -> tuple[sp.csr_array | FloatArray, FloatArray]:
    """``T_pi`` ``(S, S)`` and ``R_pi`` ``(S,)`` of a deterministic or stochastic policy.

    ``T_pi`` is sparse when ``mdp`` is sparse, dense otherwise.
    """
    det, sto = check_policy(mdp, policy)
    S, A = mdp.n_states, mdp.n_actions
    R = mdp.R
    if det is not None:
        rows = np.arange(S) * A + det
        R_pi = R[np.arange(S), det]
        T_pi = mdp.T_flat[rows] if mdp.is_sparse else mdp.T[np.arange(S), det]
        return (sp.csr_array(T_pi) if mdp.is_sparse else np.asarray(T_pi)), np.asarray(R_pi, dtype=np.float64)
    assert sto is not None
    R_pi = (sto * R).sum(axis=1)
    if mdp.is_sparse:
        W = sp.csr_array((sto.ravel(), (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A))
        return sp.csr_array(W @ mdp.T_flat), R_pi
    return np.einsum("sa,sat->st", sto, mdp.T), R_pi


def policy_uniform(mdp: FiniteMDP, policy: Any) -> FloatArray:
    """``u_pi(s)``: the weight of the uniform part of ``T_pi``'s row ``s`` (zeros if the model has none)."""
    S, A = mdp.n_states, mdp.n_actions
    if mdp.uniform is None:
        return np.zeros(S)
    det, sto = check_policy(mdp, policy)
    U = mdp.uniform.reshape(S, A)
    if det is not None:
        return np.asarray(U[np.arange(S), det], dtype=np.float64)
    assert sto is not None
    return np.asarray((sto * U).sum(axis=1), dtype=np.float64)
