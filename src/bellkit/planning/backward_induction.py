"""Finite-horizon planning by backward induction."""

from __future__ import annotations

import numpy as np

from bellkit._memory import require_memory
from bellkit._types import FloatArray
from bellkit.choice import greedy, row_max
from bellkit.mdp.display import layout_of
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import finite_mdp_only, rounding_floor
from bellkit.planning.bellman import q_backup
from bellkit.planning.solution import Solution
from bellkit.specs import check_count


@finite_mdp_only
def backward_induction(mdp: FiniteMDP, horizon: int, terminal_reward: FloatArray | None = None) -> Solution:
    """Optimal values and policies for a horizon of ``horizon`` steps.

    ``V_0 = h`` (the terminal reward collected in the state reached at the horizon, 0 by default)
    and ``Q_k = R + gamma T V_{k-1}``, ``V_k = max_a Q_k``, is the optimal ``Q`` with ``k`` steps
    to go: the same recursion as the lecture's Algorithm 1, stopped after exactly ``horizon``
    steps. Exact for any ``gamma`` in ``[0, 1]``, including 1.

    Args:
        mdp: The model.
        horizon: Number of decisions ``H >= 1``.
        terminal_reward: ``h`` of shape ``(S,)``, finite; 0 at terminal states (an episode that
            ended before the horizon collects nothing more).

    Returns:
        A :class:`Solution` with ``V``, ``Q``, ``policy`` for time 0 (``H`` steps to go) and
        ``history[k]`` the optimal ``Q`` with ``k`` steps to go (``k = 0..H``); use
        ``solution.policy_at(t)`` for the action at time ``t``.

    Raises:
        ValueError: If ``horizon`` is not a positive integer, or ``terminal_reward`` has the wrong
            shape, a non-finite entry or a non-zero entry at a terminal state.
    """
    horizon = check_count("horizon", horizon)
    # Every stage's Q is kept (the history), then stacked: twice (H + 1) S A floats at the peak.
    stages = (int(horizon) + 1) * mdp.n_states * mdp.n_actions
    require_memory(16 * stages, f"backward_induction with horizon {horizon:,} (every stage's Q is kept)")
    V = np.zeros(mdp.n_states) if terminal_reward is None else _check_terminal_reward(mdp, terminal_reward)
    Q = np.repeat(V[:, None], mdp.n_actions, axis=1)  # with no step to go, every action is worth h
    history = [Q]
    for _ in range(horizon):
        Q = q_backup(mdp, V)
        V = row_max(Q)
        history.append(Q)
    floor = rounding_floor(V, 0.0) * int(horizon)  # one backup's rounding per stage
    return Solution(
        V=V,
        Q=Q,
        policy=greedy(Q),
        iterations=int(horizon),
        converged=True,
        residuals=np.zeros(0),
        stopping_rule="horizon",
        method="backward_induction",
        error_bound=floor,  # exact up to rounding: a few ulps per stage, never a bound of exactly 0
        policy_gap_bound=floor,
        history=np.stack(history),
        layout=layout_of(mdp),
    )


def _check_terminal_reward(mdp: FiniteMDP, h: FloatArray) -> FloatArray:
    arr = np.array(h, dtype=np.float64)
    if arr.shape != (mdp.n_states,):
        raise ValueError(f"terminal_reward must have shape ({mdp.n_states},), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"terminal_reward[{int(bad[0])}] is {arr[bad[0]]}; values must be finite")
    at_terminal = np.flatnonzero(mdp.terminal & (arr != 0))
    if at_terminal.size:
        s = int(at_terminal[0])
        raise ValueError(
            f"terminal_reward is {arr[s]:g} at terminal state {mdp.state_label(s)}; it must be 0 there "
            "(an episode that ends early collects nothing at the horizon)"
        )
    return arr
