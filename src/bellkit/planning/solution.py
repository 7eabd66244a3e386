"""The result of every planner: one frozen dataclass."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from bellkit._types import BoolArray, FloatArray, IntArray

if TYPE_CHECKING:
    from bellkit._display import HTMLView
    from bellkit.mdp.display import Layout
    from bellkit.mdp.model import FiniteMDP


@dataclass(frozen=True, eq=False)
class Solution:
    """What a planner found, and how.

    Attributes:
        V: State values ``(S,)``; ``V[s] = max_a Q[s, a]`` (0 at terminal states).
        Q: Action values ``(S, A)``; ``-inf`` for disallowed actions, 0 at terminal states.
        policy: Greedy deterministic policy ``(S,)``; ties go to the lowest action index.
        iterations: Sweeps (value iteration), improvement steps (policy iteration), or horizon.
        converged: Whether the stopping rule fired before the iteration limit.
        residuals: Per iteration, the quantity the stopping rule tested (see ``stopping_rule``).
        stopping_rule: ``"span"``, ``"sup"``, ``"policy-stable"``, ``"lp-optimal"``,
            ``"horizon"`` or ``"max-iterations"`` (the limit was hit first).
        method: The planner that produced this solution.
        error_bound: A guaranteed bound on ``||V - V*||_inf`` (``nan`` where none is known, e.g.
            value iteration at ``gamma = 1``; ``0`` for the exact methods up to round-off).
        policy_gap_bound: A guaranteed bound on ``||V^policy - V*||_inf`` (``nan`` if unknown).
        criterion: ``"discounted"`` (``V`` approximates ``V*``) or ``"average"`` (the
            average-reward planners: ``V`` is the bias ``h``, 0 at the reference state).
        gain: Average reward per step ``g`` of the policy (``criterion="average"``; else ``nan``).
        gain_bound: A guaranteed bound on ``|gain - g*|`` (``nan`` if unknown).
        history: With ``record=True``, the iterates ``Q^1, Q^2, ...`` stacked ``(K, S, A)``
            (``history[0]`` is the lecture's ``Q^1 = 0``); for backward induction, ``history[k]``
            is the optimal ``Q`` with ``k`` steps to go.
        layout: The model's state and action labels and where its states sit (a grid or a line),
            for the notebook view; the planners fill it in, ``None`` shows indices.
    """

    V: FloatArray
    Q: FloatArray
    policy: IntArray
    iterations: int
    converged: bool
    residuals: FloatArray
    stopping_rule: str
    method: str
    error_bound: float = float("nan")
    policy_gap_bound: float = float("nan")
    history: FloatArray | None = field(default=None, repr=False)
    criterion: str = "discounted"
    gain: float = float("nan")
    gain_bound: float = float("nan")
    layout: Layout | None = field(default=None, repr=False)

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(
            self, ("method", "iterations", "converged", "stopping_rule", "error_bound", "V", "policy")
        )

    def _repr_html_(self) -> str:
        """The notebook view: how the planner stopped, ``V`` and the policy (a heat map on a layout)."""
        from bellkit.planning.display import solution_html

        return solution_html(self, self.layout)

    def show(self, mdp: FiniteMDP | None = None, grid: tuple[int, int] | None = None) -> HTMLView:
        """The notebook view with another model's labels or an explicit grid.

        Args:
            mdp: The model whose labels to show (default: the ones the planner kept).
            grid: ``(rows, cols)`` when the states are a grid's cells in row-major order, for a
                model whose labels do not say so (FrozenLake: ``(4, 4)``).

        Raises:
            ValueError: If ``grid`` does not have one cell per state, or ``mdp`` has another size.
        """
        from bellkit._display import HTMLView
        from bellkit.mdp.display import Layout, check_grid, layout_of
        from bellkit.planning.display import solution_html

        if mdp is not None and mdp.n_states != self.V.shape[0]:
            raise ValueError(f"mdp has {mdp.n_states} states but this solution has {self.V.shape[0]}")
        layout: Layout | None = layout_of(mdp, grid) if mdp is not None else self.layout
        if mdp is None and grid is not None:
            base = self.layout or Layout((), tuple(str(a) for a in range(self.Q.shape[1])), (), None)
            layout = replace(base, grid=check_grid(grid, self.V.shape[0]))
        return HTMLView(solution_html(self, layout), "Solution")

    @property
    def bias(self) -> FloatArray:
        """The bias ``h`` of an average-reward solution (``h + g = max_a [R + T h]``).

        Raises:
            ValueError: For a discounted solution (its ``V`` is a value, not a bias).
        """
        if self.criterion != "average":
            raise ValueError("bias is defined for average-reward solutions; this one is discounted (use V)")
        return self.V

    def __post_init__(self) -> None:
        check_finite_values(self.V, self.Q, self.method)
        for name in ("V", "Q", "policy", "residuals", "history"):
            arr = getattr(self, name)
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False

    def optimal_actions(self, tol: float = 1e-9) -> BoolArray:
        """Mask ``(S, A)`` of actions whose ``Q`` is within ``tol`` of the best in their state.

        Many examples have ties (the gambler, gridworlds); this exposes all of them. Disallowed
        actions are never included.
        """
        best = self.Q.max(axis=1, keepdims=True)
        return np.asarray((best - tol <= self.Q) & np.isfinite(self.Q))

    def policy_at(self, t: int) -> IntArray:
        """For backward induction: the optimal action at time ``t`` (``0 <= t < horizon``).

        Raises:
            ValueError: If this solution has no per-stage history or ``t`` is out of range.
        """
        if self.history is None or self.stopping_rule != "horizon":
            raise ValueError("policy_at needs a backward_induction solution")
        horizon = self.history.shape[0] - 1
        if not 0 <= t < horizon:
            raise ValueError(f"t must be in 0..{horizon - 1}, got {t}")
        from bellkit.choice import greedy

        return greedy(self.history[horizon - t])


def check_finite_values(V: FloatArray, Q: FloatArray, method: str) -> None:
    """Refuse values that overflowed: nothing non-finite is ever certified.

    ``V`` must be finite; ``Q`` may hold ``-inf`` only (a disallowed action), never ``nan`` or ``+inf``.

    Raises:
        ValueError: Naming the first bad state.
    """
    bad_v = ~np.isfinite(V)
    bad_q = np.isnan(Q) | (np.inf == Q)
    if bad_v.any() or bad_q.any():
        s = int(np.flatnonzero(bad_v)[0]) if bad_v.any() else int(np.argwhere(bad_q)[0][0])
        raise ValueError(
            f"{method}: the values are not finite (V[{s}] = {V[s]}): they overflowed float64, so "
            "nothing can be certified; rescale the rewards"
        )
