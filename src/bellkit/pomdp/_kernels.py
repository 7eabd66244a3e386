"""The POMDP solvers' inner loops, compiled: the pruning program, the point backup, the sawtooth.

**The pruning program**, ``max_b min_j (alpha - beta_j) . b`` over the belief simplex, is the
value of a matrix game whose row player picks the belief. With the payoffs shifted to
``H = G + c >= 1`` (``G[s, j] = alpha(s) - beta_j(s)``) it is ``1 / z - c``, ``z`` the optimum of
``max 1'y`` subject to ``H y <= 1``, ``y >= 0``: a program whose slack basis is feasible, solved
here by the tableau simplex with Bland's rule (no cycling); the belief is the optimal dual prices,
normalised. The programs of Lark's filter are tiny (``|S|`` rows, one column per vector kept), so a
call costs microseconds where a general solver's set-up costs milliseconds.

**The point backup at a belief** (:func:`belief_backup`, :func:`belief_backups` over many) and the
belief's successors (:func:`successors`) read ``T`` as one CSR of rows ``s * A + a`` and only the
belief's support: PBVI and HSVI call them through :class:`bellkit.pomdp.bounds.Backups`.
**HSVI's upper bound**: the sawtooth interpolation over points stored by their supports
(:func:`sawtooth`) and the upper bound's action values at a belief (:func:`upper_q`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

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
def prune_sorted(V, tol, pointwise=False):  # type: ignore[no-untyped-def]
    """Lark's filter on ``V`` sorted lexicographically largest first: a mask of the vectors kept.

    First pointwise domination (a vector no better anywhere than an earlier one, or beaten by a
    later one everywhere, goes; with ``pointwise``, that is all); then the corners' best vectors
    are kept without a program, and each remaining one either yields a witness belief (where the
    best remaining vector is kept) or is shown useless by :func:`game_advantage`.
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
    if pointwise:
        mask = np.zeros(n, dtype=np.bool_)
        mask[alive[:n_alive]] = True
        return mask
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


@njit(cache=CACHE, nogil=True)
def sawtooth(B, base, indptr, indices, data, excess):  # type: ignore[no-untyped-def]
    """HSVI's sawtooth bound at each row of ``B``: ``min(base, min_i base + phi_i excess_i)``.

    ``phi_i = min_{s in supp(b_i)} b(s) / b_i(s)``, the points ``b_i`` stored by their supports
    (CSR: ``indptr``, ``indices``, ``data``), so a point costs its support, not ``|S|``; ``base``
    is the corners' plane at each row and ``excess_i <= 0`` each point's value below that plane.
    """
    m = B.shape[0]
    n = indptr.size - 1
    out = np.empty(m)
    for r in range(m):
        best = base[r]
        for i in range(n):
            phi = np.inf
            for k in range(indptr[i], indptr[i + 1]):
                x = B[r, indices[k]] / data[k]
                if x < phi:
                    phi = x
                    if phi == 0.0:
                        break
            v = base[r] + phi * excess[i]
            if v < best:
                best = v
        out[r] = best
    return out


@njit(cache=CACHE, nogil=True)
def propagate(b, a, n_actions, indptr, indices, data, out):  # type: ignore[no-untyped-def]
    """``out[s'] = sum_s b(s) T[s, a, s']`` (``T``: the CSR of rows ``s * A + a``), over ``b``'s support."""
    out[:] = 0.0
    for s in range(b.size):
        if b[s] > 0.0:
            r = s * n_actions + a
            for k in range(indptr[r], indptr[r + 1]):
                out[indices[k]] += b[s] * data[k]


