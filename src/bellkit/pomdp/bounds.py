"""The quick bounds on ``V*``: the blind policies below it, QMDP and the fast informed bound above it.

With ``T_a`` the transitions of action ``a`` and ``R_a`` its rewards (terminal states' rows zeroed:
they are worth 0), for every belief ``b`` (Hauskrecht 2000, "Value-function approximations for
partially observable Markov decision processes", JAIR 13):

* **blind** ``alpha_a = (I - gamma T_a)^{-1} R_a``, the value of doing ``a`` for ever:
  ``max_a alpha_a . b <= V*(b)``, exactly (each is a policy's value);
* **QMDP** ``alpha_a = Q*_MDP(., a)``, the value if the state became visible after one step:
  ``V*(b) <= max_a alpha_a . b`` (with value iteration's certified error added);
* **the fast informed bound** ``alpha_a(s) = R(s, a) + gamma sum_o max_k sum_s' T(s'|s, a)
  Z(o|s', a) alpha_k(s')``, iterated from QMDP's vectors: each iterate is an upper bound and
  lies below the one before it (the operator is monotone and above the exact backup).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, IntArray
from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.policy import AlphaVectorPolicy
from bellkit.specs import check_count, check_number

__all__ = ["Backups", "blind", "dynamics", "fast_informed_bound", "observation_matrices", "qmdp"]


def dynamics(pomdp: FinitePOMDP, sparse: bool = False) -> tuple[list[Any], FloatArray]:
    """``[T_a]`` and ``R`` ``(S, A)``, terminal rows zeroed (worth 0).

    Args:
        pomdp: The model.
        sparse: CSR matrices, the size of their entries, instead of dense ``(S, S)`` ones.

    Raises:
        ValueError: If the dense matrices would not fit in memory (naming the estimate).
    """
    from bellkit._memory import require_memory

    S, A = pomdp.n_states, pomdp.n_actions
    go = (~pomdp.terminal).astype(np.float64)
    R = pomdp.R * go[:, None]
    if sparse:
        keep = sp.diags_array(go)
        return [sp.csr_array(keep @ sp.csr_array(pomdp.transition(a))) for a in range(A)], R
    require_memory(8 * A * S * S, f"the dense transitions of a POMDP of {S:,} states and {A:,} actions")
    Ts = []
    for a in range(A):
        Ta = pomdp.transition(a)
        dense = Ta.toarray() if sp.issparse(Ta) else np.array(Ta)
        Ts.append(dense * go[:, None])
    return Ts, R


def observation_matrices(pomdp: FinitePOMDP, Ts: list[Any]) -> list[list[Any]]:
    """``M[a][o][s, s'] = T(s'|s, a) Z(o|s', a)``: what ``alpha(s')`` contributes after ``(a, o)``.

    The fast informed bound and incremental pruning's projections read these (sparse ``T_a``
    give sparse ``M_ao``); the point backups never form them (:class:`Backups`).
    """

    def through(Ta: Any, z: FloatArray) -> Any:
        return sp.csr_array(Ta.multiply(z[None, :])) if sp.issparse(Ta) else Ta * z[None, :]

    return [[through(Ta, pomdp.Z[a][:, o]) for o in range(pomdp.n_observations)] for a, Ta in enumerate(Ts)]


class Backups:
    """The exact point backup and the belief successors of one model, compiled (``pomdp._kernels``).

    ``alpha_b = max_a [R_a + gamma sum_o argmax_{alpha in Gamma} b . (M_ao alpha)]``, ``M_ao[s, s']
    = T(s'|s, a) Z(o|s', a)`` (ties in the inner argmax to the lowest index, in the outer to the
    lowest action): PBVI's backups and HSVI's lower bound both call :meth:`at`. ``T`` is kept as
    one CSR of rows ``s * A + a`` with terminal rows zeroed (worth 0), so a backup costs ``T``'s
    entries and the belief's support, never an ``(S, S)`` matrix.
    """

    def __init__(self, pomdp: FinitePOMDP) -> None:
        S, A = pomdp.n_states, pomdp.n_actions
        dense = not sp.issparse(pomdp.T)
        T = sp.csr_array(np.asarray(pomdp.T).reshape(S * A, S)) if dense else sp.csr_array(pomdp.T, copy=True)
        T.eliminate_zeros()
        T.data[np.repeat(np.repeat(pomdp.terminal, A), np.diff(T.indptr))] = 0.0
        self.indptr, self.indices, self.data = T.indptr.astype(np.int64), T.indices.astype(np.int64), T.data
        self.R = pomdp.R * (~pomdp.terminal)[:, None]
        self.Z = np.ascontiguousarray(pomdp.Z, dtype=np.float64)
        self.gamma = float(pomdp.gamma)
        self.n_actions = A

    def at(self, B: FloatArray, Gamma: FloatArray) -> tuple[FloatArray, IntArray]:
        """The backup of the vectors ``Gamma`` at every row of ``B``: one vector and its action per row."""
        from bellkit.pomdp._kernels import belief_backups

        B = np.ascontiguousarray(np.atleast_2d(B), dtype=np.float64)
        Gamma = np.ascontiguousarray(Gamma, dtype=np.float64)
        vectors, actions = belief_backups(
            B, self.n_actions, self.indptr, self.indices, self.data, self.Z, self.R, Gamma, self.gamma
        )
        return np.asarray(vectors), np.asarray(actions)

    def successors(self, b: FloatArray, a: int) -> tuple[FloatArray, FloatArray]:
        """``P(o | b, a)`` ``(O,)`` and the belief after each observation ``(O, S)`` (0 where ``P = 0``)."""
        from bellkit.pomdp._kernels import successors

        p, nxt = successors(b, a, self.n_actions, self.indptr, self.indices, self.data, self.Z)
        return np.asarray(p), np.asarray(nxt)


def _need_discount(pomdp: FinitePOMDP, method: str) -> None:
    if pomdp.gamma >= 1.0:
        raise ValueError(
            f"{method} needs gamma < 1 (got {pomdp.gamma:g}): its values are sums of discounted rewards"
        )


def blind(pomdp: FinitePOMDP) -> AlphaVectorPolicy:
    """The blind policies' values ``alpha_a = (I - gamma T_a)^{-1} R_a``: a lower bound on ``V*``.

    Raises:
        ValueError: If ``gamma = 1`` (a blind policy's value need not be finite).
    """
    _need_discount(pomdp, "the blind bound")
    start = time.perf_counter()
    S = pomdp.n_states
    if sp.issparse(pomdp.T):  # a sparse model: one sparse solve per action, no (S, S) matrix
        from scipy.sparse.linalg import spsolve

        go = sp.diags_array((~pomdp.terminal).astype(np.float64))
        R = pomdp.R * (~pomdp.terminal)[:, None]
        eye = sp.eye_array(S, format="csc")
        vectors = np.array(
            [
                spsolve(sp.csc_array(eye - pomdp.gamma * (go @ sp.csr_array(pomdp.transition(a)))), R[:, a])
                for a in range(pomdp.n_actions)
            ]
        )
    else:
        Ts, R = dynamics(pomdp)
        vectors = np.array(
            [np.linalg.solve(np.eye(S) - pomdp.gamma * Ta, R[:, a]) for a, Ta in enumerate(Ts)]
        )
    lower = float((vectors @ pomdp.initial).max())
    log = ((0.0, time.perf_counter() - start, lower, np.inf, float(len(vectors))),)
    return AlphaVectorPolicy(vectors, np.arange(pomdp.n_actions), "blind", lower=lower, log=log)


def qmdp(pomdp: FinitePOMDP, tol: float = 1e-9) -> AlphaVectorPolicy:
    """QMDP's vectors ``Q*_MDP(., a)`` plus value iteration's certified error: an upper bound on ``V*``.

    Args:
        pomdp: The model (``gamma < 1``).
        tol: Value iteration's tolerance on the underlying MDP.
    """
    from bellkit.planning import value_iteration

    _need_discount(pomdp, "QMDP")
    check_number("tol", tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    start = time.perf_counter()
    sol = value_iteration(pomdp.underlying_mdp(), tol=tol)
    slack = float(sol.error_bound)
    vectors = np.where(np.isfinite(sol.Q), sol.Q, 0.0).T + slack
    upper = float((vectors @ pomdp.initial).max())
    log = ((float(sol.iterations), time.perf_counter() - start, -np.inf, upper, float(len(vectors))),)
    return AlphaVectorPolicy(
        vectors, np.arange(pomdp.n_actions), "qmdp", upper=upper, iterations=sol.iterations, log=log
    )


def fast_informed_bound(
    pomdp: FinitePOMDP, tol: float = 1e-9, max_iterations: int = 100_000
) -> AlphaVectorPolicy:
    """The fast informed bound (Hauskrecht 2000), iterated from QMDP's certified vectors.

    Every iterate is an upper bound on ``V*``; iteration stops when no entry moves by more than
    ``tol`` (or at ``max_iterations``, ``converged=False``): the bound holds either way.
    """
    _need_discount(pomdp, "the fast informed bound")
    check_number("tol", tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    check_count("max_iterations", max_iterations)
    start = time.perf_counter()
    alpha = qmdp(pomdp, tol).vectors.copy()
    Ts, R = dynamics(pomdp, sparse=sp.issparse(pomdp.T))
    g = pomdp.gamma
    M = observation_matrices(pomdp, Ts)
    converged, it = False, 0
    log: list[tuple[float, ...]] = []
    while it < max_iterations:
        it += 1
        new = np.empty_like(alpha)
        for a in range(pomdp.n_actions):
            new[a] = R[:, a] + g * sum((Mo @ alpha.T).max(axis=1) for Mo in M[a])
        new = np.minimum(new, alpha)  # monotone: never above the bound it came from
        change = float(np.abs(new - alpha).max())
        alpha = new
        if change <= tol:
            converged = True
            break
    upper = float((alpha @ pomdp.initial).max())
    log.append((float(it), time.perf_counter() - start, -np.inf, upper, float(len(alpha))))
    return AlphaVectorPolicy(
        alpha,
        np.arange(pomdp.n_actions),
        "fib",
        upper=upper,
        iterations=it,
        converged=converged,
        log=tuple(log),
    )
