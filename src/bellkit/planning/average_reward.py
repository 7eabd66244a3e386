"""The average-reward criterion: gain ``g`` and bias ``h`` with ``h + g = max_a [R + T h]``.

For a unichain model (every stationary policy has a single closed recurrent class) the optimal
long-run reward per step ``g* = lim (1/N) E[sum_{t<N} r_t]`` is the same from every state, and the
average-reward optimality equation ``h(s) + g = max_a R(s, a) + sum_s' T(s, a, s') h(s')`` fixes
``h`` up to a constant (bellkit sets ``h`` at a reference state to 0). The discount factor of the
model is ignored. A terminal state is an absorbing state earning 0 (``h + g = h`` there).

For any ``h``, with ``d = L h - h``: ``min_s d(s) <= g* <= max_s d(s)`` (Odoni's bounds), so the
gain each solver returns comes with a certified bound, as the discounted planners' values do.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from bellkit._types import FloatArray, IntArray
from bellkit.choice import greedy, row_max
from bellkit.mdp.display import layout_of
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import check_args, finite_mdp_only, uniform_or_empty
from bellkit.planning.bellman import check_policy, initial_policy_of, masked_rewards
from bellkit.planning.howard import howard, proper_policy
from bellkit.planning.solution import Solution
from bellkit.specs import check_count, check_number

__all__ = ["evaluate_average", "policy_iteration_average", "relative_value_iteration"]

#: Sweeps between the checks that the span of ``L h - h`` is still shrinking.
_STALL_WINDOW = 100


@finite_mdp_only
def relative_value_iteration(
    mdp: FiniteMDP,
    tol: float = 1e-6,
    max_iterations: int = 100_000,
    reference_state: int = 0,
    aperiodicity: float | None = None,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Relative value iteration for the average reward of a unichain model.

    ``h_{k+1} = L~ h_k - (L~ h_k)(ref)`` with ``L~ h = lam h + (1 - lam) L h``, the aperiodicity
    transform (a self-loop of weight ``lam`` on every state: the same optimal policies and bias,
    gain scaled by ``1 - lam``; plain value iteration can oscillate forever on a periodic chain).
    It stops once Odoni's bounds ``min d <= g* <= max d``, ``d = L h - h``, are within ``2 tol``
    of each other: ``gain`` is their midpoint and ``gain_bound`` (at most ``tol``) its certified
    distance to ``g*``.

    Args:
        mdp: The model (its ``gamma`` is ignored).
        tol: Requested accuracy of the gain.
        max_iterations: Sweep limit.
        reference_state: The state whose bias is 0.
        aperiodicity: ``lam`` in ``[0, 1)``. ``None``: 0, switched to 0.5 when the span of
            ``d`` stops shrinking (a periodic chain) and the sweep resumes from where it was.
        callback: Called as ``callback(k, span)`` after every sweep.

    Returns:
        A :class:`Solution` with ``criterion="average"``, ``gain``, ``gain_bound``, the bias as
        ``V`` (also ``solution.bias``), ``Q = R + T h - g`` and its greedy ``policy``.

    Raises:
        ValueError: For a bad argument, or when the iteration stalls on a model whose greedy
            policy has closed classes with different average rewards (a multichain model),
            naming a state in each.

    References:
        White, "Dynamic programming, Markov chains, and the method of successive
        approximations", J. Math. Anal. Appl. 6 (1963); Puterman (1994), Sections 8.5.4-8.5.5.
    """
    check_args(tol, max_iterations, "span")
    ref = _check_reference(mdp, reference_state)
    lam = (
        0.0
        if aperiodicity is None
        else check_number("aperiodicity", aperiodicity, low=0.0, high=1.0, high_open=True)
    )
    backup = _average_backup(mdp)
    h = np.zeros(mdp.n_states)
    spans: list[float] = []
    lo = hi = 0.0
    converged, k, switched = False, 0, aperiodicity is not None
    for k in range(1, max_iterations + 1):
        Lh = row_max(backup(h))
        d = Lh - h
        lo, hi = float(d.min()), float(d.max())
        spans.append(hi - lo)
        if callback is not None:
            callback(k, hi - lo)
        if (hi - lo) / 2 <= tol:
            converged = True
            break
        h_next = Lh if lam == 0 else lam * h + (1.0 - lam) * Lh
        h = h_next - h_next[ref]
        if k % _STALL_WINDOW == 0 and spans[-1] > 0.9 * spans[-_STALL_WINDOW]:
            if not switched:
                lam, switched = 0.5, True
            else:
                _raise_if_multichain(mdp, greedy(backup(h)), "relative value iteration", k)
    # Odoni's bounds were computed on the untransformed d = L h - h: they bound g* directly.
    gain = (hi + lo) / 2
    Q = backup(h) - gain
    sol = _solution(
        mdp, h, Q, greedy(Q), gain, (hi - lo) / 2, k, converged, spans, "relative_value_iteration"
    )
    return sol


