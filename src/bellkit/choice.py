"""Greedy choice over actions or arms, written once (numpy): ties, the tie tolerance, masks.

Two ways to break a tie, each used where its paper uses it:

- towards the lowest index (:func:`greedy`; :func:`improve` keeps the current action instead):
  planning, where a deterministic answer is wanted and values equal up to rounding count as tied
  (:data:`TIE_TOLERANCE`);
- uniformly at random (:func:`argmax_random`, :func:`random_among`): bandits and exploring agents,
  where always taking the lowest index would bias what is tried.

A disallowed action is masked before the choice (:func:`masked`), so it is never chosen. The
compiled tabular driver has its own scalar ``argmax_random`` (numba, ``bellkit.tabular.step``);
these are the array versions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray

__all__ = [
    "TIE_TOLERANCE",
    "argmax_random",
    "epsilon_greedy_probabilities",
    "epsilon_greedy_weight",
    "first_true",
    "greedy",
    "improve",
    "masked",
    "masked_greedy",
    "near_best",
    "random_among",
    "row_max",
    "sample_rows",
]

#: Two action values closer than this (relative to their size) count as tied.
TIE_TOLERANCE = 1e-12


def epsilon_greedy_weight(in_set: Any, allowed: Any, n_set: Any, n_allowed: Any, epsilon: float) -> Any:
    """The probability epsilon-greedy puts on an action (``epsilon`` spread, the rest on the greedy set).

    ``epsilon / n_allowed`` if the action is allowed, plus ``(1 - epsilon) / n_set`` if it is in the
    greedy set (of ``n_set`` tied actions). Written once for every caller: elementwise on numpy
    arrays here (:func:`epsilon_greedy_probabilities`), and on scalars in the compiled tabular and
    exploration kernels (``numba.extending.register_jitable`` of this very function).
    """
    return allowed * (epsilon / n_allowed) + in_set * ((1.0 - epsilon) / n_set)


def epsilon_greedy_probabilities(greedy_set: Any, epsilon: float, allowed: Any = None) -> FloatArray:
    """Epsilon-greedy's action probabilities ``(..., A)`` from the greedy sets ``(..., A)`` (bools).

    Args:
        greedy_set: Which actions are greedy (tied at the best) in each row; each row has one.
        epsilon: The exploration rate.
        allowed: Which actions may be taken (default: all).
    """
    in_set = np.asarray(greedy_set, dtype=bool)
    ok = np.ones_like(in_set) if allowed is None else np.asarray(allowed, dtype=bool)
    n_set = in_set.sum(axis=-1, keepdims=True)
    n_allowed = np.maximum(ok.sum(axis=-1, keepdims=True), 1)
    return np.asarray(epsilon_greedy_weight(in_set, ok, n_set, n_allowed, epsilon), dtype=np.float64)


#: Up to this many actions, row-wise max and argmax run column by column (numpy's reduction along
#: a short last axis is about ten times slower).
_COLUMNWISE_MAX_ACTIONS = 16


def masked(Q: FloatArray, allowed: np.ndarray | None) -> FloatArray:
    """``Q`` with ``-inf`` where ``allowed`` is False (``Q`` itself without a mask)."""
    if allowed is None:
        return Q
    return np.where(allowed, Q, -np.inf)


def row_max(Q: FloatArray) -> FloatArray:
    """``Q.max(axis=1)`` (the same numbers, NaN propagating), fast for few actions."""
    if Q.ndim != 2 or Q.shape[1] > _COLUMNWISE_MAX_ACTIONS or Q.shape[1] == 0:
        return np.asarray(Q.max(axis=1))
    best = np.array(Q[:, 0], dtype=Q.dtype)
    for a in range(1, Q.shape[1]):
        np.maximum(best, Q[:, a], out=best)
    return best


def first_true(mask: np.ndarray) -> IntArray:
    """``mask.argmax(axis=1)``: the first ``True`` column of each row (0 for none)."""
    if mask.shape[1] > _COLUMNWISE_MAX_ACTIONS:
        return np.asarray(mask.argmax(axis=1), dtype=np.int64)
    out = np.zeros(mask.shape[0], dtype=np.int64)
    for a in range(mask.shape[1] - 1, 0, -1):
        out[mask[:, a]] = a
    out[mask[:, 0]] = 0
    return out


def tie_threshold(best: FloatArray) -> FloatArray:
    """The least value tied with ``best`` (per row): ``best - TIE_TOLERANCE * max(1, |best|)``."""
    scale = np.maximum(1.0, np.abs(np.where(np.isfinite(best), best, 0.0)))
    return np.asarray(best - TIE_TOLERANCE * scale)


def near_best(Q: FloatArray) -> np.ndarray:
    """Mask ``(S, A)`` of the actions within :data:`TIE_TOLERANCE` (relative) of each row's best."""
    return np.asarray(tie_threshold(row_max(Q))[:, None] <= Q)


def greedy(Q: FloatArray) -> IntArray:
    """``argmax_a Q(s, a)`` for ``Q`` of shape ``(..., A)``, ties (within round-off) to the lowest index."""
    if Q.ndim != 2:
        return greedy(Q.reshape(-1, Q.shape[-1])).reshape(Q.shape[:-1])
    return first_true(near_best(Q))


def improve(Q: FloatArray, policy: IntArray) -> IntArray:
    """Policy iteration's improvement step: a greedy action, keeping ``policy[s]`` where it is tied for best.

    Keeping the current action among ties is what stops policy iteration from cycling between
    equally good policies; elsewhere the lowest greedy index is taken, as in :func:`greedy`.
    """
    threshold = tie_threshold(row_max(Q))
    switch = np.flatnonzero(~(Q[np.arange(Q.shape[0]), policy] >= threshold))
    improved = np.array(policy, dtype=np.int64)
    if switch.size:
        improved[switch] = first_true(Q[switch] >= threshold[switch, None])
    return improved


def random_among(mask: np.ndarray, rng: np.random.Generator) -> IntArray:
    """One ``True`` column per row, uniformly (random numbers only for rows with more than one)."""
    choice = np.argmax(mask, axis=1)
    tied = np.flatnonzero(mask.sum(axis=1) > 1)
    if tied.size:
        choice[tied] = np.argmax(rng.random((tied.size, mask.shape[1])) * mask[tied], axis=1)
    return np.asarray(choice)


def sample_rows(P: FloatArray, rng: np.random.Generator) -> IntArray:
    """One column per row of the probabilities ``P`` ``(n, k)``, by inverse CDF (one uniform per row)."""
    u = rng.random((P.shape[0], 1))
    return np.asarray(np.minimum((np.cumsum(P, axis=1) < u).sum(axis=1), P.shape[1] - 1), dtype=np.int64)


def argmax_random(values: FloatArray, rng: np.random.Generator) -> IntArray:
    """Row-wise argmax with exact ties broken uniformly at random (random numbers only for tied rows)."""
    return random_among(values == values.max(axis=1, keepdims=True), rng)


def masked_greedy(q: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
    """``argmax_a Q(s, a)`` per row over the allowed actions, exact ties to the lowest index.

    No tolerance: this is the host's copy of a network's ``jnp.argmax`` and must pick what the
    device picks, bit for bit.
    """
    choice: np.ndarray = np.argmax(masked(q, allowed), axis=1).astype(np.int32)
    return choice
