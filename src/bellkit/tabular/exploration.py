"""How the learner picks actions: epsilon-greedy (the lecture's select_action), softmax, UCB bonus.

Each strategy is a frozen dataclass with a ``kind`` code and a schedule, so the compiled fast
path implements exactly the same rule.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import ClassVar

from bellkit.specs import check_number
from bellkit.tabular.schedules import Constant, Schedule, as_schedule, check_schedule

__all__ = ["UCB", "EpsilonGreedy", "Exploration", "Softmax", "as_exploration"]


@dataclass(frozen=True)
class EpsilonGreedy:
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

    def probabilities(self, q: list[float], t: int, counts: list[int] | None = None) -> list[float]:
        """The action probabilities in a state with action values ``q`` at step ``t``."""
        eps = self.epsilon.value(t)
        best = max(q)
        tied = [i for i, v in enumerate(q) if v == best]
        n = sum(v != -math.inf for v in q)  # disallowed actions carry Q = -inf
        return [
            (eps / n if v != -math.inf else 0.0) + ((1 - eps) / len(tied) if i in tied else 0.0)
            for i, v in enumerate(q)
        ]

    def select(self, q: list[float], t: int, rng: random.Random, counts: list[int] | None = None) -> int:
        """Draw an action."""
        if rng.random() < self.epsilon.value(t):
            return random_allowed(q, rng)
        return argmax_random(q, rng)


@dataclass(frozen=True)
class Softmax:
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

    def probabilities(self, q: list[float], t: int, counts: list[int] | None = None) -> list[float]:
        """The action probabilities in a state with action values ``q`` at step ``t``."""
        tau = self.temperature.value(t)
        if tau <= 0:
            raise ValueError(f"softmax temperature must be positive, got {tau} at step {t}")
        top = max(q)
        w = [math.exp((v - top) / tau) for v in q]
        total = sum(w)
        return [x / total for x in w]

    def select(self, q: list[float], t: int, rng: random.Random, counts: list[int] | None = None) -> int:
        """Draw an action."""
        p = self.probabilities(q, t)
        u, acc = rng.random(), 0.0
        for i, pi in enumerate(p):
            acc += pi
            if u < acc:
                return i
        return len(q) - 1


@dataclass(frozen=True)
class UCB:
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

    def scores(self, q: list[float], counts: list[int]) -> list[float]:
        """``Q + bonus``; ``inf`` for untried actions, ``-inf`` for disallowed ones (``Q = -inf``)."""
        n = sum(counts)
        log_n = math.log(n) if n > 0 else 0.0
        return [
            -math.inf if v == -math.inf else (v + self.c * math.sqrt(log_n / k) if k > 0 else math.inf)
            for v, k in zip(q, counts, strict=True)
        ]

    def probabilities(self, q: list[float], t: int, counts: list[int] | None = None) -> list[float]:
        """Uniform over the maximal scores."""
        s = self.scores(q, counts or [0] * len(q))
        best = max(s)
        tied = [i for i, v in enumerate(s) if v == best]
        return [1.0 / len(tied) if i in tied else 0.0 for i in range(len(q))]

    def select(self, q: list[float], t: int, rng: random.Random, counts: list[int] | None = None) -> int:
        """The action with the largest score, ties at random."""
        return argmax_random(self.scores(q, counts or [0] * len(q)), rng)


Exploration = EpsilonGreedy | Softmax | UCB


def random_allowed(q: list[float], rng: random.Random) -> int:
    """A uniformly random action among those allowed (``Q > -inf``)."""
    n = len(q)
    if q.count(-math.inf) == 0:
        return int(rng.random() * n)
    allowed = [i for i, v in enumerate(q) if v != -math.inf]
    return allowed[int(rng.random() * len(allowed))]


def argmax_random(values: list[float], rng: random.Random) -> int:
    """Index of a maximal value, uniformly among ties (one draw only when there is a tie)."""
    best = max(values)
    n_tied = values.count(best)
    if n_tied == 1:
        return values.index(best)
    k = int(rng.random() * n_tied)
    return [i for i, v in enumerate(values) if v == best][k]


def as_exploration(epsilon: float | Schedule | Exploration) -> Exploration:
    """A number or schedule becomes :class:`EpsilonGreedy`; a strategy is returned as is.

    Raises:
        TypeError: For anything else.
    """
    if isinstance(epsilon, (EpsilonGreedy, Softmax, UCB)):
        return epsilon
    return EpsilonGreedy(as_schedule(epsilon, "epsilon"))
