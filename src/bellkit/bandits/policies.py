"""Bandit policies, vectorised over a leading axis of independent runs.

A policy is a frozen dataclass (its configuration) following :class:`~bellkit.bandits.protocols.BanditPolicy`.
``init(runs, k)`` returns its state, a NamedTuple of arrays with a leading axis of runs;
``select(state, t, rng)`` reads it (never changes it) and returns one arm per run;
``update(state, arms, rewards, t)`` returns the state after learning from the rewards (its arrays
are updated in place: copying them every step would cost more than the update). ``t`` counts steps
from 1. Ties are broken uniformly at random.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np

from bellkit._types import FloatArray, IntArray
from bellkit.choice import argmax_random, sample_rows
from bellkit.specs import Form, Param, Registry, check_number

__all__ = [
    "EXP3",
    "KLUCB",
    "UCB1",
    "DiscountedUCB",
    "EpsilonGreedy",
    "GradientBandit",
    "ThompsonSampling",
    "parse_policy",
]


class Estimates(NamedTuple):
    """Action-value estimates and pull counts ``(runs, k)``."""

    Q: FloatArray
    N: FloatArray


class Posterior(NamedTuple):
    """Reward sums, pull counts and sample means ``(runs, k)`` (Thompson sampling)."""

    S: FloatArray
    N: FloatArray
    Q: FloatArray


class Weights(NamedTuple):
    """Log-weights ``(runs, k)`` (EXP3)."""

    logw: FloatArray


class Preferences(NamedTuple):
    """Preferences ``(runs, k)`` and the running mean reward ``(runs,)`` (gradient bandit)."""

    H: FloatArray
    mean: FloatArray


class Discounted(NamedTuple):
    """Discounted reward sums and counts ``(runs, k)``."""

    S: FloatArray
    N: FloatArray


def _sample_average(
    Q: FloatArray, N: FloatArray, arms: IntArray, rewards: FloatArray, step: float | None
) -> None:
    """``Q += alpha (r - Q)`` for the pulled arms, ``alpha = 1 / N`` (sample average) or ``step``."""
    rows = np.arange(arms.size)
    N[rows, arms] += 1
    alpha = 1.0 / N[rows, arms] if step is None else step
    Q[rows, arms] += alpha * (rewards - Q[rows, arms])


@dataclass(frozen=True)
class EpsilonGreedy:
    """Greedy in the action-value estimates with probability ``1 - epsilon``, else a random arm.

    ``epsilon`` may decay as ``epsilon / t**decay``. Estimates are sample averages
    (``step_size=None``) or exponential recency-weighted averages (a constant ``step_size``), starting
    at ``initial`` (optimistic when large).

    References:
        Sutton and Barto (2018), Sections 2.2-2.6.
    """

    epsilon: float = 0.1
    """Exploration rate in [0, 1]."""
    step_size: float | None = None
    """``None``: sample averages; a number in (0, 1]: constant step size."""
    initial: float = 0.0
    """Initial estimate ``Q_1`` (Figure 2.3 uses 5 with ``epsilon = 0``)."""
    decay: float = 0.0
    """``epsilon_t = epsilon / t**decay`` (0: constant)."""

    def __post_init__(self) -> None:
        check_number("epsilon", self.epsilon, low=0.0, high=1.0)
        if self.step_size is not None:
            check_number("step_size", self.step_size, low=0.0, high=1.0, low_open=True)
        check_number("initial", self.initial, finite=True)
        check_number("decay", self.decay, low=0.0)

    def init(self, runs: int, k: int) -> Estimates:
        """Fresh state for ``runs`` runs of ``k`` arms."""
        return Estimates(Q=np.full((runs, k), float(self.initial)), N=np.zeros((runs, k)))

    def select(self, state: Estimates, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        Q = state.Q
        runs, k = Q.shape
        eps = self.epsilon / t**self.decay if self.decay else self.epsilon
        greedy = argmax_random(Q, rng)
        explore = rng.random(runs) < eps
        return np.where(explore, rng.integers(0, k, runs), greedy)

    def update(self, state: Estimates, arms: IntArray, rewards: FloatArray, t: int) -> Estimates:
        """Learn from the chosen arms' rewards."""
        _sample_average(state.Q, state.N, arms, rewards, self.step_size)
        return state


