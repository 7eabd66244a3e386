"""Exact value iteration over beliefs by incremental pruning (Cassandra, Littman and Zhang 1997).

One epoch is the exact backup of a set ``Gamma`` of alpha-vectors: for each action ``a`` and
observation ``o`` the projections ``R_a / |O| + gamma M_ao alpha`` (``M_ao[s, s'] = T(s'|s, a)
Z(o|s', a)``), pruned; their cross-sum over the observations, pruned after each one added; the
union over the actions, pruned. Pruning is one function, :func:`prune` (Lark's filter: a vector
stays when a linear program finds a belief where it beats every vector kept so far by more than
the tolerance); the same program measures how far two value functions are apart.

Starting from the blind policies' vectors (a lower bound, and one the backup can only raise), every
epoch's ``V_n`` lies below ``V*``, and ``V* - V_n <= gamma / (1 - gamma) sup_b |V_n - V_{n-1}|``:
the solver stops when that certified gap is below ``tol`` and reports it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.pomdp.bounds import blind, dynamics, observation_matrices
from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.policy import AlphaVectorPolicy
from bellkit.specs import check_count, check_number

__all__ = ["PRUNE_TOLERANCE", "advantage", "incremental_pruning", "prune"]

_SMALL = 1 << 24
"""Cross-sums up to 16 MB are not checked against the memory limits (each check reads /proc)."""

PRUNE_TOLERANCE = 1e-9
"""A vector whose best advantage over the others is at most this is pruned (pomdp-solve's scale)."""


def advantage(alpha: FloatArray, others: FloatArray) -> tuple[float, FloatArray]:
    """``max_b min_j (alpha - others_j) . b`` over the belief simplex, and the belief attaining it.

    The linear program of Lark's filter (maximise ``delta`` subject to ``(alpha - others_j) . b >=
    delta``, ``b`` a distribution), solved as a matrix game by
    :func:`~bellkit.pomdp._kernels.game_advantage`. With no others it is ``inf`` at the corner
    where ``alpha`` is largest.
    """
    from bellkit.pomdp._kernels import game_advantage

    S = alpha.shape[0]
    b = np.zeros(S)
    if others.shape[0] == 0:
        b[int(np.argmax(alpha))] = 1.0
        return np.inf, b
    gain = game_advantage(
        np.ascontiguousarray(alpha, dtype=np.float64), np.ascontiguousarray(others, dtype=np.float64), b
    )
    return float(gain), b


def prune(vectors: FloatArray, tol: float = PRUNE_TOLERANCE, pointwise: bool = False) -> IntArray:
    """The indices of a minimal subset of ``vectors`` with the same upper surface (Lark's filter).

    Pointwise-dominated vectors and duplicates go first (with ``pointwise``, only they: no
    program is solved, and the surface is the same); then each candidate either gains a witness
    belief (where the best candidate there is kept, ties to the lexicographically largest) or is
    shown useless by :func:`advantage`'s program (compiled: :func:`~bellkit.pomdp._kernels.prune_sorted`).
    """
    from bellkit.pomdp._kernels import prune_sorted

    if vectors.shape[0] <= 1:
        return np.arange(vectors.shape[0])
    order = np.lexsort(vectors.T[::-1])[::-1]  # lexicographically largest first
    keep = prune_sorted(np.ascontiguousarray(vectors[order], dtype=np.float64), tol, pointwise)
    return np.sort(order[keep])


def _distance(new: FloatArray, old: FloatArray) -> float:
    """``sup_b |max new . b - max old . b|`` (two advantages per vector, one program each)."""
    up = max(advantage(v, old)[0] for v in new)
    down = max(advantage(v, new)[0] for v in old)
    return max(up, down, 0.0)


class _OutOfTimeError(Exception):
    """The time limit passed inside an epoch: the last complete epoch is the answer."""


def _backup(
    Gamma: FloatArray,
    projections: list[list[Callable[[FloatArray], FloatArray]]],
    tol: float,
    deadline: float,
) -> tuple[FloatArray, IntArray]:
    """One exact epoch: every action's pruned cross-sum of pruned projections, then their pruned union.

    Raises:
        _OutOfTimeError: Between two prunes, once ``time.perf_counter()`` passes ``deadline``.
        ValueError: If a cross-sum would not fit in memory (naming its size).
    """
    from bellkit._memory import require_memory

    vectors, actions = [], []
    for a, per_o in enumerate(projections):
        acc = None
        for project in per_o:
            part = project(Gamma)
            part = part[prune(part, tol)]
            if acc is None:
                acc = part
            else:
                size = 8 * acc.shape[0] * part.shape[0] * part.shape[1]
                if size > _SMALL:  # reading the limits costs more than a small cross-sum itself
                    require_memory(size, "a cross-sum of alpha-vectors")
                acc = (acc[:, None, :] + part[None, :, :]).reshape(-1, part.shape[1])
                acc = acc[prune(acc, tol)]
            if time.perf_counter() > deadline:
                raise _OutOfTimeError
        assert acc is not None
        vectors.append(acc)
        actions.append(np.full(acc.shape[0], a))
    V, acts = np.vstack(vectors), np.concatenate(actions)
    keep = prune(V, tol)
    return V[keep], acts[keep]


def incremental_pruning(
    pomdp: FinitePOMDP,
    tol: float = 1e-6,
    max_iterations: int = 10_000,
    time_limit: float | None = None,
    callback: Callable[[int, float, float, float, int], None] | None = None,
) -> AlphaVectorPolicy:
    """Exact value iteration by incremental pruning, to a certified ``sup_b (V* - V) <= tol``.

    Args:
        pomdp: The model (``gamma < 1``).
        tol: The certified gap to stop at: ``gamma / (1 - gamma)`` times the epoch's change.
        max_iterations: Epochs at most.
        time_limit: Seconds at most (checked between the prunes of an epoch; an epoch cut short
            is dropped, so the answer is the last complete one); ``None``: no limit.
        callback: Called after each epoch with ``(epoch, seconds, lower, upper, vectors)`` at the
            initial belief.

    Returns:
        The vectors of the last epoch, ``lower = V_n(b0)`` and ``upper = lower + bound``, where
        ``bound`` is the certified ``sup_b (V* - V_n)``; ``converged`` says whether it reached ``tol``.
    """
    check_number("tol", tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    check_count("max_iterations", max_iterations)
    start = time.perf_counter()
    floor = blind(pomdp)  # refuses gamma = 1
    Ts, R = dynamics(pomdp)
    g, n_obs = pomdp.gamma, pomdp.n_observations

    M_all = observation_matrices(pomdp, Ts)

    def projection(a: int, o: int) -> Callable[[FloatArray], FloatArray]:
        M = M_all[a][o]
        r = R[:, a] / n_obs
        return lambda Gamma: r[None, :] + g * Gamma @ M.T

    projections = [[projection(a, o) for o in range(n_obs)] for a in range(pomdp.n_actions)]
    Gamma, acts = floor.vectors, floor.actions
    b0 = pomdp.initial
    log: list[tuple[float, ...]] = []
    converged, bound, epoch = False, np.inf, 0
    deadline = np.inf if time_limit is None else start + check_number("time_limit", time_limit, low=0.0)
    for epoch in range(1, max_iterations + 1):
        try:
            new, new_acts = _backup(Gamma, projections, PRUNE_TOLERANCE, deadline)
        except _OutOfTimeError:
            epoch -= 1
            break
        bound = g / (1.0 - g) * _distance(new, Gamma)
        Gamma, acts = new, new_acts
        lower = float((Gamma @ b0).max())
        seconds = time.perf_counter() - start
        log.append((float(epoch), seconds, lower, lower + bound, float(len(Gamma))))
        if callback is not None:
            callback(epoch, seconds, lower, lower + bound, len(Gamma))
        if bound <= tol:
            converged = True
            break
    lower = float((Gamma @ b0).max())
    return AlphaVectorPolicy(
        Gamma, acts, "incremental-pruning", lower=lower, upper=lower + bound, iterations=epoch,
        converged=converged, bound=bound, log=tuple(log),
    )  # fmt: skip
