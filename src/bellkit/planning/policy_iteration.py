"""Policy iteration (Howard) with exact evaluation, and modified policy iteration."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.choice import greedy, improve
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import (
    COMPILED_MIN_NNZ,
    certified_iteration,
    check_args,
    finish,
    finish_iterates,
    finite_mdp_only,
    uniform_or_empty,
)
from bellkit.planning.bellman import (
    initial_policy_of,
    masked_rewards,
    policy_model,
    policy_uniform,
    q_backup,
    state_values,
)
from bellkit.planning.checks import raise_if_diverging, require_finite_values
from bellkit.planning.evaluation import PolicyEvaluator, policy_sweeps
from bellkit.planning.howard import howard, proper_policy
from bellkit.planning.solution import Solution
from bellkit.specs import check_count, check_number

__all__ = ["inexact_policy_iteration", "modified_policy_iteration", "policy_iteration", "proper_policy"]


@finite_mdp_only
def policy_iteration(
    mdp: FiniteMDP,
    initial_policy: Any = None,
    max_iterations: int = 10_000,
    callback: Callable[[int, float], None] | None = None,
    criterion: Literal["discounted", "average"] = "discounted",
) -> Solution:
    """Howard's policy iteration: exact evaluation, then greedy improvement, until stable.

    Each step solves the Bellman equations of the current policy exactly
    (:func:`~bellkit.planning.evaluate_policy`) and switches each state to a greedy action,
    keeping the current action when it is tied for best (so the loop cannot cycle). It stops when
    no state changes; the final policy is greedy in the final ``Q`` with ties to the lowest index.

    ``error_bound`` is ``gamma`` times the a posteriori bound ``||L V - V||_inf / (1 - gamma)``
    (round-off only); ``nan`` at ``gamma = 1``.

    Args:
        mdp: The model.
        initial_policy: Deterministic starting policy ``(S,)``. Default: greedy in ``R`` when
            ``gamma < 1``; at ``gamma = 1`` a proper policy (one that reaches a terminal state
            with probability 1 from every state that can), see :func:`proper_policy`.
        max_iterations: Limit on improvement steps.
        callback: Called as ``callback(k, states_changed)`` after every improvement step.
        criterion: ``"discounted"``, or ``"average"`` for the long-run reward per step of a
            unichain model (``gamma`` ignored; see
            :func:`~bellkit.planning.average_reward.policy_iteration_average`).

    Returns:
        A :class:`Solution` with ``method="policy_iteration"``; ``residuals[k]`` is the number of
        states whose action changed at step ``k``.

    Raises:
        ValueError: For an unknown ``criterion``, a malformed ``initial_policy``, or (average
            criterion) a multichain model.

    References:
        Howard, Dynamic Programming and Markov Processes (1960); Puterman (1994), Section 6.4.
    """
    if criterion == "average":
        from bellkit.planning.average_reward import policy_iteration_average

        return policy_iteration_average(mdp, initial_policy, max_iterations, callback=callback)
    if criterion != "discounted":
        raise ValueError(f"criterion must be 'discounted' or 'average', got {criterion!r}")
    require_finite_values(mdp)
    if initial_policy is None:
        policy = proper_policy(mdp) if mdp.gamma == 1 else greedy(masked_rewards(mdp))
    else:
        policy = initial_policy_of(mdp, initial_policy)
    evaluate = PolicyEvaluator(mdp)
    V, policy, k, converged, changes = howard(
        evaluate, lambda V: q_backup(mdp, V), policy, max_iterations, callback
    )
    rule = "policy-stable" if converged else "max-iterations"
    return finish(mdp, V, exact_bound(mdp, V), k, converged, changes, rule, "policy_iteration", None)


@finite_mdp_only
def modified_policy_iteration(
    mdp: FiniteMDP,
    tol: float = 1e-6,
    sweeps: int = 20,
    max_iterations: int = 100_000,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Modified policy iteration: greedy improvement, then ``sweeps`` partial evaluation sweeps.

    Starting from a lower bound on ``V*`` (so the iterates increase monotonically), each step
    computes ``L V`` and its greedy policy, tests the same MacQueen span bound as
    :func:`~bellkit.planning.value_iteration`, and then applies ``T_pi`` ``sweeps`` times.
    ``sweeps=0`` is value iteration; ``sweeps -> inf`` is policy iteration. Returns values within
    ``gamma tol`` of ``V*`` (``gamma < 1``); at ``gamma = 1`` it stops on ``||L V - V||_inf <= tol``.

    Args:
        mdp: The model.
        tol: Requested accuracy of ``V``.
        sweeps: Partial evaluation sweeps per improvement (``m`` in Puterman).
        max_iterations: Limit on improvement steps.
        callback: Called as ``callback(k, residual)`` after every improvement step.

    Returns:
        A :class:`Solution` with ``method="modified_policy_iteration"``.

    References:
        Puterman and Shin, "Modified policy iteration algorithms for discounted Markov decision
        problems", Management Science 24 (1978); Puterman (1994), Section 6.5.
    """
    check_args(tol, max_iterations, "span")
    sweeps = check_count("sweeps", sweeps, low=0)
    require_finite_values(mdp)
    gamma = mdp.gamma
    R = masked_rewards(mdp)
    if gamma < 1:
        r_min = float(min(0.0, R[np.isfinite(R)].min()))
        V = np.where(mdp.terminal, 0.0, r_min / (1 - gamma))
    else:
        V = np.zeros(mdp.n_states)
    apply_policy = _policy_sweeper(mdp)
    policy = np.zeros(mdp.n_states, dtype=np.int64)

    def step(V: FloatArray) -> tuple[FloatArray, FloatArray]:
        nonlocal policy
        Q = q_backup(mdp, V, R)
        policy = greedy(Q)
        LV = Q.max(axis=1)
        return LV, LV - V

    def diverging(V: FloatArray, k: int) -> None:
        raise_if_diverging(mdp, policy, "modified policy iteration", k)

    it = certified_iteration(
        step,
        V,
        gamma,
        tol,
        max_iterations,
        "span",
        callback,
        between=lambda V, d: apply_policy(policy, V, sweeps),
        diverging=diverging,
    )
    return finish_iterates(mdp, it, "modified_policy_iteration")


