"""Run bandit policies over many independent runs at once, on common random numbers.

Every run has its own arm means (the testbed draws fresh ones) and its own reward noise; all
policies compared in one call see the *same* means and the same noise stream (common random
numbers), so their differences are not sampling noise of the problems.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._memory import require_memory
from bellkit._types import BoolArray, FloatArray, IntArray, Seed
from bellkit.bandits.protocols import BanditProblem, ContextualProblem
from bellkit.seeding import seed_sequence
from bellkit.specs import check_count

__all__ = ["BanditResult", "lai_robbins_constant", "simulate"]


@dataclass(frozen=True, eq=False)
class BanditResult:
    """One policy's runs; every array is ``(runs, steps)``.

    Attributes:
        rewards: Reward received.
        actions: Arm pulled.
        optimal: Whether the pulled arm had the largest mean (at that step).
        regret: Pseudo-regret of each pull: best mean minus the pulled arm's mean.
    """

    rewards: FloatArray
    actions: IntArray
    optimal: BoolArray
    regret: FloatArray

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self)

    def _repr_html_(self) -> str:
        """The notebook view: runs and steps, and at the end the reward, optimal pulls and regret."""
        from bellkit._display import card, mean_pm, num

        runs, steps = self.rewards.shape
        tail = max(1, steps // 10)
        facts = [
            ("runs x steps", f"{num(runs)} x {num(steps)}"),
            (f"mean reward, last {tail:,} steps", mean_pm(self.rewards[:, -tail:].mean(axis=1), "normal")),
            (
                f"optimal pulls, last {tail:,} steps",
                mean_pm(self.optimal[:, -tail:].mean(axis=1), "normal", support=(0.0, 1.0)),
            ),
            (
                "cumulative regret at the end",
                mean_pm(self.regret.sum(axis=1), "normal", support=(0.0, np.inf)),
            ),
        ]
        return card("BanditResult", facts)

    @property
    def cumulative_regret(self) -> FloatArray:
        """Running sum of the pseudo-regret ``(runs, steps)``."""
        return np.asarray(np.cumsum(self.regret, axis=1))

    @staticmethod
    def mean_and_halfwidth(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per-step mean across runs and the half-width of its normal-theory 95% interval (0 for one run)."""
        from bellkit.stats import mean_interval

        mean, half = mean_interval(x, axis=0, method="normal")
        return mean, np.nan_to_num(half)


def simulate(
    problem: Any,
    policy: Any,
    runs: int = 2000,
    steps: int = 1000,
    seed: Seed = 0,
    progress: Callable[[str], None] | None = None,
) -> Any:
    """Simulate ``policy`` (or a ``{name: policy}`` dict, on common random numbers).

    Args:
        problem: A :class:`BernoulliBandit`, :class:`GaussianBandit` or :class:`Testbed`.
        policy: One policy, or a dict of named policies.
        runs: Independent runs (the leading axis of every array).
        steps: Pulls per run.
        seed: Seed; the problems and noise come from one child of ``SeedSequence(seed)``, each
            policy's own randomness from another.
        progress: Called with each policy's name before it runs (for a dict of policies).

    Returns:
        A :class:`BanditResult`, or a dict of them with the same keys.

    Raises:
        ValueError: For non-positive ``runs`` or ``steps``.
    """
    runs, steps = check_count("runs", runs), check_count("steps", steps)
    if isinstance(problem, ContextualProblem) and not isinstance(problem, BanditProblem):
        raise ValueError(
            f"{type(problem).__name__} is a contextual problem: run it with "
            "bellkit.bandits.run_contextual(problem, policy) (simulate takes k-armed problems)"
        )
    if not isinstance(problem, BanditProblem):
        raise TypeError(f"simulate needs a k-armed bandit problem, got {type(problem).__name__}")
    n_policies = len(policy) if isinstance(policy, dict) else 1
    # Each result keeps rewards, actions, regret (8 bytes) and optimal (1) per run and step; the
    # policy that runs fills four step-major buffers (8 bytes each) beside the results before it.
    cells = runs * steps
    need = cells * (25 * n_policies + 32)
    require_memory(need, f"{n_policies} policies x {runs:,} runs x {steps:,} steps")
    root = seed_sequence(seed)
    problem_seed, *policy_seeds = root.spawn(1 + n_policies)
    if isinstance(policy, dict):
        out = {}
        for (name, pol), pseed in zip(policy.items(), policy_seeds, strict=True):
            if progress is not None:
                progress(name)
            out[name] = _simulate_one(problem, pol, runs, steps, problem_seed, pseed)
        return out
    return _simulate_one(problem, policy, runs, steps, problem_seed, policy_seeds[0])


def _simulate_one(
    problem: Any,
    policy: Any,
    runs: int,
    steps: int,
    problem_seed: np.random.SeedSequence,
    policy_seed: np.random.SeedSequence,
) -> BanditResult:
    env_rng = np.random.default_rng(problem_seed)  # identical stream for every policy
    rng = np.random.default_rng(policy_seed)
    means = problem.run_means(runs, env_rng)
    k = means.shape[1]
    state = policy.init(runs, k)
    # Step-major buffers (each step writes one contiguous row), returned run-major.
    rewards = np.empty((steps, runs))
    actions = np.empty((steps, runs), dtype=np.int64)
    chosen = np.empty((steps, runs))
    best = np.empty((steps, runs))
    rows = np.arange(runs)
    stationary = getattr(problem, "walk_sd", 0.0) == 0.0
    best_now = means.max(axis=1)
    trusted = type(policy).__module__ == "bellkit.bandits.policies"  # others are checked every step
    for t in range(steps):
        arms = np.asarray(policy.select(state, t + 1, rng), dtype=np.int64)
        if not trusted and (arms.shape != (runs,) or arms.min() < 0 or arms.max() >= k):
            raise ValueError(f"{type(policy).__name__}.select returned invalid arms at step {t + 1}")
        r = problem.rewards(means, arms, problem.noise(runs, env_rng))
        if not stationary:
            best_now = means.max(axis=1)
        rewards[t], actions[t], chosen[t], best[t] = r, arms, means[rows, arms], best_now
        learned = policy.update(state, arms, r, t + 1)
        if learned is not None:  # a user's policy may update its state in place and return None
            state = learned
        problem.drift(means, env_rng)
    return BanditResult(
        np.ascontiguousarray(rewards.T),
        np.ascontiguousarray(actions.T),
        np.ascontiguousarray((chosen >= best).T),
        np.ascontiguousarray((best - chosen).T),
    )


def lai_robbins_constant(means: Any) -> float:
    """``sum_{a suboptimal} gap_a / KL(mu_a, mu*)`` for Bernoulli arms: regret >= this * ln T.

    References:
        Lai and Robbins, "Asymptotically efficient adaptive allocation rules", Advances in Applied
        Mathematics 6 (1985).
    """
    from bellkit.bandits.policies import bernoulli_kl

    mu = np.asarray(means, dtype=np.float64)
    best = mu.max()
    sub = mu < best
    return float(np.sum((best - mu[sub]) / bernoulli_kl(mu[sub], np.full(sub.sum(), best))))
