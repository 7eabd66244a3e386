"""Contextual bandits: problems, policies, and the lecture's reduction of online learning to bandits.

The lecture: "there is a generalization of bandits to contextual bandits where we add back states
... an independent bandit problem for each state", and online learning is the case where the state
is the instance ``x_t``, the action the prediction, and the reward ``-loss``. With a labelled
dataset, :class:`SupervisedBandit` turns that into bandit feedback: the learner sees only whether
*its* prediction was right.

A contextual learner (:mod:`bellkit.bandits.protocols`) has ``init(k, d) -> state``,
``select(state, x, t, rng) -> arm`` (which reads the state without changing it) and
``update(state, x, arm, reward) -> state``, or ``update_all(state, x, rewards) -> state`` when it sees
every arm's reward; ``run_contextual`` runs one pass.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from bellkit._extras import import_extra
from bellkit._types import FloatArray, IntArray, Seed
from bellkit.bandits.protocols import ContextualBanditLearner, ContextualProblem, FullInformationLearner
from bellkit.choice import argmax_random
from bellkit.seeding import make_rng
from bellkit.specs import Form, Param, Registry, check_number

__all__ = [
    "ContextualResult",
    "EpsilonGreedyRegressor",
    "FullInformationRidge",
    "LinUCB",
    "LinearPayoff",
    "LinearThompson",
    "PerState",
    "Ridge",
    "SupervisedBandit",
    "TabularContextual",
    "digits_bandit",
    "run_contextual",
]


# ---------------------------------------------------------------------- problems
@dataclass(frozen=True, eq=False)
class SupervisedBandit:
    """A labelled dataset as a bandit: context ``x_t``, action = predicted label, reward 1 if right.

    One pass visits the rows in a random order (from the seed). Only the chosen action's reward is
    revealed to the learner; :class:`FullInformationRidge` is the learner that sees the label.
    """

    X: FloatArray
    """Features ``(n, d)``."""
    y: IntArray
    """Labels ``(n,)`` in ``0..k-1``."""

    def __post_init__(self) -> None:
        X = np.asarray(self.X, dtype=np.float64)
        y = np.asarray(self.y)
        if X.ndim != 2 or y.ndim != 1 or X.shape[0] != y.shape[0]:
            raise ValueError(f"SupervisedBandit needs X (n, d) and y (n,); got {X.shape} and {y.shape}")
        if not np.isfinite(X).all():
            row = int(np.argwhere(~np.isfinite(X))[0][0])
            raise ValueError(f"X row {row} has a non-finite feature")
        if y.size and (not np.issubdtype(y.dtype, np.integer) or y.min() < 0):
            raise ValueError("y must hold non-negative integer labels")
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "y", y.astype(np.int64))

    @property
    def k(self) -> int:
        """Number of actions (labels)."""
        return int(self.y.max()) + 1

    @property
    def d(self) -> int:
        """Context dimension."""
        return int(self.X.shape[1])

    def stream(self, rng: np.random.Generator, steps: int | None = None) -> tuple[FloatArray, FloatArray]:
        """Contexts ``(T, d)`` and the reward of every action ``(T, k)`` (1 for the true label)."""
        order = rng.permutation(self.y.size)
        if steps is not None:
            order = order[:steps]
        rewards = np.zeros((order.size, self.k))
        rewards[np.arange(order.size), self.y[order]] = 1.0
        return self.X[order], rewards


@dataclass(frozen=True, eq=False)
class LinearPayoff:
    """Synthetic linear payoffs: ``r = x . theta_a + noise``, ``x ~ N(0, I / d)``, ``theta_a ~ N(0, I)``."""

    k: int = 5
    """Actions."""
    d: int = 10
    """Context dimension."""
    noise_sd: float = 0.1
    """Reward noise."""
    seed: int = 0
    """Seed of the hidden parameters."""

    def stream(self, rng: np.random.Generator, steps: int | None = None) -> tuple[FloatArray, FloatArray]:
        """Contexts and the (noisy) reward of every action."""
        n = 1000 if steps is None else steps
        theta = np.random.default_rng(self.seed).standard_normal((self.k, self.d))
        X = rng.standard_normal((n, self.d)) / np.sqrt(self.d)
        return X, X @ theta.T + self.noise_sd * rng.standard_normal((n, self.k))


@dataclass(frozen=True, eq=False)
class TabularContextual:
    """The lecture's "independent bandit problem for each state": Bernoulli arms per state.

    Contexts are one-hot encodings of a uniformly drawn state.
    """

    means: FloatArray
    """Success probabilities ``(n_states, k)``."""

    def __post_init__(self) -> None:
        m = np.asarray(self.means, dtype=np.float64)
        if m.ndim != 2 or m.shape[1] < 2 or m.min() < 0 or m.max() > 1:
            raise ValueError(f"means must be (n_states, k >= 2) probabilities, got shape {m.shape}")
        object.__setattr__(self, "means", m)

    @property
    def k(self) -> int:
        """Actions."""
        return int(self.means.shape[1])

    def stream(self, rng: np.random.Generator, steps: int | None = None) -> tuple[FloatArray, FloatArray]:
        """One-hot contexts and Bernoulli rewards of every action."""
        n = 1000 if steps is None else steps
        s = rng.integers(0, self.means.shape[0], n)
        X = np.eye(self.means.shape[0])[s]
        return X, (rng.random((n, self.k)) < self.means[s]).astype(np.float64)


def digits_bandit() -> SupervisedBandit:
    """scikit-learn's bundled digits (1797 images of 8x8 pixels, 10 classes), features scaled to [0, 1].

    Raises:
        ImportError: If scikit-learn is not installed (``pip install bellkit[datasets]``).
    """
    data = import_extra("sklearn.datasets", "the digits example").load_digits()
    return SupervisedBandit(np.asarray(data.data) / 16.0, np.asarray(data.target))


# ---------------------------------------------------------------------- policies
class Ridge(NamedTuple):
    """Per-arm ridge regression: ``A_a^{-1}`` ``(k, d, d)``, ``b_a`` and ``theta_a = A_a^{-1} b_a``."""

    Ainv: FloatArray
    b: FloatArray
    theta: FloatArray


def ridge_init(k: int, d: int, reg: float) -> Ridge:
    """``A_a = reg I`` for every arm, no data."""
    return Ridge(Ainv=np.repeat(np.eye(d)[None] / reg, k, axis=0), b=np.zeros((k, d)), theta=np.zeros((k, d)))


def ridge_update(state: Ridge, x: FloatArray, arm: int, reward: float) -> Ridge:
    """Add ``(x, reward)`` to ``arm``'s regression (Sherman-Morrison update of ``A^{-1}``, in place)."""
    Ainv = state.Ainv[arm]
    Ax = Ainv @ x
    Ainv -= np.outer(Ax, Ax) / (1.0 + x @ Ax)
    state.b[arm] += reward * x
    state.theta[arm] = Ainv @ state.b[arm]
    return state


