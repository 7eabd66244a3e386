"""What the host counts during a DQN run: steps, running returns, finished episodes, losses.

The training state on the device counts environment steps too (``TrainState.env_steps``, which
the schedules read); :class:`RunCounts` is the host's side, kept beside the loop and written into
checkpoints whole.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["RunCounts"]


@dataclass
class RunCounts:
    """The host's counters of one run.

    Attributes:
        num_envs: Environments stepped together.
        env_steps: Environment steps so far (summed over the envs).
        vec_steps: Vector steps so far (one per ``env.step`` of all the envs).
        running: Each env's return so far in its current episode.
        episode_returns: The undiscounted return of each finished episode, in the order they ended.
        episode_ends: ``env_steps`` when each of them ended.
        losses: ``(env_steps, mean loss)`` of each training phase.
    """

    num_envs: int
    env_steps: int = 0
    vec_steps: int = 0
    running: np.ndarray = field(default_factory=lambda: np.zeros(0))
    episode_returns: list[float] = field(default_factory=list)
    episode_ends: list[int] = field(default_factory=list)
    losses: list[tuple[int, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.running.size == 0:
            self.running = np.zeros(self.num_envs)

    def step(self, reward: np.ndarray, ended_envs: list[int]) -> tuple[float, ...]:
        """Count one vector step; add the rewards and close the episodes of ``ended_envs``.

        Returns:
            The returns of the episodes that ended.
        """
        self.vec_steps += 1
        self.env_steps += self.num_envs
        self.running += reward
        ended = []
        for i in ended_envs:
            ended.append(float(self.running[i]))
            self.episode_returns.append(float(self.running[i]))
            self.episode_ends.append(self.env_steps)
            self.running[i] = 0.0
        return tuple(ended)

    def to_meta(self) -> dict[str, Any]:
        """The counters as JSON data (a checkpoint's metadata)."""
        return {
            "env_steps": self.env_steps,
            "vec_steps": self.vec_steps,
            "running": self.running.tolist(),
            "episode_returns": self.episode_returns,
            "episode_ends": self.episode_ends,
            "losses": self.losses,
        }

    @classmethod
    def from_meta(cls, meta: dict[str, Any], num_envs: int) -> RunCounts:
        """The counters a checkpoint's (already checked) metadata holds."""
        return cls(
            num_envs,
            int(meta["env_steps"]),
            int(meta["vec_steps"]),
            np.asarray(meta["running"], dtype=np.float64),
            [float(x) for x in meta["episode_returns"]],
            [int(x) for x in meta["episode_ends"]],
            [(int(s), float(v)) for s, v in meta["losses"]],
        )