@finite_mdp_only
def policy_iteration_average(
    mdp: FiniteMDP,
    initial_policy: Any = None,
    max_iterations: int = 10_000,
    reference_state: int = 0,
    callback: Callable[[int, float], None] | None = None,
) -> Solution:
    """Howard's policy iteration for the average reward of a unichain model.

    Each step solves the policy's evaluation equations ``g + h - T_pi h = R_pi``, ``h(ref) = 0``
    exactly (:func:`evaluate_average`) and switches each state to an action maximising
    ``R + T h``, keeping the current one among ties; it stops when no state changes. The returned
    ``gain_bound`` is Odoni's a posteriori bound (round-off only).

    Args:
        mdp: The model (its ``gamma`` is ignored).
        initial_policy: Deterministic starting policy (default: one that reaches a terminal state
            with probability 1 where the model has terminal states, else greedy in ``R``).
        max_iterations: Limit on improvement steps.
        reference_state: The state whose bias is 0.
        callback: Called as ``callback(k, states_changed)`` after every step.

    Returns:
        A :class:`Solution` with ``criterion="average"`` and ``method="policy_iteration"``.

    Raises:
        ValueError: If a policy met on the way has more than one closed recurrent class (the
            model is multichain), naming a state in two of them.

    References:
        Howard (1960); Puterman (1994), Section 8.6.
    """
    max_iterations = check_count("max_iterations", max_iterations)
    ref = _check_reference(mdp, reference_state)
    if initial_policy is None:
        # With terminal states, start from a policy that reaches them: its closed classes are the
        # absorbing terminal states, which all earn 0, so its gain is one number.
        policy = proper_policy(mdp) if mdp.terminal.any() else greedy(masked_rewards(mdp))
    else:
        policy = initial_policy_of(mdp, initial_policy)

    backup = _average_backup(mdp)

    def evaluate(pi: IntArray) -> tuple[float, FloatArray]:
        return evaluate_average(mdp, pi, ref)

    values, policy, k, converged, changes = howard(
        evaluate, lambda gh: backup(gh[1]), policy, max_iterations, callback
    )
    gain, h = values
    Q = backup(h)
    d = row_max(Q) - h
    bound = max(float(d.max()) - gain, gain - float(d.min()), 0.0)
    return _solution(mdp, h, Q - gain, policy, gain, bound, k, converged, changes, "policy_iteration")


@finite_mdp_only
def evaluate_average(mdp: FiniteMDP, policy: Any, reference_state: int = 0) -> tuple[float, FloatArray]:
    """Gain and bias ``(g, h)`` of a unichain policy: ``g + h - T_pi h = R_pi``, ``h(ref) = 0``.

    A chain with several closed recurrent classes of the same gain (every episode ending in an
    absorbing state that earns 0, say) has that gain from every state; its bias is fixed by
    ``h = 0`` at one state of each class, then shifted so that ``h(ref) = 0``.

    Raises:
        ValueError: If the policy's chain has two closed recurrent classes with different gains
            (naming a state in each): its gain then depends on the start and no single ``g`` exists.
    """
    ref = _check_reference(mdp, reference_state)
    det, sto = check_policy(mdp, policy)
    P, r = _average_chain(mdp, det, sto)
    classes, gains = _require_one_gain(mdp, P, r, "this policy")
    if len(classes) > 1:
        return gains[0], _bias_of_classes(P, r, classes, gains[0], ref)
    S = mdp.n_states
    # Unknowns x = h with x[ref] replaced by g: (I - P) h + g 1 = r, h[ref] = 0.
    M = sp.csr_array(sp.eye_array(S) - P).tolil()
    M[:, [ref]] = np.ones((S, 1))
    if S <= 2000:
        x = np.linalg.solve(M.toarray(), r)
    else:
        x = splu(sp.csc_array(M), permc_spec="COLAMD").solve(r)
    gain = float(x[ref])
    h = np.array(x, dtype=np.float64)
    h[ref] = 0.0
    return gain, h


