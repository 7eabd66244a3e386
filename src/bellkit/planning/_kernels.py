"""Compiled Bellman sweeps (numba) for large sparse models.

Each kernel has a plain-numpy reference in :mod:`bellkit.planning.bellman`; the tests compare them.
Compiled code is cached on disk (``cache=CACHE``, see :mod:`bellkit._cache`), so only the first use
on a machine compiles.

Each row's sum runs in index order, as scalar code. Letting LLVM reassociate it
(``fastmath={"reassoc"}``) vectorises the loop with gather instructions, which measured 20%
faster on one host and 2.7x slower on another (2026-12-16, S = 10^6: 0.60 s against 0.22 s per
sweep on 2 threads); the scalar loop is the robust choice, and its results are the sequential
sums, deterministic everywhere.

The row backup is written once (:func:`row_backup`, and :func:`state_backup` over a state's rows);
the sweeps call it, inlined by numba (``inline="always"``: left to LLVM the call stayed, and a
sweep took 2.5x (Gauss-Seidel 5x) as long, S = 200,000, 2026-12-17).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bellkit._cache import numba_cache

#: numba's on-disk cache, where a writable folder exists (bellkit._cache).
CACHE = numba_cache()


@njit(cache=CACHE, nogil=True, inline="always")
def row_backup(indptr, indices, data, R_flat, gamma, V, row, uniform, mass, count):  # type: ignore[no-untyped-def]
    """``R[row] + gamma * (sum_k T[row, k] V[k] + uniform[row] * mass / count)``: one row's backup.

    The one compiled row backup, called by every sweep below. The sum runs in index order;
    ``mass / count`` is the mean of ``V`` (``count = 1`` when the caller passes the mean itself);
    ``uniform`` is empty for a model without a uniform part.
    """
    acc = 0.0
    for k in range(indptr[row], indptr[row + 1]):
        acc += data[k] * V[indices[k]]
    if uniform.shape[0] > 0:
        acc += uniform[row] * mass / count
    return R_flat[row] + gamma * acc


@njit(cache=CACHE, nogil=True, inline="always")
def state_backup(indptr, indices, data, R_flat, gamma, V, s, n_actions, uniform, mass, count):  # type: ignore[no-untyped-def]
    """``max_a`` of :func:`row_backup` over the rows ``s*A .. s*A + A - 1`` of state ``s``."""
    best = -np.inf
    for a in range(n_actions):
        q = row_backup(indptr, indices, data, R_flat, gamma, V, s * n_actions + a, uniform, mass, count)
        if q > best:
            best = q
    return best


@njit(parallel=True, cache=CACHE, nogil=True)
def bellman_max_csr(indptr, indices, data, R_flat, gamma, V, terminal, n_actions, out, uniform, mean_v):  # type: ignore[no-untyped-def]
    """``out[s] = max_a R[s, a] + gamma * (sum_k T[s*A + a, k] V[k] + uniform[s*A + a] * mean_v)``.

    0 at terminal states. ``uniform`` is the uniform part of each row (an empty array for none);
    ``mean_v`` is the mean of ``V`` over all states.
    """
    for s in prange(out.shape[0]):
        if terminal[s]:
            out[s] = 0.0
        else:
            out[s] = state_backup(indptr, indices, data, R_flat, gamma, V, s, n_actions, uniform, mean_v, 1.0)


@njit(cache=CACHE, nogil=True)
def gauss_seidel_sweep_csr(indptr, indices, data, R_flat, gamma, V, terminal, n_actions, uniform):  # type: ignore[no-untyped-def]
    """One in-place Gauss-Seidel sweep over states in index order; returns ``max |change|``."""
    n_states = V.shape[0]
    total = 0.0
    if uniform.shape[0] > 0:
        for s in range(n_states):
            total += V[s]
    largest = 0.0
    for s in range(n_states):
        if terminal[s]:
            continue
        best = state_backup(indptr, indices, data, R_flat, gamma, V, s, n_actions, uniform, total, n_states)
        change = abs(best - V[s])
        if change > largest:
            largest = change
        total += best - V[s]
        V[s] = best
    return largest


@njit(parallel=True, cache=CACHE, nogil=True)
def policy_sweep_csr(  # type: ignore[no-untyped-def]
    indptr, indices, data, R_flat, gamma, V, terminal, n_actions, policy, out, uniform, mean_v
):
    """``out = R_pi + gamma T_pi V`` for a deterministic policy (0 at terminal states)."""
    for s in prange(out.shape[0]):
        if terminal[s]:
            out[s] = 0.0
        else:
            row = s * n_actions + policy[s]
            out[s] = row_backup(indptr, indices, data, R_flat, gamma, V, row, uniform, mean_v, 1.0)


@njit(cache=CACHE, nogil=True)
def finite_horizon_policy_q(indptr, indices, data, R_flat, gamma, terminal, pi, keep, out, uniform):  # type: ignore[no-untyped-def]
    """The finite-horizon value of a policy: ``Q_t`` with ``H - t`` steps to go, ``H = pi.shape[0]``.

    ``Q_t(s, a) = R(s, a) + gamma sum_s' T(s' | s, a) V_{t+1}(s')`` (:func:`row_backup`),
    ``V_t(s) = sum_a pi[t, s, a] Q_t(s, a)``, ``V_H = 0``, terminal states worth 0. ``out[t]``
    receives ``Q_t`` for ``t < keep`` (``out`` zeroed by the caller, ``(keep, S, A)``). Returns
    ``V_0``.
    """
    H, S, A = pi.shape
    V = np.zeros(S)
    V_next = np.zeros(S)
    for t in range(H - 1, -1, -1):
        mass = 0.0
        if uniform.shape[0] > 0:
            for s in range(S):
                mass += V[s]
        for s in range(S):
            v = 0.0
            if not terminal[s]:
                for a in range(A):
                    q = row_backup(indptr, indices, data, R_flat, gamma, V, s * A + a, uniform, mass, S)
                    if t < keep:
                        out[t, s, a] = q
                    v += pi[t, s, a] * q
            V_next[s] = v
        V, V_next = V_next, V
    return V


@njit(cache=CACHE, nogil=True)
def acyclic_policy_solve(indptr, indices, data, rows, b, gamma, fixed, out):  # type: ignore[no-untyped-def]
    """Solve ``(I - gamma T) x = b`` by substitution when ``T``'s graph has no cycle but self-loops.

    Row ``s`` of ``T`` (a policy's transition matrix) is row ``rows[s]`` of the CSR arrays (for a
    deterministic policy, ``s * A + pi(s)`` of the model's ``T``); states in ``fixed`` have ``x = 0``
    (terminal states) and their rows are ignored. A depth-first search solves each state after
    all its successors (post-order), ``x[s] = (b[s] + gamma sum_{s' != s} T[s, s'] x[s']) /
    (1 - gamma T[s, s])``: O(nnz), no fill, exact however close ``gamma`` is to 1.

    Returns:
        ``True`` if every state was solved; ``False`` if the graph has a cycle (``out`` is then
        incomplete).
    """
    n = b.shape[0]
    state = np.zeros(n, dtype=np.int8)  # 0 unvisited, 1 on the search path, 2 solved
    stack = np.empty(n, dtype=np.int64)
    edge = np.empty(n, dtype=np.int64)  # next entry of the row to look at, per stack level
    for s in range(n):
        if fixed[s]:
            out[s] = 0.0
            state[s] = 2
    for root in range(n):
        if state[root] != 0:
            continue
        depth = 0
        stack[0] = root
        edge[0] = indptr[rows[root]]
        state[root] = 1
        while depth >= 0:
            s = stack[depth]
            end = indptr[rows[s] + 1]
            k = edge[depth]
            descended = False
            while k < end:
                j = indices[k]
                k += 1
                if j == s or data[k - 1] == 0.0 or state[j] == 2:
                    continue
                if state[j] == 1:
                    return False  # a cycle
                edge[depth] = k
                depth += 1
                stack[depth] = j
                edge[depth] = indptr[rows[j]]
                state[j] = 1
                descended = True
                break
            if descended:
                continue
            acc = b[s]
            diag = 0.0
            for kk in range(indptr[rows[s]], end):
                j = indices[kk]
                if j == s:
                    diag += data[kk]
                elif not fixed[j]:
                    acc += gamma * data[kk] * out[j]
            out[s] = acc / (1.0 - gamma * diag)
            state[s] = 2
            depth -= 1
    return True
