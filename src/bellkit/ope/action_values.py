"""The action values the model-based estimators read: of a given model, of FQE, of the Laplace estimate.

Each is ``Q^pi`` as ``(S, A)`` for the infinite horizon, or ``(keep, S, A)`` with ``H - t`` steps to
go at step ``t`` (terminal states worth 0), so that DR is exact when the model is.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, IntArray
from bellkit.estimation.transitions import Transitions
from bellkit.mdp.model import FiniteMDP

__all__ = ["at_steps", "fqe_q", "laplace_model_q", "model_q"]


def _finite_horizon(
    T: Any,
    R: FloatArray,
    gamma: float,
    terminal: Any,
    pi: FloatArray,
    H: int,
    keep: int | None,
    uniform: FloatArray | None = None,
) -> FloatArray:
    """``Q_t`` for ``t = 0..keep-1`` (``H - t`` steps to go) of ``(T, R)``: ``(keep, S, A)``.

    ``T`` a ``csr_array`` ``(S*A, S)`` (rows may sum below 1), ``R`` ``(S, A)``; the one
    finite-horizon value of a policy, :func:`~bellkit.planning._kernels.finite_horizon_policy_q`.
    """
    from bellkit._memory import require_memory
    from bellkit.planning._kernels import finite_horizon_policy_q

    S, A = pi.shape
    keep = H if keep is None else min(keep, H)
    require_memory(keep * S * A * 8, f"action values for {keep} steps of {S} states x {A} actions")
    Qs = np.zeros((keep, S, A))
    finite_horizon_policy_q(
        T.indptr, T.indices, T.data, np.ascontiguousarray(R, dtype=np.float64).ravel(), gamma,
        np.ascontiguousarray(terminal, dtype=np.bool_), np.broadcast_to(pi, (H, S, A)), keep, Qs,
        np.zeros(0) if uniform is None else np.ascontiguousarray(uniform),
    )  # fmt: skip
    return Qs


def fqe_q(
    data: Transitions, pi: FloatArray, S: int, A: int, gamma: float, H: int | None, keep: int | None = None
) -> FloatArray:
    """Tabular FQE's fixed point: ``Q = r_hat + gamma P_hat pi Q`` on the visited pairs, else 0.

    ``P_hat`` counts only the transitions that did not terminate (a terminal next state is worth
    0). Returns ``(S, A)``, or ``(H, S, A)`` with a horizon.
    """
    rows = data.s * A + data.a
    visits = np.bincount(rows, minlength=S * A).astype(np.float64)
    r_hat = np.divide(
        np.bincount(rows, weights=data.r, minlength=S * A), visits, out=np.zeros(S * A), where=visits > 0
    )
    go = ~data.terminated
    inv = np.divide(1.0, visits, out=np.zeros(S * A), where=visits > 0)
    P = sp.csr_array((inv[rows[go]], (rows[go], data.s_next[go])), shape=(S * A, S))
    Pi = sp.csr_array((pi.reshape(-1), (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A))
    if H is None:
        from scipy.sparse.linalg import spsolve

        M = sp.csr_array(P @ Pi)
        if gamma == 1.0:
            _refuse_endless(M, A)
        return np.asarray(spsolve(sp.identity(S * A, format="csc") - gamma * sp.csc_array(M), r_hat)).reshape(
            S, A
        )
    return _finite_horizon(P, r_hat.reshape(S, A), gamma, np.zeros(S, dtype=bool), pi, H, keep)


def _refuse_endless(M: Any, A: int) -> None:
    """At ``gamma = 1``, refuse a chain in which some pair never reaches an end (a singular system).

    A pair ends where its row of ``P_hat pi`` sums below 1 (some of its transitions terminated, or
    it leads to a pair never seen, worth 0); every pair must reach one.

    Raises:
        ValueError: Naming a state whose episodes, in the data, never end.
    """
    from bellkit.mdp.graph import can_reach

    leaks = np.asarray(M.sum(axis=1)).ravel() < 1.0 - 1e-12
    reach = can_reach(sp.csr_array(M != 0), leaks)
    stuck = np.flatnonzero(~reach & (np.asarray(M.sum(axis=1)).ravel() > 0))
    if stuck.size:
        raise ValueError(
            f"at gamma = 1 the data's chain from state {int(stuck[0]) // A} never ends (no episode there "
            "terminates), so FQE's value is not finite; give a horizon or gamma < 1"
        )


def laplace_model_q(
    data: Transitions,
    pi: FloatArray,
    S: int,
    A: int,
    gamma: float,
    H: int | None,
    laplace: float = 1.0,
    keep: int | None = None,
) -> FloatArray:
    """``Q`` of ``pi`` on ``estimate_mdp``'s model (pseudo-count ``laplace``): ``(S, A)`` or ``(H, S, A)``."""
    from bellkit.estimation.estimate import estimate_mdp

    return model_q(estimate_mdp(data, S, A, gamma, laplace=laplace).mdp, pi, H, keep)


def model_q(model: FiniteMDP, pi: FloatArray, H: int | None, keep: int | None = None) -> FloatArray:
    """Exact ``Q^pi`` of a model: ``(S, A)``, or ``(H, S, A)`` for ``H`` steps to go."""
    gamma = model.gamma
    if H is None:
        from bellkit.planning.evaluation import evaluate_policy

        V = evaluate_policy(model, pi)
        Q = model.R + gamma * model.expected_next(V)
        Q[model.terminal] = 0.0
        return np.asarray(Q)
    return _finite_horizon(model.csr(), model.R, gamma, model.terminal, pi, H, keep, model.uniform)


def at_steps(Q: FloatArray, s: IntArray, a: IntArray | None, pi: FloatArray) -> FloatArray:
    """``Q_t(s_t, a_t)`` (or ``V_t(s_t)`` when ``a`` is None) for every padded step ``(n, H)``."""
    V = (pi[None] * Q).sum(axis=-1) if Q.ndim == 3 else (pi * Q).sum(axis=-1)
    if Q.ndim == 2:
        return Q[s, a] if a is not None else V[s]
    t = np.broadcast_to(np.arange(s.shape[1]), s.shape)
    return Q[t, s, a] if a is not None else V[t, s]
