"""bsuite's DeepSea as a Gymnasium env, ``gym.make("bellkit/DeepSea-v0", size=N)``.

The dynamics are :func:`bellkit.mdp.examples.deep_sea`'s (and the JAX env's,
:class:`bellkit.deep.envs.DeepSea`): an ``N x N`` grid walked from the top-left corner one row
down per step, "right" or "left" in each cell by a per-cell action mapping, "right" costing
``0.01 / N`` and paying 1 in the last column. Importing bellkit registers the id (when Gymnasium is
imported, so that ``import bellkit`` stays fast).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from bellkit._memory import require_memory
from bellkit.mdp.testbeds import deep_sea_mapping as action_mapping
from bellkit.specs import check_count, check_number

ENV_ID = "bellkit/DeepSea-v0"


class DeepSeaEnv(gym.Env[np.ndarray, np.int64]):
    """DeepSea(N) (Osband et al. 2020, bsuite): exploration that epsilon-greedy needs ``2^N`` episodes for.

    The observation is the ``N x N`` one-hot grid of the current cell (float32; all zeros after the
    last row, as bsuite's); actions are 0 and 1, which of them is "right" drawn per cell. Every
    episode ends (``terminated``) after ``N`` steps; the only way to the reward 1 is "right" at
    every step, for a return of ``1 - 0.01`` (``optimal_return``).

    Args:
        size: ``N``.
        mapping_seed: Seeds the action mapping as bsuite's ``mapping_seed``. ``None``: drawn from the
            seed of the first ``reset`` (bsuite's draw with that seed), or from the env's generator
            if the first reset has none.
        randomize_actions: Draw a mapping (``False``: action 1 is "right" everywhere).
        move_cost: bsuite's unscaled move cost.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        size: int = 10,
        mapping_seed: int | None = None,
        randomize_actions: bool = True,
        move_cost: float = 0.01,
    ) -> None:
        self.size = int(check_count("size", size))
        require_memory(4 * self.size**2, f"DeepSea's {self.size} x {self.size} observation")
        self.move_cost = float(check_number("move_cost", move_cost, finite=True))
        if mapping_seed is not None:
            mapping_seed = int(check_count("mapping_seed", mapping_seed, low=0))
        self.randomize_actions = bool(randomize_actions)
        self.mapping: np.ndarray | None = None
        if not self.randomize_actions:
            self.mapping = action_mapping(self.size, None)
        elif mapping_seed is not None:
            self.mapping = action_mapping(self.size, mapping_seed)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (self.size, self.size), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self._row = self._column = 0

    @property
    def optimal_return(self) -> float:
        """The best return: 1 less ``N`` moves right at ``move_cost / N`` each."""
        return 1.0 - self.move_cost

    def _observation(self) -> np.ndarray:
        obs = np.zeros((self.size, self.size), np.float32)
        if self._row < self.size:
            obs[self._row, self._column] = 1.0
        return obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Back to the top-left cell (drawing the mapping on the first reset, see ``mapping_seed``)."""
        super().reset(seed=seed)
        if self.mapping is None:
            draw = seed if seed is not None else int(self.np_random.integers(2**31))
            self.mapping = action_mapping(self.size, draw)
        self._row = self._column = 0
        return self._observation(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One row down, one column right or left; pays as bsuite's deterministic DeepSea."""
        if self.mapping is None:
            raise RuntimeError("call reset before step")
        if self._row >= self.size:
            raise RuntimeError("the episode has ended; call reset")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0 or 1, got {action!r}")
        right = int(action) == self.mapping[self._row, self._column]
        reward = 0.0
        if right:
            if self._column == self.size - 1:
                reward += 1.0
            self._column = min(self._column + 1, self.size - 1)
            reward -= self.move_cost / self.size
        else:
            self._column = max(self._column - 1, 0)
        self._row += 1
        return self._observation(), reward, self._row == self.size, False, {}


def register() -> None:
    """Register ``bellkit/DeepSea-v0`` with Gymnasium (once)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="bellkit.mdp.deep_sea_env:DeepSeaEnv")
