"""Howard's loop and its starting policy, shared by the discounted and the average criterion.

:func:`howard` is policy iteration's loop with the evaluation and the backup passed in;
:func:`~bellkit.planning.policy_iteration.policy_iteration` and
:func:`~bellkit.planning.average_reward.policy_iteration_average` call it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.choice import first_true, improve
from bellkit.mdp.model import FiniteMDP

__all__ = ["howard", "proper_policy"]


def howard(
    evaluate: Callable[[IntArray], Any],
    backup: Callable[[Any], FloatArray],
    policy: IntArray,
    max_iterations: int,
    callback: Callable[[int, float], None] | None,
) -> tuple[Any, IntArray, int, bool, list[float]]:
    """Howard's loop, for any criterion: evaluate, improve (keeping tied actions), until no state changes.

    Args:
        evaluate: ``policy -> values`` (``V^pi``, or the average criterion's ``(g, h)``).
        backup: ``values -> Q`` to improve on.
        policy: The starting policy.
        max_iterations: Limit on improvement steps.
        callback: Called as ``callback(k, states_changed)`` after every step.

    Returns:
        ``(values of the last policy evaluated, final policy, steps, converged, states changed per step)``.
    """
    changes: list[float] = []
    converged, k, values = False, 0, None
    for k in range(1, max_iterations + 1):
        values = evaluate(policy)
        improved = improve(backup(values), policy)
        n_changed = int((improved != policy).sum())
        changes.append(float(n_changed))
        policy = improved
        if callback is not None:
            callback(k, float(n_changed))
        if n_changed == 0:
            converged = True
            break
    return values, policy, k, converged, changes


def proper_policy(mdp: FiniteMDP) -> IntArray:
    """A deterministic policy that reaches a terminal state with probability 1 where possible.

    Each state picks an allowed action with positive probability of moving strictly closer (in
    graph distance) to a terminal state, so every step has a chance of progress. States that
    cannot reach a terminal state get their lowest allowed action.
    """
    S, A = mdp.n_states, mdp.n_actions
    graph = mdp.successor_graph()
    allowed = mdp.allowed if mdp.allowed is not None else np.ones((S, A), dtype=bool)
    dist = np.full(S, np.inf)
    dist[mdp.terminal] = 0
    frontier = mdp.terminal.copy()
    reached = frontier.copy()
    spread = mdp.spreads_everywhere() & ~mdp.terminal if mdp.terminal.any() else np.zeros(S, dtype=bool)
    level = 0
    while frontier.any():
        level += 1
        nxt = _has_edge_into(graph, frontier) & ~reached  # one step further back
        if level == 1:
            nxt |= spread & ~reached  # a uniform part reaches the terminal states in one step
        dist[nxt] = level
        reached |= nxt
        frontier = nxt
    policy = first_true(allowed)
    U = mdp.uniform.reshape(S, A) if mdp.uniform is not None else np.zeros((S, A))
    for s in np.flatnonzero(np.isfinite(dist) & ~mdp.terminal):
        for a in np.flatnonzero(allowed[s]):
            nxt_states, _ = mdp.transition_row(int(s), int(a))
            if (dist[nxt_states] < dist[s]).any() or (U[s, a] > 0 and dist[s] == 1):
                policy[s] = a
                break
    return np.asarray(policy, dtype=np.int64)


def _has_edge_into(graph: Any, targets: np.ndarray) -> np.ndarray:
    return np.asarray(graph @ targets.astype(np.int8) > 0).ravel()
