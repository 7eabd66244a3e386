"""How the learner picks actions: epsilon-greedy (the lecture's select_action), softmax, UCB bonus.

Each strategy is a frozen dataclass with a ``kind`` code and a schedule; the rule itself is
:func:`bellkit.tabular.step.select_action` (and ``action_probabilities``), which both drivers call.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from bellkit.specs import check_number
from bellkit.tabular.schedules import Constant, Schedule, as_schedule, check_schedule

__all__ = ["UCB", "EpsilonGreedy", "Exploration", "Softmax", "as_exploration"]


class _Rule(ABC):
    """``probabilities`` and ``select`` of a strategy with a ``kind`` code and a ``schedule``."""

    kind: ClassVar[int]

    @property
    @abstractmethod
    def schedule(self) -> Schedule:
        """The schedule of the strategy's parameter (epsilon, temperature or c)."""

    def probabilities(self, q: Sequence[float], t: int, counts: Sequence[int] | None = None) -> list[float]:
        """The action probabilities in a state with action values ``q`` at step ``t``.

        ``counts`` are the state's visit counts per action (UCB reads them); disallowed actions
        carry ``Q = -inf`` and get probability 0.
        """
        from bellkit.tabular.step import action_probabilities

        A = len(q)
        out = [0.0] * A
        value = self.schedule.value(t)
        action_probabilities(list(q), self.kind, value, _counts(counts, A), out, [0.0] * A)
        return out

    def select(self, q: Sequence[float], t: int, rng: Any, counts: Sequence[int] | None = None) -> int:
        """Draw an action; ``rng`` is anything with ``random()`` (``random.Random``, a numpy Generator)."""
        from bellkit.tabular.step import as_stream, select_action

        A, value = len(q), self.schedule.value(t)
        numbers = as_stream(rng)
        return int(select_action(list(q), self.kind, value, _counts(counts, A), numbers, [0.0] * A))


def _counts(counts: Sequence[int] | None, A: int) -> list[int]:
    return [0] * A if counts is None else [int(k) for k in counts]


@dataclass(frozen=True)
class EpsilonGreedy(_Rule):
    """With probability ``epsilon`` a uniformly random action, else a greedy one.

    Ties among maximal actions are broken uniformly at random (so that ``epsilon = 0`` with an
    all-zero ``Q`` is not biased towards action 0). This is the lecture's ``select_action``.
    """

    epsilon: Schedule = field(default_factory=lambda: Constant(0.1))
    """Exploration rate (a number or a schedule over steps)."""

    kind: ClassVar[int] = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "epsilon", as_schedule(self.epsilon, "epsilon"))
        check_schedule(self.epsilon, "epsilon", 0.0, 1.0)

    @property
    def schedule(self) -> Schedule:
        """The schedule the compiled path reads."""
        return self.epsilon


@dataclass(frozen=True)
class Softmax(_Rule):
    """Boltzmann exploration: ``P(a) proportional to exp(Q(s, a) / temperature)``."""

    temperature: Schedule = field(default_factory=lambda: Constant(1.0))
    """Temperature (a number or a schedule); must stay positive."""

    kind: ClassVar[int] = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "temperature", as_schedule(self.temperature, "temperature"))
        check_schedule(self.temperature, "softmax temperature", 0.0, math.inf, low_open=True)

    @property
    def schedule(self) -> Schedule:
        """The schedule the compiled path reads."""
        return self.temperature


@dataclass(frozen=True)
class UCB(_Rule):
    """Count-based bonus: ``argmax_a Q(s, a) + c sqrt(ln N(s) / N(s, a))``, untried actions first.

    References:
        Auer, Cesa-Bianchi and Fischer, "Finite-time analysis of the multiarmed bandit problem",
        Machine Learning 47 (2002), applied per state.
    """

    c: float = 1.0
    """Bonus scale."""

    kind: ClassVar[int] = 2

    def __post_init__(self) -> None:
        check_number("UCB c", self.c, low=0.0, high=math.inf, high_open=True)

    @property
    def schedule(self) -> Schedule:
        """The schedule the compiled path reads (the constant ``c``)."""
        return Constant(self.c)


Exploration = EpsilonGreedy | Softmax | UCB


def as_exploration(epsilon: float | Schedule | Exploration) -> Exploration:
    """A number or schedule becomes :class:`EpsilonGreedy`; a strategy is returned as is.

    Raises:
        TypeError: For anything else.
    """
    if isinstance(epsilon, (EpsilonGreedy, Softmax, UCB)):
        return epsilon
    return EpsilonGreedy(as_schedule(epsilon, "epsilon"))
