"""The linear program whose solution is ``V*``, solved by scipy's HiGHS: an independent check."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from bellkit.mdp.graph import can_reach
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import finish, finite_mdp_only
from bellkit.planning.checks import require_finite_values
from bellkit.planning.solution import Solution

#: Rewards above this are rescaled for HiGHS (whose infinity is 1e20).
_LP_REWARD_SCALE = 1e6


@finite_mdp_only
def linear_programming(mdp: FiniteMDP) -> Solution:
    """Solve ``min sum_s V(s)`` s.t. ``V(s) >= R(s, a) + gamma sum_s' T(s, a, s') V(s')``.

    One constraint per non-terminal state and allowed action; terminal states are fixed at 0.
    The smallest feasible ``V`` is ``V*``. At ``gamma = 1`` states that cannot reach a terminal
    state are fixed at 0 too (they earn nothing, or the model is refused), and the program is
    exact under the stochastic-shortest-path assumptions (a policy that never terminates is no
    better than one that does); value iteration needs no such assumption.

    ``error_bound`` is ``gamma`` times the a posteriori bound ``||L V - V||_inf / (1 - gamma)``
    (``nan`` at ``gamma = 1``), so the solver's tolerance is reported rather than assumed.

    Raises:
        RuntimeError: If HiGHS does not report an optimal solution (its message is included).

    References:
        d'Epenoux, "A probabilistic production and inventory problem", Management Science 10
        (1963); Puterman (1994), Section 6.9.
    """
    from scipy.optimize import linprog

    from bellkit.planning.policy_iteration import exact_bound

    require_finite_values(mdp)
    if mdp.uniform is not None:
        if mdp.n_states * mdp.n_actions * mdp.n_states > 10_000_000:
            raise ValueError(
                "linear_programming on a model with a uniform part needs dense constraint rows; "
                f"S*A*S = {mdp.n_states * mdp.n_actions * mdp.n_states:,} is too large (use value_iteration)"
            )
        mdp = mdp.to_dense()
    S, A = mdp.n_states, mdp.n_actions
    fixed = mdp.terminal.copy()
    if mdp.gamma == 1:  # states that can never terminate earn nothing (checked): V = 0 there
        fixed |= ~can_reach(mdp.successor_graph(), mdp.terminal)
    free = np.flatnonzero(~fixed)
    allowed = mdp.allowed if mdp.allowed is not None else np.ones((S, A), dtype=bool)
    pairs = np.flatnonzero((allowed & ~fixed[:, None]).ravel())
    position = np.full(S, -1)
    position[free] = np.arange(free.size)
    T_rows = sp.csr_array(mdp.T_flat[pairs] if mdp.is_sparse else sp.csr_array(mdp.T_flat[pairs]))
    T_free = sp.csr_array(T_rows[:, free])
    E = sp.csr_array(
        (np.ones(pairs.size), (np.arange(pairs.size), position[pairs // A])),
        shape=(pairs.size, free.size),
    )
    A_ub = sp.csr_array(mdp.gamma * T_free - E)
    b_ub = -mdp.R.ravel()[pairs]
    # HiGHS treats numbers past 1e20 as infinite; V* is linear in R, so large rewards are solved
    # divided by a power of two (exact) and the values multiplied back.
    r_max = float(np.abs(b_ub).max(initial=0.0))
    scale = 2.0 ** int(np.ceil(np.log2(r_max))) if r_max > _LP_REWARD_SCALE else 1.0
    res = linprog(np.ones(free.size), A_ub=A_ub, b_ub=b_ub / scale, bounds=(None, None), method="highs")
    if res.status in (2, 3) and mdp.gamma == 1:
        raise ValueError(
            f"linear_programming: no finite V* at gamma = 1 (HiGHS: {res.message.strip()}): some policy "
            "collects positive reward forever without terminating; value_iteration names a state on "
            "such a cycle. Use gamma < 1 or make the cycle terminate."
        )
    if res.status != 0:
        raise RuntimeError(f"linear_programming: HiGHS did not find an optimum: {res.message}")
    V = np.zeros(S)
    V[free] = res.x * scale
    return finish(mdp, V, exact_bound(mdp, V), 1, True, [], "lp-optimal", "linear_programming", None)