@dataclass(frozen=True)
class UCB1:
    """Upper confidence bound: ``argmax Q + c sqrt(ln t / N)``, untried arms first.

    ``c = sqrt(2)`` with rewards in [0, 1] is Auer et al.'s UCB1; Sutton and Barto's Figure 2.4 uses
    ``c = 2`` on the testbed.

    References:
        Auer, Cesa-Bianchi and Fischer, "Finite-time analysis of the multiarmed bandit problem",
        Machine Learning 47 (2002); Sutton and Barto (2018), Section 2.7.
    """

    c: float = 2.0
    """Exploration weight (>= 0)."""

    def __post_init__(self) -> None:
        check_number("UCB c", self.c, low=0.0, high=math.inf, high_open=True)

    def init(self, runs: int, k: int) -> Estimates:
        """Fresh state."""
        return Estimates(Q=np.zeros((runs, k)), N=np.zeros((runs, k)))

    def select(self, state: Estimates, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        N = state.N
        with np.errstate(divide="ignore", invalid="ignore"):
            score = np.where(N > 0, state.Q + self.c * np.sqrt(math.log(t) / N), np.inf)
        return argmax_random(score, rng)

    def update(self, state: Estimates, arms: IntArray, rewards: FloatArray, t: int) -> Estimates:
        """Sample averages."""
        _sample_average(state.Q, state.N, arms, rewards, None)
        return state


def bernoulli_kl(p: FloatArray, q: FloatArray) -> FloatArray:
    """``KL(Bernoulli(p) || Bernoulli(q))``, elementwise, with ``0 log 0 = 0``."""
    eps = 1e-15
    p = np.clip(p, eps, 1 - eps)
    q = np.clip(q, eps, 1 - eps)
    return np.asarray(p * np.log(p / q) + (1 - p) * np.log((1 - p) / (1 - q)))


@dataclass(frozen=True)
class KLUCB:
    """KL-UCB for Bernoulli rewards: the largest ``q`` with ``N KL(p_hat, q) <= ln t + c ln ln t``.

    Solved by Newton's method from Pinsker's bound in a compiled kernel (``bandits/_kernels.py``),
    checked against bisection in the tests.

    References:
        Garivier and Cappe, "The KL-UCB algorithm for bounded stochastic bandits and beyond",
        COLT 2011.
    """

    c: float = 0.0
    """Weight of the ``ln ln t`` term (0 works best in practice; 3 for the paper's proof)."""
    pull_seconds: ClassVar[tuple[float, float]] = (2.5e-5, 4.5e-7)
    """Seconds of one pull, a fixed part and a part per arm (a root per arm), for cost estimates."""

    def __post_init__(self) -> None:
        check_number("KL-UCB c", self.c, low=0.0, high=math.inf, high_open=True)

    def init(self, runs: int, k: int) -> Estimates:
        """Fresh state."""
        return Estimates(Q=np.zeros((runs, k)), N=np.zeros((runs, k)))

    def select(self, state: Estimates, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        from bellkit.bandits._kernels import klucb_indices

        N, p = state.N, state.Q
        budget = math.log(t) + (self.c * math.log(math.log(t)) if t > 2 else 0.0)
        score = np.empty_like(p)
        klucb_indices(p, N, budget, score)
        return argmax_random(score, rng)

    def update(self, state: Estimates, arms: IntArray, rewards: FloatArray, t: int) -> Estimates:
        """Sample averages."""
        _sample_average(state.Q, state.N, arms, rewards, None)
        return state


@dataclass(frozen=True)
class ThompsonSampling:
    """Sample each arm's mean from its posterior and pull the best sample.

    ``prior="beta"``: Beta(1, 1) prior on Bernoulli means. ``prior="gaussian"``: Gaussian rewards
    of known ``sd`` with a ``N(prior_mean, prior_sd^2)`` prior on each mean.

    References:
        Thompson, Biometrika 25 (1933); Agrawal and Goyal, "Analysis of Thompson sampling for the
        multi-armed bandit problem", COLT 2012.
    """

    prior: Literal["beta", "gaussian"] = "beta"
    """Posterior family."""
    prior_mean: float = 0.0
    """Gaussian prior mean."""
    prior_sd: float = 1.0
    """Gaussian prior standard deviation."""
    sd: float = 1.0
    """Known reward standard deviation (Gaussian)."""

    def __post_init__(self) -> None:
        if self.prior not in ("beta", "gaussian"):
            raise ValueError(f"prior must be 'beta' or 'gaussian', got {self.prior!r}")

    def init(self, runs: int, k: int) -> Posterior:
        """Fresh state: reward sums (successes) and counts."""
        return Posterior(S=np.zeros((runs, k)), N=np.zeros((runs, k)), Q=np.zeros((runs, k)))

    def select(self, state: Posterior, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        S, N = state.S, state.N
        if self.prior == "beta":
            draw = rng.beta(1.0 + S, 1.0 + N - S)
        else:
            precision = 1.0 / self.prior_sd**2 + N / self.sd**2
            mean = (self.prior_mean / self.prior_sd**2 + S / self.sd**2) / precision
            draw = mean + rng.standard_normal(S.shape) / np.sqrt(precision)
        return argmax_random(draw, rng)

    def update(self, state: Posterior, arms: IntArray, rewards: FloatArray, t: int) -> Posterior:
        """Posterior update.

        Raises:
            ValueError: For the Beta prior and a reward outside [0, 1] (its posterior is then not a Beta).
        """
        if self.prior == "beta" and rewards.size and (rewards.min() < 0 or rewards.max() > 1):
            raise ValueError(
                "Thompson sampling with the Beta prior needs rewards in [0, 1]; use ts:gaussian for "
                "Gaussian rewards (the testbed), or a Bernoulli problem"
            )
        rows = np.arange(arms.size)
        state.S[rows, arms] += rewards
        _sample_average(state.Q, state.N, arms, rewards, None)
        return state


@dataclass(frozen=True)
class EXP3:
    """Exponential weights for adversarial bandits; rewards must lie in [0, 1].

    ``P(a) = (1 - gamma) w_a / sum w + gamma / k``; the pulled arm's weight grows by
    ``exp(gamma r_hat / k)`` with the importance-weighted ``r_hat = r / P(a)``.

    References:
        Auer, Cesa-Bianchi, Freund and Schapire, "The nonstochastic multiarmed bandit problem",
        SIAM J. Computing 32 (2002).
    """

    gamma: float = 0.1
    """Exploration mix in (0, 1]."""

    def __post_init__(self) -> None:
        check_number("EXP3 gamma", self.gamma, low=0.0, high=1.0, low_open=True)

    def init(self, runs: int, k: int) -> Weights:
        """Fresh state: log-weights."""
        return Weights(logw=np.zeros((runs, k)))

    def probabilities(self, state: Weights) -> FloatArray:
        """``P(a) = (1 - gamma) w_a / sum w + gamma / k`` per run."""
        logw = state.logw
        w = np.exp(logw - logw.max(axis=1, keepdims=True))
        P: FloatArray = (1 - self.gamma) * w / w.sum(axis=1, keepdims=True) + self.gamma / logw.shape[1]
        return P

    def select(self, state: Weights, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        return sample_rows(self.probabilities(state), rng)

    def update(self, state: Weights, arms: IntArray, rewards: FloatArray, t: int) -> Weights:
        """Exponential-weights update with the importance-weighted reward."""
        if rewards.size and (rewards.min() < 0 or rewards.max() > 1):
            raise ValueError("EXP3 needs rewards in [0, 1]; use a Bernoulli problem or rescale")
        rows = np.arange(arms.size)
        P = self.probabilities(state)  # the probabilities the arms were drawn with
        state.logw[rows, arms] += self.gamma * rewards / P[rows, arms] / state.logw.shape[1]
        return state


@dataclass(frozen=True)
class GradientBandit:
    """Softmax over preferences ``H``, moved by stochastic gradient ascent on the expected reward.

    ``H_a += alpha (R - baseline) (1{a = A} - pi(a))`` with the baseline the running average reward
    (or 0 without it).

    References:
        Sutton and Barto (2018), Section 2.8 and Figure 2.5.
    """

    alpha: float = 0.1
    """Step size (> 0)."""
    baseline: bool = True
    """Subtract the average reward so far."""

    def __post_init__(self) -> None:
        check_number("gradient alpha", self.alpha, low=0.0, low_open=True, finite=True)

    def init(self, runs: int, k: int) -> Preferences:
        """Fresh state."""
        return Preferences(H=np.zeros((runs, k)), mean=np.zeros(runs))

    @staticmethod
    def probabilities(state: Preferences) -> FloatArray:
        """``pi = softmax(H)`` per run."""
        H = state.H
        e = np.exp(H - H.max(axis=1, keepdims=True))
        P: FloatArray = e / e.sum(axis=1, keepdims=True)
        return P

    def select(self, state: Preferences, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        return sample_rows(self.probabilities(state), rng)

    def update(self, state: Preferences, arms: IntArray, rewards: FloatArray, t: int) -> Preferences:
        """Preference update."""
        P = self.probabilities(state)  # the policy the arms were drawn from
        if self.baseline:
            state.mean[:] += (rewards - state.mean) / t
            base: FloatArray | float = state.mean
        else:
            base = 0.0
        onehot = np.zeros_like(state.H)
        onehot[np.arange(arms.size), arms] = 1.0
        state.H[:] += self.alpha * (rewards - base)[:, None] * (onehot - P)
        return state


@dataclass(frozen=True)
class DiscountedUCB:
    """UCB on discounted counts and sums, for non-stationary problems.

    References:
        Garivier and Moulines, "On upper-confidence bound policies for switching bandit problems",
        ALT 2011.
    """

    discount: float = 0.99
    """Per-step discount of past observations, in (0, 1]."""
    c: float = 2.0
    """Exploration weight."""

    def __post_init__(self) -> None:
        check_number("discount", self.discount, low=0.0, high=1.0, low_open=True)
        check_number("UCB c", self.c, low=0.0, high=math.inf, high_open=True)

    def init(self, runs: int, k: int) -> Discounted:
        """Fresh state."""
        return Discounted(S=np.zeros((runs, k)), N=np.zeros((runs, k)))

    def select(self, state: Discounted, t: int, rng: np.random.Generator) -> IntArray:
        """One arm per run."""
        N, S = state.N, state.S
        total = N.sum(axis=1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            score = np.where(N > 1e-12, S / N + self.c * np.sqrt(np.log(np.maximum(total, 1.0)) / N), np.inf)
        return argmax_random(score, rng)

    def update(self, state: Discounted, arms: IntArray, rewards: FloatArray, t: int) -> Discounted:
        """Discount everything, then add the new observation."""
        state.N[:] *= self.discount
        state.S[:] *= self.discount
        rows = np.arange(arms.size)
        state.N[rows, arms] += 1.0
        state.S[rows, arms] += rewards
        return state


POLICIES = Registry(
    "bandit policy",
    (
        Form("eps", (Param("epsilon", default=0.1),), EpsilonGreedy, note="0 <= E <= 1"),
        Form("greedy", (), lambda: EpsilonGreedy(0.0)),
        Form(
            "optimistic",
            (Param("q1", default=5.0),),
            lambda q1: EpsilonGreedy(0.0, step_size=0.1, initial=q1),
            note="Q1 = initial estimate, step 0.1",
        ),
        Form("ucb", (Param("c", default=2.0),), UCB1, note="C >= 0"),
        Form("klucb", (Param("c", default=0.0),), KLUCB, note="C >= 0"),
        Form("ts", (Param("prior", "str", default="beta", choices=("beta", "gaussian")),), ThompsonSampling),
        Form("exp3", (Param("gamma", default=0.1),), EXP3, note="0 < G <= 1"),
        Form("grad", (Param("alpha", default=0.1),), GradientBandit, note="A > 0"),
        Form("grad-nobase", (Param("alpha", default=0.1),), lambda a: GradientBandit(a, baseline=False)),
        Form("ducb", (Param("discount", default=0.99),), DiscountedUCB, note="0 < D <= 1"),
    ),
)
"""The bandit policies' text forms, shared by ``bellkit bandit``, sweep files and :func:`parse_policy`."""


def parse_policy(text: str) -> Any:
    """A policy from its text form (see :data:`POLICIES`).

    ``eps:0.1``, ``greedy``, ``optimistic:5`` (Q1 = 5, epsilon 0, step 0.1), ``ucb:2``, ``klucb``,
    ``ts`` / ``ts:gaussian``, ``exp3:0.1``, ``grad:0.1`` / ``grad-nobase:0.1``, ``ducb:0.99``.

    Raises:
        ValueError: Naming the spec and the allowed form (unknown names, extra arguments, bad values).
    """
    return POLICIES.parse(text)
