"""A k-armed bandit as a Gymnasium env: one-step episodes, ``Discrete(k)`` actions."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from bellkit._types import Seed
from bellkit.seeding import make_rng


class BanditEnv(gym.Env[np.int64, np.int64]):
    """A bandit problem as a Gymnasium env.

    The observation is always 0 (``Discrete(1)``); ``step(a)`` pulls arm ``a`` and ends the
    episode. ``info`` carries the chosen arm's ``expected_reward`` and the ``optimal_action``. A
    testbed problem draws its arm means when the env is seeded (``reset(seed=...)``).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, problem: Any, seed: Seed = None) -> None:
        self.problem = problem
        self.observation_space = gym.spaces.Discrete(1)
        self.action_space = gym.spaces.Discrete(problem.k)
        self._rng = make_rng(seed)
        self.means = problem.run_means(1, self._rng)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        """Start an episode; a seed redraws the generator (and a testbed's means)."""
        super().reset(seed=seed)
        if seed is not None:
            self._rng = make_rng(seed)
            self.means = self.problem.run_means(1, self._rng)
        return np.int64(0), {"optimal_action": int(np.argmax(self.means[0]))}

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        """Pull ``action``; the episode ends at once."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        a = np.array([int(action)])
        reward = float(self.problem.rewards(self.means, a, self.problem.noise(1, self._rng))[0])
        info = {
            "expected_reward": float(self.means[0, int(action)]),
            "optimal_action": int(np.argmax(self.means[0])),
        }
        self.problem.drift(self.means, self._rng)
        return np.int64(0), reward, True, False, info