@njit(cache=CACHE, nogil=True)
def successors(b, a, n_actions, indptr, indices, data, Z):  # type: ignore[no-untyped-def]
    """``P(o | b, a)`` ``(O,)`` and the belief after each observation ``(O, S)`` (0 where ``P = 0``)."""
    S, n_obs = b.size, Z.shape[2]
    bT = np.empty(S)
    propagate(b, a, n_actions, indptr, indices, data, bT)
    p = np.zeros(n_obs)
    nxt = np.zeros((n_obs, S))
    for s in range(S):
        if bT[s] > 0.0:
            for o in range(n_obs):
                x = bT[s] * Z[a, s, o]
                nxt[o, s] = x
                p[o] += x
    for o in range(n_obs):
        if p[o] > 0.0:
            nxt[o] /= p[o]
    return p, nxt


@njit(cache=CACHE, nogil=True)
def belief_backup(b, n_actions, indptr, indices, data, Z, R, Gamma, gamma):  # type: ignore[no-untyped-def]
    """The exact backup of the vectors ``Gamma`` at one belief: ``(vector, action)``.

    ``alpha_b = max_a [R_a + gamma sum_o M_ao alpha_ao]``, ``alpha_ao`` the vector best at
    ``b M_ao = (b T_a) Z(o | ., a)`` (ties to the lowest index, actions likewise). One belief
    costs ``T``'s entries and ``K |supp(b T_a)|`` per ``(a, o)``; ``M_ao`` is never formed.
    """
    S, n_obs, K = b.size, Z.shape[2], Gamma.shape[0]
    bT = np.empty(S)
    support = np.empty(S, dtype=np.int64)
    vec = np.empty(S)
    best_vec = np.zeros(S)
    best_value = -np.inf
    best_a = 0
    for a in range(n_actions):
        propagate(b, a, n_actions, indptr, indices, data, bT)
        m = 0
        for s in range(S):
            if bT[s] > 0.0:
                support[m] = s
                m += 1
        for s in range(S):
            vec[s] = R[s, a]
        for o in range(n_obs):
            k_best, v_best = 0, -np.inf
            for k in range(K):
                v = 0.0
                for i in range(m):
                    s2 = support[i]
                    v += bT[s2] * Z[a, s2, o] * Gamma[k, s2]
                if v > v_best:
                    k_best, v_best = k, v
            for s in range(S):
                r = s * n_actions + a
                acc = 0.0
                for j in range(indptr[r], indptr[r + 1]):
                    s2 = indices[j]
                    acc += data[j] * Z[a, s2, o] * Gamma[k_best, s2]
                vec[s] += gamma * acc
        value = 0.0
        for s in range(S):
            value += b[s] * vec[s]
        if value > best_value:
            best_value, best_a = value, a
            best_vec[:] = vec
    return best_vec, best_a


@njit(cache=CACHE, nogil=True, parallel=True)
def belief_backups(B, n_actions, indptr, indices, data, Z, R, Gamma, gamma):  # type: ignore[no-untyped-def]
    """:func:`belief_backup` at every row of ``B``, the rows shared between the cores."""
    n, S = B.shape
    vectors = np.empty((n, S))
    actions = np.empty(n, dtype=np.int64)
    for i in prange(n):
        vectors[i], actions[i] = belief_backup(B[i], n_actions, indptr, indices, data, Z, R, Gamma, gamma)
    return vectors, actions


@njit(cache=CACHE, nogil=True)
def upper_q(  # type: ignore[no-untyped-def]
    b, n_actions, indptr, indices, data, Z, R, gamma, corners, u_indptr, u_indices, u_data, u_excess
):
    """``Q_upper(b, a) = b . R_a + gamma sum_o P(o | b, a) V(b_ao)`` for every action, ``V`` the sawtooth."""
    q = np.empty(n_actions)
    for a in range(n_actions):
        p, nxt = successors(b, a, n_actions, indptr, indices, data, Z)
        values = sawtooth(nxt, nxt @ corners, u_indptr, u_indices, u_data, u_excess)
        total = 0.0
        for s in range(b.size):
            total += b[s] * R[s, a]
        for o in range(p.size):
            total += gamma * p[o] * values[o]
        q[a] = total
    return q
