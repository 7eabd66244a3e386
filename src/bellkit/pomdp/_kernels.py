"""The pruning program, compiled: ``max_b min_j (alpha - beta_j) . b`` over the belief simplex.

That is the value of a matrix game whose row player picks the belief. With the payoffs shifted to
``H = G + c >= 1`` (``G[s, j] = alpha(s) - beta_j(s)``) it is ``1 / z - c``, ``z`` the optimum of
``max 1'y`` subject to ``H y <= 1``, ``y >= 0``: a program whose slack basis is feasible, solved
here by the tableau simplex with Bland's rule (no cycling); the belief is the optimal dual prices,
normalised. The programs of Lark's filter are tiny (``|S|`` rows, one column per vector kept), so a
call costs microseconds where a general solver's set-up costs milliseconds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bellkit._cache import numba_cache

CACHE = numba_cache()

_EPS = 1e-12


@njit(cache=CACHE, nogil=True)
def game_advantage(alpha, others, belief):  # type: ignore[no-untyped-def]
    """``max_b min_j (alpha - others[j]) . b``; writes the maximising belief into ``belief``.

    ``others`` is ``(J, S)`` with ``J >= 1``. Returns the advantage.
    """
    J, S = others.shape
    low = np.inf
    for j in range(J):
        for s in range(S):
            g = alpha[s] - others[j, s]
            if g < low:
                low = g
    c = 1.0 - low
    width = J + S + 1
    tab = np.zeros((S + 1, width))
    for s in range(S):
        for j in range(J):
            tab[s, j] = alpha[s] - others[j, s] + c
        tab[s, J + s] = 1.0
        tab[s, width - 1] = 1.0
    for j in range(J):
        tab[S, j] = -1.0
    basis = np.empty(S, dtype=np.int64)
    for s in range(S):
        basis[s] = J + s
    for _ in range(100 * (S + J) + 1000):
        enter = -1
        for k in range(J + S):  # Bland: the first improving column
            if tab[S, k] < -_EPS:
                enter = k
                break
        if enter < 0:
            break
        leave, best = -1, np.inf
        for s in range(S):
            a = tab[s, enter]
            if a > _EPS:
                ratio = tab[s, width - 1] / a
                if ratio < best - _EPS or (
                    abs(ratio - best) <= _EPS and leave >= 0 and basis[s] < basis[leave]
                ):
                    best, leave = ratio, s
        if leave < 0:  # unbounded: impossible with H >= 1, kept as a guard
            return np.inf
        pivot = tab[leave, enter]
        for k in range(width):
            tab[leave, k] /= pivot
        for r in range(S + 1):
            if r != leave:
                f = tab[r, enter]
                if f != 0.0:
                    for k in range(width):
                        tab[r, k] -= f * tab[leave, k]
        basis[leave] = enter
    z = tab[S, width - 1]
    total = 0.0
    for s in range(S):
        x = max(tab[S, J + s], 0.0)
        belief[s] = x
        total += x
    for s in range(S):
        belief[s] /= total
    return 1.0 / z - c


@njit(cache=CACHE, nogil=True)
def _best_at(V, candidates, n_candidates, b, tol):  # type: ignore[no-untyped-def]
    """The position in ``candidates`` of the best vector at ``b``; ties to the earliest (``V`` is sorted)."""
    top, pick = -np.inf, 0
    for i in range(n_candidates):
        score = 0.0
        for s in range(V.shape[1]):
            score += V[candidates[i], s] * b[s]
        if score > top + tol:
            top, pick = score, i
    return pick


@njit(cache=CACHE, nogil=True, inline="always")
def _covers(V, j, k, tol):  # type: ignore[no-untyped-def]
    """Whether vector ``j`` is at least vector ``k`` everywhere (within ``tol``): pointwise domination."""
    for s in range(V.shape[1]):  # noqa: SIM110 (a loop numba compiles; all() of a generator it does not)
        if V[j, s] < V[k, s] - tol:
            return False
    return True


@njit(cache=CACHE, nogil=True)
def prune_sorted(V, tol):  # type: ignore[no-untyped-def]
    """Lark's filter on ``V`` sorted lexicographically largest first: a mask of the vectors kept.

    First pointwise domination (a vector no better anywhere than an earlier one, or beaten by a
    later one everywhere, goes); then the corners' best vectors are kept without a program, and
    each remaining one either yields a witness belief (where the best remaining vector is kept) or
    is shown useless by :func:`game_advantage`.
    """
    n, S = V.shape
    alive = np.empty(n, dtype=np.int64)
    n_alive = 0
    for k in range(n):
        dominated = False
        for i in range(n_alive):
            if _covers(V, alive[i], k, tol):
                dominated = True
                break
        if dominated:
            continue
        m = 0
        for i in range(n_alive):  # drop the earlier ones k beats everywhere
            j = alive[i]
            if not _covers(V, k, j, tol):
                alive[m] = j
                m += 1
        n_alive = m
        alive[n_alive] = k
        n_alive += 1
    alive[:n_alive].sort()
    keep = np.zeros(n, dtype=np.bool_)
    kept = np.empty((n_alive, S))
    n_kept = 0
    frontier = alive[:n_alive].copy()
    n_front = n_alive
    b = np.zeros(S)
    for s in range(S):  # the corners are free witnesses
        if n_front == 0:
            break
        b[:] = 0.0
        b[s] = 1.0
        i = _best_at(V, frontier, n_front, b, tol)
        j = frontier[i]
        keep[j] = True
        kept[n_kept] = V[j]
        n_kept += 1
        frontier[i] = frontier[n_front - 1]
        n_front -= 1
        frontier[:n_front].sort()
    while n_front > 0:
        k = frontier[n_front - 1]
        gain = game_advantage(V[k], kept[:n_kept], b)
        if gain <= tol:
            n_front -= 1
            continue
        i = _best_at(V, frontier, n_front, b, tol)
        j = frontier[i]
        keep[j] = True
        kept[n_kept] = V[j]
        n_kept += 1
        for t in range(i, n_front - 1):  # keep the frontier in order
            frontier[t] = frontier[t + 1]
        n_front -= 1
    return keep
