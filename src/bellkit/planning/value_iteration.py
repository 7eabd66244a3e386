"""Value iteration on Q: the lecture's Algorithm 1, with a stopping rule that certifies its answer.

Algorithm 1 (Value Iteration for the Q function)::

    Initialize Q^1(s, a) = 0 for all s, a
    for t = 1, 2, ...
        for s in S, a in A
            Q^{t+1}(s, a) = R(s, a) + gamma * sum_s' T(s, a, s') max_a' Q^t(s', a')

Since only ``max_a' Q^t`` enters the update, the loop carries ``V^t = max_a Q^t`` and forms
``Q`` in full only when asked to record the iterates (or for the final answer). On large sparse
models the sweep runs in a compiled, multi-threaded kernel that never stores ``Q``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from bellkit._interrupt import interruptible
from bellkit._types import FloatArray
from bellkit.choice import greedy
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import (
    COMPILED_MIN_NNZ,
    Stopping,
    certified_iteration,
    check_args,
    finish_iterates,
    finite_mdp_only,
    uniform_or_empty,
)
from bellkit.planning.bellman import masked_rewards, q_backup, state_values
from bellkit.planning.checks import raise_if_diverging, require_finite_values
from bellkit.planning.sharded import ShardedMDP
from bellkit.planning.solution import Solution

__all__ = ["gauss_seidel_value_iteration", "value_iteration"]

Backend = Literal["auto", "numpy", "numba", "ray"]


#: Stored transitions from which one sweep runs where Ctrl-C can stop it (bellkit._interrupt).
INTERRUPTIBLE_NNZ = 1_000_000


def value_iteration(
    mdp: FiniteMDP | ShardedMDP,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    stopping: Stopping = "span",
    record: bool = False,
    backend: Backend = "auto",
    callback: Callable[[int, float], None] | None = None,
    workers: int | None = None,
    address: str | None = None,
) -> Solution:
    """Solve ``Q* = R + gamma T max Q*`` by value iteration (the lecture's Algorithm 1).

    Stopping rules (``gamma < 1``, ``c = gamma / (1 - gamma)``, ``d = V^{t+1} - V^t``):

    * ``"span"`` (default): the MacQueen bounds
      ``V^{t+1} + c min d <= V* <= V^{t+1} + c max d`` hold at every sweep. Iteration stops once
      ``c (max d - min d) / 2 <= tol`` and the midpoint ``V^{t+1} + c (max d + min d) / 2`` is
      returned: it is within ``tol`` of ``V*``. The span of ``d`` shrinks with the second
      eigenvalue of the dynamics, often far faster than ``gamma``, so this needs far fewer sweeps
      than the sup-norm rule on most problems (see ``benchmarks/README.md``).
    * ``"sup"``: stops once ``c ||d||_inf <= tol``; then ``||V^{t+1} - V*|| <= tol``.

    The returned ``Q = R + gamma T V`` and ``V = max_a Q`` come from one more backup of the
    certified values, so ``||V - V*||_inf <= gamma tol`` and ``||Q - Q*||_inf <= gamma tol``
    (``solution.error_bound`` holds the bound actually reached). The greedy policy's
    suboptimality is bounded a posteriori by ``c * span(L V' - V')`` (MacQueen again), reported
    as ``solution.policy_gap_bound``; it is at most ``2 gamma tol`` after the span rule.

    At ``gamma = 1`` (episodic tasks with terminal states) no such bound exists: iteration stops
    once ``||d||_inf <= tol`` and ``error_bound`` is ``nan``. Use policy iteration for exact values.

    Args:
        mdp: The model.
        tol: Requested accuracy of ``V`` in the sup norm.
        max_iterations: Sweep limit; if reached, ``converged`` is false.
        stopping: ``"span"`` or ``"sup"`` (ignored at ``gamma = 1``).
        record: Keep every iterate ``Q^1, Q^2, ...`` in ``solution.history`` (``history[0]`` is
            ``Q^1 = 0``, ``history[t]`` is the lecture's ``Q^{t+1}``).
        backend: ``"numba"`` (compiled sparse sweep), ``"numpy"``, ``"ray"`` (the sweep on Ray
            actors holding blocks of rows: see :func:`~bellkit.planning.sharded.ray_value_iteration`),
            or ``"auto"`` (numba for sparse models with at least 200,000 stored probabilities,
            unless recording; ray for a :class:`~bellkit.planning.ShardedMDP`).
        callback: Called as ``callback(t, residual)`` after every sweep (progress bars).
        workers: With ``backend="ray"``: how many actors (default: one per block, at most the
            cluster's CPUs).
        address: With ``backend="ray"``: the Ray cluster to join (default: the running one, or a
            local one started for this call).

    Returns:
        A :class:`Solution` with ``method="value_iteration"``.

    Raises:
        ValueError: For a bad argument, or at ``gamma = 1`` a state whose value would be infinite.

    References:
        Puterman, Markov Decision Processes (1994), Section 6.6.3 (bounds and stopping rules);
        MacQueen, "A modified dynamic programming method for Markovian decision problems",
        J. Math. Anal. Appl. 14 (1966).
    """
    if backend == "ray" or isinstance(mdp, ShardedMDP):
        if backend not in ("ray", "auto"):
            raise ValueError(f"a ShardedMDP is solved with backend='ray', got backend={backend!r}")
        if record:
            raise ValueError(
                "record=True keeps every iterate in memory; it is not available with backend='ray'"
            )
        from bellkit.planning.sharded import ray_value_iteration

        return ray_value_iteration(mdp, tol, max_iterations, stopping, workers, address, callback)
    if workers is not None or address is not None:
        raise ValueError("workers and address apply to backend='ray' only")
    check_args(tol, max_iterations, stopping)
    require_finite_values(mdp)
    sweep = _sweeper(mdp, backend, record)
    history = [np.zeros((mdp.n_states, mdp.n_actions))] if record else None

    def step(V: FloatArray) -> tuple[FloatArray, FloatArray]:
        if history is not None:
            Q = q_backup(mdp, V)  # Q^{t+1} = R + gamma T max_a' Q^t
            history.append(Q)
            V_next = state_values(Q)
        else:
            V_next = sweep(V)
        return V_next, V_next - V

    def diverging(V: FloatArray, t: int) -> None:
        raise_if_diverging(mdp, greedy(q_backup(mdp, V)), "value iteration", t)

    V0 = np.zeros(mdp.n_states)  # V^1 = max_a Q^1 = 0
    it = certified_iteration(
        step, V0, mdp.gamma, tol, max_iterations, stopping, callback, diverging=diverging
    )
    return finish_iterates(mdp, it, "value_iteration", history)


@finite_mdp_only
def gauss_seidel_value_iteration(
    mdp: FiniteMDP,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Value iteration with in-place (Gauss-Seidel) updates, states in index order.

    Each state's update uses the values already updated in this sweep. The Gauss-Seidel operator
    is a ``gamma``-contraction with fixed point ``V*``, so the sup-norm rule certifies the result:
    stop once ``gamma / (1 - gamma) ||V^{t+1} - V^t||_inf <= tol``. Returns like
    :func:`value_iteration` (one final backup; ``error_bound <= gamma tol``).

    Args:
        mdp: The model.
        tol: Requested accuracy of ``V``.
        max_iterations: Sweep limit.
        callback: Called as ``callback(t, residual)`` after every sweep.

    Returns:
        A :class:`Solution` with ``method="gauss_seidel"``.

    References:
        Puterman, Markov Decision Processes (1994), Section 6.3.3.
    """
    from bellkit.planning._kernels import gauss_seidel_sweep_csr

    check_args(tol, max_iterations, "sup")
    require_finite_values(mdp)
    gamma = mdp.gamma
    T = mdp.csr()
    R_flat = np.ascontiguousarray(masked_rewards(mdp).ravel())
    uniform = uniform_or_empty(mdp)

    call = interruptible if T.nnz >= INTERRUPTIBLE_NNZ else (lambda _what, fn, *args: fn(*args))

    def step(V: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One in-place sweep; its largest change stands for ``d`` (the sup-norm rule reads only that)."""
        args = (T.indptr, T.indices, T.data, R_flat, gamma, V, mdp.terminal, mdp.n_actions, uniform)
        return V, np.array([float(call("solve", gauss_seidel_sweep_csr, *args))])

    def diverging(V: FloatArray, t: int) -> None:
        raise_if_diverging(mdp, greedy(q_backup(mdp, V)), "Gauss-Seidel", t)

    V0 = np.zeros(mdp.n_states)
    it = certified_iteration(step, V0, gamma, tol, max_iterations, "sup", callback, diverging=diverging)
    return finish_iterates(mdp, it, "gauss_seidel")


def _sweeper(mdp: FiniteMDP, backend: Backend, record: bool) -> Callable[[FloatArray], FloatArray]:
    """``V -> L V`` by the chosen backend."""
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend must be 'auto', 'numpy', 'numba' or 'ray', got {backend!r}")
    use_numba = backend == "numba" or (
        backend == "auto" and not record and mdp.is_sparse and mdp.nnz >= COMPILED_MIN_NNZ
    )
    if not use_numba:
        return lambda V: state_values(q_backup(mdp, V))

    from bellkit.planning._kernels import bellman_max_csr

    T = mdp.csr()
    R_flat = np.ascontiguousarray(masked_rewards(mdp).ravel())
    terminal, A, gamma = mdp.terminal, mdp.n_actions, mdp.gamma
    buffers = [np.empty(mdp.n_states), np.empty(mdp.n_states)]
    uniform = uniform_or_empty(mdp)

    # A sweep of a large model takes seconds: run it so that Ctrl-C is seen at once (a helper
    # thread costs about 0.1 ms, nothing beside such a sweep, too much beside a small one's).
    call = interruptible if T.nnz >= INTERRUPTIBLE_NNZ else (lambda _what, fn, *args: fn(*args))

    def sweep(V: FloatArray) -> FloatArray:
        out = buffers[0] if buffers[0] is not V else buffers[1]
        mean_v = float(V.mean()) if uniform.size else 0.0
        call(
            "solve",
            bellman_max_csr,
            T.indptr,
            T.indices,
            T.data,
            R_flat,
            gamma,
            V,
            terminal,
            A,
            out,
            uniform,
            mean_v,
        )
        return out

    return sweep
