"""The lecture's warning, measured: DQN without replay and a target network, with replay only, with both.

Variants (all else equal, see ``ABLATION_BASE``):

* ``neither``: the replay buffer holds only the latest ``batch_size`` transitions, so each minibatch
  is the recent, strongly correlated stretch of experience, and the target is the online network
  itself (``target_update_interval = 1``): the plain semi-gradient Q-learning the notes warn about.
* ``replay``: a 50,000-transition buffer sampled uniformly; still no separate target network.
* ``replay+target``: the buffer and a target network copied every 1,000 steps (DQN).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from bellkit._types import Seed
from bellkit.deep.compiled import ManyResult, train_many
from bellkit.deep.config import DQNConfig
from bellkit.deep.envs import JAX_ENVS
from bellkit.seeding import seed_list

#: Shared settings of the three variants: a small network updated every 4 steps.
ABLATION_BASE = DQNConfig(
    hidden_sizes=(64, 64),
    learning_rate=5e-4,
    batch_size=32,
    buffer_size=50_000,
    learning_starts=1_000,
    train_freq=4,
    gradient_steps=1,
    target_update_interval=1_000,
    exploration_fraction=0.2,
    exploration_final_eps=0.04,
)

VARIANTS = ("neither", "replay", "replay+target")


def ablation_configs(base: DQNConfig = ABLATION_BASE) -> dict[str, DQNConfig]:
    """The three configurations, derived from ``base``."""
    window = max(base.batch_size, base.n_step + 1) * base.num_envs
    return {
        "neither": base.replace(buffer_size=window, target_update_interval=1),
        "replay": base.replace(target_update_interval=1),
        "replay+target": base,
    }


@dataclass(frozen=True)
class AblationResult:
    """Per-variant training results and learning curves.

    Attributes:
        env: The env trained on.
        steps: Evaluation points of the learning curves (environment steps).
        curves: Variant name -> ``(seeds, points)`` mean return of the last 10 episodes.
        final: Variant name -> greedy evaluation return of each seed's final network.
        runs: Variant name -> the full :class:`ManyResult`.
    """

    env: str
    steps: np.ndarray
    curves: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    runs: dict[str, ManyResult]


def ablation(
    env: str = "CartPole-v1",
    seeds: int | Sequence[Seed] = 10,
    total_steps: int = 50_000,
    base: DQNConfig = ABLATION_BASE,
    points: int = 50,
    eval_episodes: int = 10,
    progress: Callable[[str, int, int], None] | None = None,
    *,
    seed: Seed = 0,
) -> AblationResult:
    """Train each variant on ``seeds`` seeds (compiled, all seeds in one call per variant).

    ``seeds`` is a count (spawned from ``seed``) or the seeds themselves, as everywhere
    (:func:`bellkit.seeding.seed_list`); every variant trains on the same seeds.

    ``progress(variant, index, total)``, when given, is called as each variant starts (index from 1).

    Raises:
        ValueError: For an env with no JAX version (the ablation runs on the compiled path).
    """
    if env not in JAX_ENVS:
        raise ValueError(
            f"the ablation runs on the compiled path; no JAX version of {env!r} ({sorted(JAX_ENVS)})"
        )
    run_seeds = seed_list(seeds, seed, bits=32)
    if len(run_seeds) < 2:
        raise ValueError(f"the ablation needs at least 2 seeds for intervals, got {seeds!r}")
    curves, final, runs = {}, {}, {}
    steps = np.zeros(points)
    variants = ablation_configs(base)
    for i, (name, cfg) in enumerate(variants.items()):
        if progress is not None:
            progress(name, i + 1, len(variants))
        res = train_many(cfg, env, run_seeds, total_steps, eval_episodes=eval_episodes)
        steps, curves[name] = res.learning_curve(points=points)
        final[name] = res.eval_returns.mean(axis=1)
        runs[name] = res
    return AblationResult(env=env, steps=steps, curves=curves, final=final, runs=runs)
