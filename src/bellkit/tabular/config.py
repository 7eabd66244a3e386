"""What a tabular learner runs: :class:`TabularConfig`, imported by both drivers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from bellkit.tabular.exploration import Exploration, as_exploration
from bellkit.tabular.schedules import Schedule
from bellkit.tabular.step_sizes import StepSize, as_step_size

if TYPE_CHECKING:
    from bellkit.tabular.step import Learner, Run

__all__ = ["ALGORITHMS", "Algorithm", "TabularConfig", "algorithm_name"]

Algorithm = Literal["q_learning", "sarsa", "expected_sarsa", "double_q"]
ALGORITHMS: tuple[str, ...] = ("q_learning", "sarsa", "expected_sarsa", "double_q")
#: Other spellings the command line and the explorer accept.
ALIASES: dict[str, str] = {
    "q": "q_learning",
    "q-learning": "q_learning",
    "expected-sarsa": "expected_sarsa",
    "double-q": "double_q",
    "double_q_learning": "double_q",
}


def algorithm_name(text: str) -> Algorithm:
    """The algorithm ``text`` names (``q-learning`` is ``q_learning``).

    Raises:
        ValueError: For an unknown name, listing the known ones.
    """
    algo = ALIASES.get(text, text)
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {text!r}; known: {', '.join(ALGORITHMS)}")
    return algo  # type: ignore[return-value]


@dataclass(frozen=True)
class TabularConfig:
    """What to learn and how; ``dataclasses.replace`` builds variants."""

    algorithm: Algorithm = "q_learning"
    """One of ``q_learning``, ``sarsa``, ``expected_sarsa``, ``double_q``."""
    steps: int = 100_000
    """Environment steps per seed."""
    alpha: float | StepSize = 0.1
    """Step size: a number (constant), ``ConstantStep`` or ``CountStep(omega)`` (1 / N^omega)."""
    epsilon: float | Schedule | Exploration = 0.1
    """Exploration: a number or schedule (epsilon-greedy), or ``Softmax`` / ``UCB``."""
    gamma: float | None = None
    """Discount; ``None`` takes the model's (required for plain Gymnasium envs)."""
    q_init: float = 0.0
    """Initial action values (optimistic when large)."""
    max_episode_steps: int | None = None
    """Truncate episodes after this many steps (bootstrapping); ``None``: the env's own limits."""
    n_checkpoints: int = 20
    """How many evenly spaced snapshots of Q to keep for the learning curves."""

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {self.algorithm!r}")
        if not isinstance(self.steps, (int, np.integer)) or self.steps < 1:
            raise ValueError(f"steps must be a positive integer, got {self.steps!r}")
        if self.gamma is not None and not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be positive or None, got {self.max_episode_steps}")
        if not np.isfinite(self.q_init):
            raise ValueError(f"q_init must be finite, got {self.q_init}")
        if self.n_checkpoints < 1:
            raise ValueError(f"n_checkpoints must be at least 1, got {self.n_checkpoints}")
        object.__setattr__(self, "alpha", as_step_size(self.alpha))
        object.__setattr__(self, "epsilon", as_exploration(self.epsilon))

    @property
    def step_size(self) -> StepSize:
        """``alpha`` as a step-size object."""
        return as_step_size(self.alpha)

    @property
    def exploration(self) -> Exploration:
        """``epsilon`` as an exploration strategy."""
        return as_exploration(self.epsilon)

    def learner(self, gamma: float) -> Learner:
        """The rule as the numbers :mod:`bellkit.tabular.step` reads, with discount ``gamma``."""
        from bellkit.tabular.step import Learner

        kind, start, end, rate = self.exploration.schedule.params()
        step_kind, step_param = self.step_size.params()
        return Learner(
            algorithm=ALGORITHMS.index(self.algorithm),
            explore=self.exploration.kind,
            schedule_kind=int(kind),
            schedule_start=float(start),
            schedule_end=float(end),
            schedule_rate=float(rate),
            step_kind=int(step_kind),
            step_param=float(step_param),
            gamma=float(gamma),
        )

    def run(self, checkpoints: np.ndarray) -> Run:
        """Length, start values and snapshot steps of one run."""
        from bellkit.tabular.step import Run

        return Run(
            q_init=float(self.q_init),
            steps=int(self.steps),
            max_len=int(self.max_episode_steps or 0),
            checkpoints=np.asarray(checkpoints, dtype=np.int64),
        )
