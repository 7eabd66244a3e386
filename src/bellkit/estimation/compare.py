"""How many steps until the greedy policy is optimal: certainty equivalence, R-MAX, Q-learning."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.estimation.agents import certainty_equivalence, rmax
from bellkit.mdp.model import FiniteMDP
from bellkit.seeding import children, make_rng, seed_sequence
from bellkit.stats import median_interval

__all__ = ["METHODS", "ExplorationComparison", "compare_exploration", "median_interval"]

METHODS = ("certainty_equivalence", "rmax", "q_learning")


@dataclass(frozen=True, eq=False)
class ExplorationComparison:
    """Steps each method needed, per seed (``inf`` where it never got there within ``steps``).

    Attributes:
        steps_to_optimal: Method name -> ``(n_seeds,)`` steps at the first optimal checkpoint.
        steps: The budget per run.
        check_every: Steps between checks of the greedy policy.
        seeds: Number of seeds.
    """

    steps_to_optimal: dict[str, FloatArray]
    steps: int
    check_every: int
    seeds: int

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("steps", "check_every", "seeds"))

    def _repr_html_(self) -> str:
        """The notebook view: per method, the median steps to an optimal policy and its 95% interval."""
        from html import escape

        from bellkit._display import card, num, table

        def steps(x: float) -> str:
            return "never (within the budget)" if not np.isfinite(x) else num(x)

        rows = [
            [escape(name), steps(med), f"[{steps(lo)}, {steps(hi)}]", f"{num(reached)} of {num(self.seeds)}"]
            for name, (med, lo, hi, reached) in self.summary().items()
        ]
        facts = [
            ("steps per run", num(self.steps)),
            ("checked every", num(self.check_every)),
            ("seeds", num(self.seeds)),
        ]
        header = ["method", "median steps to optimal", "95% interval", "runs that got there"]
        return card(
            "ExplorationComparison", facts, table(header, rows, "Steps until the greedy policy is optimal")
        )

    def summary(self) -> dict[str, tuple[float, float, float, int]]:
        """Method -> ``(median, lower, upper, runs that got there)``.

        ``[lower, upper]`` is the distribution-free 95% interval for the median from order
        statistics (binomial); runs that never got there count as ``inf``, so bounds can be ``inf``.
        """
        out = {}
        for name, x in self.steps_to_optimal.items():
            lo, hi = median_interval(x)
            out[name] = (float(np.median(x)), lo, hi, int(np.isfinite(x).sum()))
        return out


def compare_exploration(
    mdp: FiniteMDP,
    steps: int,
    seeds: int = 20,
    check_every: int = 100,
    epsilon: float = 0.1,
    alpha: float = 0.1,
    m: int = 20,
    replan_every: int = 50,
    seed: Seed = 0,
    progress: Callable[[int, int], None] | None = None,
) -> ExplorationComparison:
    """Run the three methods ``seeds`` times each and record when their greedy policy first is optimal.

    Optimal means: the exact value of the greedy policy from the initial distribution is within
    ``1e-6`` (relative) of the optimal one. Certainty equivalence explores epsilon-greedily and
    re-plans every ``replan_every`` steps; R-MAX uses ``m`` visits per pair and ``r_max = max R``;
    Q-learning uses a constant ``alpha`` with the same epsilon, on the compiled path.
    ``progress(done, total)``, when given, is called after each seed of the model-based methods and
    once more after Q-learning (``total = seeds + 1``).
    """
    from bellkit.tabular import q_learning

    r_max = float(mdp.R.max())
    # One root for all three methods, from any kind of seed: the model-based runs take its children,
    # Q-learning spawns the same children from it (seeding never spawns from the caller's object).
    root = seed_sequence(seed)
    result: dict[str, FloatArray] = {name: np.full(seeds, np.inf) for name in METHODS}
    for i, child in enumerate(children(root, seeds)):
        ce = certainty_equivalence(
            mdp,
            steps,
            epsilon=epsilon,
            replan_every=replan_every,
            check_every=check_every,
            seed=make_rng(child),
        )
        if ce.steps_to_optimal is not None:
            result["certainty_equivalence"][i] = ce.steps_to_optimal
        rm = rmax(mdp, steps, r_max=r_max, m=m, check_every=check_every, seed=make_rng(child))
        if rm.steps_to_optimal is not None:
            result["rmax"][i] = rm.steps_to_optimal
        if progress is not None:
            progress(i + 1, seeds + 1)
    ql = q_learning(
        mdp,
        steps=steps,
        alpha=alpha,
        epsilon=epsilon,
        seed=root,
        n_seeds=seeds,
        n_checkpoints=max(1, steps // check_every),
    )
    assert ql.greedy_value is not None and ql.optimal_value is not None
    ok = ql.greedy_value >= ql.optimal_value - 1e-6 * max(1.0, abs(ql.optimal_value))
    if progress is not None:
        progress(seeds + 1, seeds + 1)
    for i in range(seeds):
        hits = np.flatnonzero(ok[i])
        if hits.size:
            result["q_learning"][i] = ql.checkpoints[hits[0]]
    return ExplorationComparison(result, steps, check_every, seeds)