def _average_chain(mdp: FiniteMDP, det: IntArray | None, sto: FloatArray | None) -> tuple[Any, FloatArray]:
    """``(T_pi, R_pi)`` with terminal states as absorbing, reward-0 states; uniform part folded in."""
    from bellkit.planning.bellman import policy_model, policy_uniform

    policy = det if det is not None else sto
    T_pi, R_pi = policy_model(mdp, policy)
    P = sp.csr_array(T_pi) if sp.issparse(T_pi) else sp.csr_array(np.asarray(T_pi))
    u = policy_uniform(mdp, policy)
    S = mdp.n_states
    if u.any():
        if S > 5000:
            raise ValueError(
                "average-reward policy evaluation of a model with a uniform part needs a dense "
                f"S x S matrix; S = {S} is too large for it: use relative_value_iteration"
            )
        P = sp.csr_array(P.toarray() + u[:, None] / S)
    term = mdp.terminal
    if term.any():
        keep = sp.diags_array((~term).astype(np.float64))
        P = sp.csr_array(keep @ P + sp.diags_array(term.astype(np.float64)))
        R_pi = np.where(term, 0.0, R_pi)
    return P, np.asarray(R_pi, dtype=np.float64)


def _average_backup(mdp: FiniteMDP) -> Callable[[FloatArray], FloatArray]:
    """``h -> Q`` with ``Q(s, a) = R(s, a) + sum_s' T(s, a, s') h(s')``; ``h(t)`` at terminal ``t``."""
    R = masked_rewards(mdp)
    term = mdp.terminal
    if mdp.is_sparse and not term.any():
        T = mdp.csr()
        uniform = uniform_or_empty(mdp)
        S, A = mdp.n_states, mdp.n_actions

        def sparse_backup(h: FloatArray) -> FloatArray:
            out = np.asarray(T @ h, dtype=np.float64)
            if uniform.size:
                out = out + uniform * float(h.mean())
            return R + out.reshape(S, A)

        return sparse_backup

    def backup(h: FloatArray) -> FloatArray:
        Q = R + mdp.expected_next(h)
        if term.any():
            Q[term] = h[term, None]
        return np.asarray(Q)

    return backup


def _class_gains(P: Any, r: FloatArray, classes: list[IntArray]) -> list[float]:
    """The gain of each closed class: its stationary distribution times its rewards."""
    P = sp.csr_array(P)
    gains = []
    for C in classes:
        if len(C) == 1:
            gains.append(float(r[C[0]]))
            continue
        M = sp.csr_array(sp.eye_array(len(C)) - P[C][:, C]).T.tolil()  # pi (I - P_CC) = 0
        M[0, :] = np.ones((1, len(C)))  # ... with sum(pi) = 1 in place of one equation
        b = np.zeros(len(C))
        b[0] = 1.0
        pi = np.linalg.solve(M.toarray(), b) if len(C) <= 2000 else splu(sp.csc_array(M)).solve(b)
        gains.append(float(pi @ r[C]))
    return gains


def gain_vector(P: Any, r: FloatArray) -> FloatArray:
    """The exact gain of the chain ``P`` with rewards ``r`` from each state, any number of closed classes.

    Each closed class earns its stationary average (:func:`_class_gains`); a transient state earns
    the average of the classes it ends in, weighted by the probability of ending there (a dense
    solve up to 3000 transient states, sparse LU above).
    """
    P = sp.csr_array(P)
    r = np.asarray(r, dtype=np.float64)
    S = P.shape[0]
    g = np.zeros(S)
    recurrent = np.zeros(S, dtype=bool)
    classes = closed_classes(P)
    for C, gain in zip(classes, _class_gains(P, r, classes), strict=True):
        g[C] = gain
        recurrent[C] = True
    trans = np.flatnonzero(~recurrent)
    if trans.size:
        rec = np.flatnonzero(recurrent)
        M = sp.csr_array(sp.eye_array(trans.size) - P[trans][:, trans])
        rhs = P[trans][:, rec] @ g[rec]
        g[trans] = (
            np.linalg.solve(M.toarray(), rhs) if trans.size <= 3000 else splu(sp.csc_array(M)).solve(rhs)
        )
    return g