@finite_mdp_only
def inexact_policy_iteration(
    mdp: FiniteMDP,
    tol: float = 1e-6,
    forcing: float = 0.1,
    max_iterations: int = 10_000,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Inexact policy iteration: each policy evaluated only as accurately as the step needs.

    Step ``k`` forms ``L V_k`` and its greedy policy (keeping the current action among ties), tests
    the MacQueen span bound of :func:`~bellkit.planning.value_iteration` on ``L V_k - V_k`` (valid
    for any ``V_k``), and then solves the policy's equations ``(I - gamma T_pi) V = R_pi`` from
    ``V_k`` only until their residual is at most ``forcing * ||L V_k - V_k||_2`` (iterative solves;
    the structured and direct solves of :class:`~bellkit.planning.evaluation.PolicyEvaluator` are
    exact anyway). Far from the optimum the evaluations are rough and cheap; near it they tighten,
    and the answer carries the same certificate as value iteration: ``error_bound <= gamma tol``.

    Args:
        mdp: The model.
        tol: Requested accuracy of ``V``.
        forcing: Inner tolerance relative to the Bellman residual, in ``(0, 1)``.
        max_iterations: Limit on improvement steps.
        callback: Called as ``callback(k, residual)`` after every improvement step.

    Returns:
        A :class:`Solution` with ``method="inexact_policy_iteration"``.

    References:
        Puterman (1994), Section 6.5; Gargiani, Sieber, Balta, Liao-McPherson and Lygeros,
        "Inexact policy iteration methods for large-scale Markov decision processes" (2024), the
        method of madupite.
    """
    check_args(tol, max_iterations, "span")
    forcing = check_number("forcing", forcing, low=0.0, high=1.0, low_open=True, high_open=True)
    require_finite_values(mdp)
    gamma = mdp.gamma
    R = masked_rewards(mdp)
    policy = greedy(R) if gamma < 1 else proper_policy(mdp)
    evaluate = PolicyEvaluator(mdp)

    def step(V: FloatArray) -> tuple[FloatArray, FloatArray]:
        nonlocal policy
        Q = q_backup(mdp, V, R)
        policy = improve(Q, policy)
        d = state_values(Q) - V
        return V + d, d

    def between(V: FloatArray, d: FloatArray) -> FloatArray:
        return evaluate(policy, atol=forcing * float(np.linalg.norm(d)))

    it = certified_iteration(
        step, evaluate(policy), gamma, tol, max_iterations, "span", callback, between=between
    )
    return finish_iterates(mdp, it, "inexact_policy_iteration")


def exact_bound(mdp: FiniteMDP, V: FloatArray) -> float:
    """A posteriori ``||V - V*||_inf <= ||L V - V||_inf / (1 - gamma)`` (``nan`` at ``gamma = 1``)."""
    if mdp.gamma >= 1:
        return float("nan")
    return float(np.abs(q_backup(mdp, V).max(axis=1) - V).max()) / (1 - mdp.gamma)


def _policy_sweeper(mdp: FiniteMDP) -> Callable[[IntArray, FloatArray, int], FloatArray]:
    """``(policy, V, m) -> (T_pi)^m V``, i.e. ``m`` sweeps of ``V <- R_pi + gamma T_pi V``."""
    gamma, terminal = mdp.gamma, mdp.terminal
    if mdp.is_sparse and mdp.nnz >= COMPILED_MIN_NNZ:
        from bellkit.planning._kernels import policy_sweep_csr

        T = mdp.csr()
        R_flat = np.ascontiguousarray(mdp.R.ravel())

        uniform = uniform_or_empty(mdp)

        def compiled(policy: IntArray, V: FloatArray, m: int) -> FloatArray:
            V, out = V.copy(), np.empty_like(V)
            for _ in range(m):
                mean_v = float(V.mean()) if uniform.size else 0.0
                args = (T.indptr, T.indices, T.data, R_flat, gamma, V, terminal, mdp.n_actions, policy, out)
                policy_sweep_csr(*args, uniform, mean_v)
                V, out = out, V
            return V

        return compiled

    def reference(policy: IntArray, V: FloatArray, m: int) -> FloatArray:
        if m == 0:
            return V
        T_pi, R_pi = policy_model(mdp, policy)
        return policy_sweeps(mdp, T_pi, R_pi, policy_uniform(mdp, policy), V, m)

    return reference