class _RidgeLearner:
    """The contextual learners built on per-arm ridge regression: one model, one update."""

    reg: float
    feedback: ClassVar[str] = "bandit"

    def init(self, k: int, d: int) -> Ridge:
        """Fresh state."""
        return ridge_init(k, d, self.reg)

    def update(self, state: Ridge, x: FloatArray, arm: int, reward: float) -> Ridge:
        """Ridge update of the chosen arm."""
        return ridge_update(state, x, arm, reward)

    @staticmethod
    def widths(state: Ridge, x: FloatArray) -> FloatArray:
        """``sqrt(x^T A_a^{-1} x)`` per arm: the confidence width of each prediction."""
        return np.asarray(np.sqrt(np.einsum("i,kij,j->k", x, state.Ainv, x)))


@dataclass(frozen=True)
class LinUCB(_RidgeLearner):
    """Disjoint LinUCB: ``argmax_a x . theta_a + alpha sqrt(x^T A_a^{-1} x)``.

    References:
        Li, Chu, Langford and Schapire, "A contextual-bandit approach to personalized news article
        recommendation", WWW 2010 (Algorithm 1).
    """

    alpha: float = 1.0
    """Width of the confidence bonus (>= 0)."""
    reg: float = 1.0
    """Ridge regularisation (``A_a = reg I + sum x x^T``)."""

    def __post_init__(self) -> None:
        check_number("LinUCB alpha", self.alpha, low=0.0, finite=True)
        check_number("reg", self.reg, low=0.0, low_open=True, finite=True)

    def select(self, state: Ridge, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """The arm with the largest upper confidence bound."""
        return _argmax(state.theta @ x + self.alpha * self.widths(state, x), rng)


@dataclass(frozen=True)
class LinearThompson(_RidgeLearner):
    """Linear Thompson sampling: ``theta_a ~ N(theta_hat_a, v^2 A_a^{-1})``, pull the best sample.

    References:
        Agrawal and Goyal, "Thompson sampling for contextual bandits with linear payoffs", ICML 2013.
    """

    v: float = 0.25
    """Posterior scale (> 0)."""
    reg: float = 1.0
    """Ridge regularisation."""

    def __post_init__(self) -> None:
        check_number("linear Thompson v", self.v, low=0.0, low_open=True, finite=True)
        check_number("reg", self.reg, low=0.0, low_open=True, finite=True)

    def select(self, state: Ridge, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """Sample each arm's predicted reward from its posterior (exactly, in one dimension)."""
        mean = state.theta @ x
        return _argmax(mean + self.v * self.widths(state, x) * rng.standard_normal(mean.size), rng)


@dataclass(frozen=True)
class EpsilonGreedyRegressor(_RidgeLearner):
    """Epsilon-greedy over per-arm ridge regressors (a baseline)."""

    epsilon: float = 0.05
    """Exploration rate, in [0, 1]."""
    reg: float = 1.0
    """Ridge regularisation."""

    def __post_init__(self) -> None:
        check_number("epsilon", self.epsilon, low=0.0, high=1.0)
        check_number("reg", self.reg, low=0.0, low_open=True, finite=True)

    def select(self, state: Ridge, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """Greedy in the regressors' predictions, or random with probability epsilon."""
        k = state.theta.shape[0]
        if rng.random() < self.epsilon:
            return int(rng.integers(k))
        return _argmax(state.theta @ x, rng)


@dataclass(frozen=True)
class FullInformationRidge:
    """The online learner that sees the label: every arm's ridge model is updated every round.

    It is the same model as LinUCB's with full feedback (a
    :class:`~bellkit.bandits.protocols.FullInformationLearner`), so the gap between the two is the
    price of partial information.
    """

    reg: float = 1.0
    """Ridge regularisation."""
    feedback: ClassVar[str] = "full"

    def init(self, k: int, d: int) -> Ridge:
        """Fresh state."""
        return ridge_init(k, d, self.reg)

    def select(self, state: Ridge, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """Predict the best arm."""
        return _argmax(state.theta @ x, rng)

    def update_all(self, state: Ridge, x: FloatArray, rewards: FloatArray) -> Ridge:
        """Update every arm with its revealed reward."""
        for a, r in enumerate(rewards):
            state = ridge_update(state, x, a, float(r))
        return state


class PerStateState(NamedTuple):
    """One k-armed state per context state, and each state's visit count."""

    rows: list[Any]
    visits: IntArray


@dataclass(frozen=True)
class PerState:
    """Run an independent k-armed policy in each state (contexts must be one-hot states)."""

    policy: Any
    """A k-armed policy from :mod:`bellkit.bandits.policies`."""
    n_states: int
    """Number of states."""
    feedback: ClassVar[str] = "bandit"

    def init(self, k: int, d: int) -> PerStateState:
        """One row of the k-armed policy's state per context state."""
        base = self.policy.init(self.n_states, k)
        rows = [type(base)(*(v[s : s + 1] for v in base)) for s in range(self.n_states)]
        return PerStateState(rows=rows, visits=np.zeros(self.n_states, dtype=np.int64))

    def select(self, state: PerStateState, x: FloatArray, t: int, rng: np.random.Generator) -> int:
        """The state's own policy acts, at its own step count."""
        s = int(np.argmax(x))
        return int(self.policy.select(state.rows[s], int(state.visits[s]) + 1, rng)[0])

    def update(self, state: PerStateState, x: FloatArray, arm: int, reward: float) -> PerStateState:
        """The state's own policy learns."""
        s = int(np.argmax(x))
        state.visits[s] += 1
        t = int(state.visits[s])
        state.rows[s] = self.policy.update(state.rows[s], np.array([arm]), np.array([reward]), t)
        return state


def _argmax(values: FloatArray, rng: np.random.Generator) -> int:
    """One context's argmax, ties at random (the batched rule of the k-armed policies, one row)."""
    return int(argmax_random(values[None], rng)[0])


# ---------------------------------------------------------------------- simulation
@dataclass(frozen=True, eq=False)
class ContextualResult:
    """One pass of a contextual policy.

    Attributes:
        actions: Arm chosen each round ``(T,)``.
        rewards: Reward received ``(T,)``.
        best: Reward of the best arm each round (in hindsight) ``(T,)``.
        seconds: Wall time of the pass.
    """

    actions: IntArray
    rewards: FloatArray
    best: FloatArray
    seconds: float

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self)

    def _repr_html_(self) -> str:
        """The notebook view: rounds, the mean reward against the best arm's, and the regret."""
        from bellkit._display import card, num

        facts = [
            ("rounds", num(self.rewards.size)),
            ("mean reward", num(self.rewards.mean()) if self.rewards.size else "none"),
            ("best arm's mean reward (hindsight)", num(self.best.mean()) if self.best.size else "none"),
            ("regret", num(float((self.best - self.rewards).sum()))),
            ("seconds", num(self.seconds)),
        ]
        return card("ContextualResult", facts)

    @property
    def cumulative_accuracy(self) -> float:
        """Mean reward over the pass (for SupervisedBandit: the fraction predicted right)."""
        return float(self.rewards.mean())


def run_contextual(problem: Any, policy: Any, steps: int | None = None, seed: Seed = 0) -> ContextualResult:
    """One pass of ``policy`` over ``problem``'s context stream.

    Only the chosen action's reward is revealed, unless the policy is a
    :class:`~bellkit.bandits.protocols.FullInformationLearner` (it sees every arm's reward).

    Raises:
        TypeError: If ``problem`` has no context stream or ``policy`` is not a contextual learner.
    """
    import time

    if not isinstance(problem, ContextualProblem):
        raise TypeError(
            f"run_contextual needs a contextual problem (with stream), got {type(problem).__name__}"
        )
    feedback = getattr(policy, "feedback", None)
    full = feedback == "full" and isinstance(policy, FullInformationLearner)
    if not full and not (feedback == "bandit" and isinstance(policy, ContextualBanditLearner)):
        raise TypeError(
            f"{type(policy).__name__} is not a contextual learner: it needs init, select, update (or "
            "update_all) and feedback = 'bandit' or 'full' (a k-armed policy runs with simulate)"
        )
    rng = make_rng(seed)
    X, R = problem.stream(rng, steps)
    T, k = R.shape
    state = policy.init(k, X.shape[1])
    actions = np.empty(T, dtype=np.int64)
    rewards = np.empty(T)
    start = time.perf_counter()
    for t in range(T):
        x = X[t]
        a = policy.select(state, x, t + 1, rng)
        actions[t], rewards[t] = a, R[t, a]
        state = policy.update_all(state, x, R[t]) if full else policy.update(state, x, a, R[t, a])
    return ContextualResult(actions, rewards, R.max(axis=1), time.perf_counter() - start)


CONTEXTUAL_POLICIES = Registry(
    "contextual policy",
    (
        Form("linucb", (Param("alpha", default=1.0),), LinUCB, note="A >= 0"),
        Form("lints", (Param("v", default=0.25),), LinearThompson, note="V > 0"),
        Form("egreedy", (Param("epsilon", default=0.05),), EpsilonGreedyRegressor, note="0 <= E <= 1"),
        Form("full", (), FullInformationRidge, note="the full-information learner"),
    ),
)
"""Text forms of the contextual policies: ``linucb:A``, ``lints:V``, ``egreedy:E``, ``full``."""


def parse_contextual_policy(text: str) -> Any:
    """A contextual policy from its text form (see :data:`CONTEXTUAL_POLICIES`).

    Raises:
        ValueError: Naming the spec and the allowed forms.
    """
    return CONTEXTUAL_POLICIES.parse(text)
