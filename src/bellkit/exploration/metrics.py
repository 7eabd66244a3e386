"""What an :class:`~bellkit.exploration.ExplorationResult` says beyond its regret.

:func:`steps_to_optimal` reads the policies a run recorded at its checkpoints: the first step at
which the policy in force was optimal, seed by seed. It is the lecture's question for
certainty equivalence and R-MAX ("how long until the agent acts optimally?"), asked of any agent
the drivers run, with no second loop.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.exploration.run import ExplorationResult
from bellkit.exploration.scoring import optimal_gain, policy_gains, restart_model
from bellkit.mdp.model import FiniteMDP
from bellkit.specs import check_number

__all__ = ["steps_to_optimal"]


def steps_to_optimal(result: ExplorationResult, mdp: FiniteMDP, tol: float = 1e-6) -> FloatArray:
    """The first checkpoint at which each seed's policy in force was optimal; ``inf`` where none was.

    Optimal means: its exact value from the initial distribution, in the chain the agent lives in
    (:func:`~bellkit.exploration.run.restart_model`: a terminal state restarts the episode), is
    within ``tol`` (relative, at least absolute) of the optimum there: the discounted value at the
    model's ``gamma``, or at ``gamma = 1`` the gain. The policy is the greedy action
    per state the run recorded (the first of tied ones), so checkpoints are as fine as
    ``run(..., checkpoints=n)`` asked.

    Args:
        result: A continuing run of :func:`~bellkit.exploration.run` on ``mdp``.
        mdp: The model it ran on.
        tol: The tolerance of "optimal".

    Returns:
        ``(seeds,)`` steps, ``inf`` for a seed never optimal at a checkpoint.

    Raises:
        ValueError: For an episodic run (its policies depend on the step of the episode, and a
            checkpoint records only the first) or a model of another size.
    """
    tol = check_number("tol", tol, low=0.0, finite=True)
    if result.horizon is not None:
        raise ValueError(
            "steps_to_optimal reads continuing runs; an episodic run's policy changes within each "
            "episode, so score it by its regret"
        )
    if result.policies.shape[2] != mdp.n_states:
        raise ValueError(
            f"the run recorded policies over {result.policies.shape[2]} states; the model has {mdp.n_states}"
        )
    value, best = _scorer(mdp)
    threshold = best - tol * max(1.0, abs(best))
    cache: dict[bytes, bool] = {}
    out = np.full(result.policies.shape[0], np.inf)
    for i, per_seed in enumerate(result.policies):
        for t, policy in zip(result.checkpoints, per_seed, strict=True):
            key = policy.tobytes()
            if key not in cache:
                cache[key] = value(policy) >= threshold
            if cache[key]:
                out[i] = float(t)
                break
    return out


def _scorer(mdp: FiniteMDP) -> tuple[Callable[[IntArray], float], float]:
    """``(value of a deterministic policy from the start, the optimum)`` on the criterion that applies."""
    if mdp.gamma < 1:
        from bellkit.planning import evaluate_policy, policy_iteration

        chain = restart_model(mdp)

        def discounted(policy: IntArray) -> float:
            return float(chain.initial @ evaluate_policy(chain, policy))

        return discounted, float(chain.initial @ policy_iteration(chain).V)

    chain = restart_model(mdp)  # built once: every policy's gain is read on the same chain

    def gain(policy: IntArray) -> float:
        return float(chain.initial @ policy_gains(chain, policy))

    return gain, float(chain.initial @ optimal_gain(chain))