def _require_one_gain(mdp: FiniteMDP, P: Any, r: FloatArray, what: str) -> tuple[list[IntArray], list[float]]:
    """The chain's closed classes and their gains; refuse classes whose gains differ (a multichain model).

    As ``docs/planning.md`` defines it, a model is multichain for the average criterion when some
    policy has closed classes with different rewards per step; several closed classes with one gain
    (absorbing states that all earn 0) have that gain from every start.
    """
    classes = closed_classes(P)
    if len(classes) <= 1:
        return classes, []
    gains = _class_gains(P, r, classes)
    scale = max(1.0, float(np.abs(r).max(initial=0.0)))
    lo, hi = int(np.argmin(gains)), int(np.argmax(gains))
    if gains[hi] - gains[lo] > 1e-9 * scale:
        a, b = classes[lo][0], classes[hi][0]
        raise ValueError(
            f"the model is multichain: under {what} the closed class of state {mdp.state_label(int(a))} "
            f"earns {gains[lo]:.6g} per step and that of state {mdp.state_label(int(b))} {gains[hi]:.6g} "
            f"({len(classes)} closed classes), so the average reward depends on the start state. Policy "
            "iteration needs one gain under every policy it meets; relative_value_iteration "
            "(--method rvi) needs it only of the policies it ends on, or use gamma < 1."
        )
    return classes, gains


def _bias_of_classes(P: Any, r: FloatArray, classes: list[IntArray], gain: float, ref: int) -> FloatArray:
    """``h`` with ``(I - P) h = r - g``, 0 at each closed class's first state, then ``h(ref) = 0``."""
    S = P.shape[0]
    M = sp.csr_array(sp.eye_array(S) - P).tolil()
    rhs = np.asarray(r, dtype=np.float64) - gain
    for C in classes:
        rep = int(C[0])
        M[rep, :] = np.zeros((1, S))
        M[rep, rep] = 1.0
        rhs[rep] = 0.0
    h = (
        np.linalg.solve(M.toarray(), rhs)
        if S <= 2000
        else splu(sp.csc_array(M), permc_spec="COLAMD").solve(rhs)
    )
    return np.asarray(h - h[ref], dtype=np.float64)


def _raise_if_multichain(mdp: FiniteMDP, policy: IntArray, method: str, sweeps: int) -> None:
    P, r = _average_chain(mdp, policy, None)
    _require_one_gain(mdp, P, r, f"the greedy policy ({method} stalled after {sweeps} sweeps)")


def closed_classes(P: Any) -> list[IntArray]:
    """The closed recurrent classes of the chain ``P`` (strongly connected, nothing leaves them)."""
    from scipy.sparse.csgraph import connected_components

    G = sp.csr_array(sp.csr_array(P) > 0)
    n, labels = connected_components(G, directed=True, connection="strong")
    coo = G.tocoo()
    leaving = np.zeros(n, dtype=bool)
    cross = labels[coo.row] != labels[coo.col]
    leaving[labels[coo.row[cross]]] = True
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(n + 1))
    return [order[starts[c] : starts[c + 1]] for c in range(n) if not leaving[c]]


def _check_reference(mdp: FiniteMDP, reference_state: int) -> int:
    if not isinstance(reference_state, (int, np.integer)) or not 0 <= reference_state < mdp.n_states:
        raise ValueError(
            f"reference_state must be a state index in 0..{mdp.n_states - 1}, got {reference_state!r}"
        )
    return int(reference_state)


def _solution(
    mdp: FiniteMDP,
    h: FloatArray,
    Q: FloatArray,
    policy: IntArray,
    gain: float,
    bound: float,
    iterations: int,
    converged: bool,
    residuals: list[float],
    method: str,
) -> Solution:
    return Solution(
        V=h,
        Q=Q,
        policy=policy,
        iterations=iterations,
        converged=converged,
        residuals=np.asarray(residuals, dtype=np.float64),
        stopping_rule=("span" if method == "relative_value_iteration" else "policy-stable")
        if converged
        else "max-iterations",
        method=method,
        criterion="average",
        gain=gain,
        gain_bound=bound,
        layout=layout_of(mdp),
    )
