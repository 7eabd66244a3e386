"""What a tabular learner runs: :class:`TabularConfig`, imported by both drivers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from bellkit.specs import check_count, check_number
from bellkit.tabular.exploration import Exploration, as_exploration
from bellkit.tabular.parsing import parse_alpha, parse_exploration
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
        object.__setattr__(self, "steps", check_count("steps", self.steps))
        if self.gamma is not None:
            object.__setattr__(self, "gamma", check_number("gamma", self.gamma, low=0.0, high=1.0))
        limit = check_count("max_episode_steps", self.max_episode_steps, none=True)
        object.__setattr__(self, "max_episode_steps", limit)
        object.__setattr__(self, "q_init", check_number("q_init", self.q_init, finite=True))
        object.__setattr__(self, "n_checkpoints", check_count("n_checkpoints", self.n_checkpoints))
        # The CLI's and sweep files' spec strings are the API's too: one grammar (tabular.parsing).
        alpha = parse_alpha(self.alpha) if isinstance(self.alpha, str) else self.alpha
        epsilon = parse_exploration(self.epsilon) if isinstance(self.epsilon, str) else self.epsilon
        object.__setattr__(self, "alpha", as_step_size(alpha))
        object.__setattr__(self, "epsilon", as_exploration(epsilon))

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
