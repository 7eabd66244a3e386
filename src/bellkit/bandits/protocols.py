"""What a bandit policy, a bandit problem and a contextual learner are: the shapes the runners rely on.

The policies and problems in :mod:`bellkit.bandits` follow these; a user's own class that does too
can be passed to :func:`~bellkit.bandits.simulate` or :func:`~bellkit.bandits.run_contextual`
(``isinstance`` checks against them name what is missing).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from bellkit._types import FloatArray, IntArray

__all__ = [
    "BanditPolicy",
    "BanditProblem",
    "ContextualBanditLearner",
    "ContextualProblem",
    "FullInformationLearner",
]


@runtime_checkable
class BanditPolicy(Protocol):
    """A k-armed policy vectorised over runs: its state is a NamedTuple of ``(runs, k)`` arrays."""

    def init(self, runs: int, k: int) -> Any:
        """The state before the first pull."""
        ...

    def select(self, state: Any, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run at step ``t`` (from 1); reads ``state`` without changing it."""
        ...

    def update(self, state: Any, arms: IntArray, rewards: FloatArray, t: int) -> Any:
        """The state after the pulled arms paid ``rewards``."""
        ...


@runtime_checkable
class BanditProblem(Protocol):
    """A k-armed problem: each run draws its arm means, then rewards around them."""

    @property
    def k(self) -> int:
        """Number of arms."""
        ...

    def run_means(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """Each run's arm means ``(runs, k)``."""
        ...

    def noise(self, runs: int, rng: np.random.Generator) -> FloatArray:
        """One step's noise for every run."""
        ...

    def rewards(self, means: FloatArray, actions: Any, noise: FloatArray) -> FloatArray:
        """The pulled arms' rewards."""
        ...

    def drift(self, means: FloatArray, rng: np.random.Generator) -> None:
        """Move the means after a step (non-stationary problems); a no-op otherwise."""
        ...


@runtime_checkable
class ContextualProblem(Protocol):
    """A stream of contexts with every arm's reward (only the pulled one is shown to a bandit learner)."""

    def stream(self, rng: np.random.Generator, steps: int | None = None) -> tuple[FloatArray, FloatArray]:
        """Contexts ``(T, d)`` and rewards ``(T, k)``."""
        ...


@runtime_checkable
class ContextualBanditLearner(Protocol):
    """A learner with bandit feedback (``feedback = "bandit"``): it sees only the pulled arm's reward."""

    feedback: str
    """``"bandit"``."""

    def init(self, k: int, d: int) -> Any:
        """The state before the first round."""
        ...

    def select(self, state: Any, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """The arm for context ``x`` in round ``t``; reads ``state`` without changing it."""
        ...

    def update(self, state: Any, x: FloatArray, arm: int, reward: float) -> Any:
        """The state after ``arm`` paid ``reward`` in context ``x``."""
        ...


@runtime_checkable
class FullInformationLearner(Protocol):
    """An online learner that sees every arm's reward (``feedback = "full"``; the supervised baseline)."""

    feedback: str
    """``"full"``."""

    def init(self, k: int, d: int) -> Any:
        """The state before the first round."""
        ...

    def select(self, state: Any, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """The predicted best arm for context ``x``."""
        ...

    def update_all(self, state: Any, x: FloatArray, rewards: FloatArray) -> Any:
        """The state after every arm's reward in context ``x`` was revealed."""
        ...
