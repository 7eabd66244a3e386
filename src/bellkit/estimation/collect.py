"""Roll out a policy in any discrete Gymnasium env and record the transitions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.choice import epsilon_greedy_probabilities
from bellkit.estimation.transitions import Transitions
from bellkit.seeding import make_rng
from bellkit.specs import check_count, check_number

__all__ = ["EpsilonGreedyPolicy", "behavior_probabilities", "collect"]


@dataclass(frozen=True, eq=False)
class EpsilonGreedyPolicy:
    """Act greedily in a Q-table with probability ``1 - epsilon`` (ties at random), else at random."""

    Q: FloatArray
    """Action values ``(S, A)``."""
    epsilon: float = 0.1
    """Exploration rate in [0, 1]."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "epsilon", check_number("epsilon", self.epsilon, low=0.0, high=1.0))
        q = np.asarray(self.Q, dtype=np.float64)
        if q.ndim != 2:
            raise ValueError(f"Q must have shape (S, A), got {q.shape}")
        object.__setattr__(self, "Q", q)

    def probabilities(self) -> FloatArray:
        """``mu(a | s)`` for every state and action ``(S, A)``: ``epsilon / A`` plus the greedy share."""
        return epsilon_greedy_probabilities(self.Q.max(axis=1, keepdims=True) == self.Q, self.epsilon)

    def __call__(self, s: int, rng: np.random.Generator) -> int:
        """The action in state ``s``."""
        row = self.Q[s]
        if rng.random() < self.epsilon:
            return int(rng.integers(row.size))
        best = np.flatnonzero(row == row.max())
        return int(best[0] if best.size == 1 else rng.choice(best))


def collect(
    env: Any,
    policy: Any = "random",
    steps: int = 10_000,
    seed: Seed = None,
    progress: bool = False,
) -> Transitions:
    """Run ``policy`` in ``env`` for ``steps`` steps, resetting at episode ends, and record everything.

    Args:
        env: A Gymnasium env with Discrete spaces, a registered id, or a FiniteMDP (its ``to_env()``).
        policy: ``"random"``; an int array ``(S,)`` of actions; a stochastic ``(S, A)`` array; an
            :class:`EpsilonGreedyPolicy`; or a callable ``policy(s, rng) -> a``.
        steps: Number of transitions to record.
        seed: Seed for the env's resets and the policy's draws.
        progress: Show a progress bar (rich) while collecting.

    Returns:
        :class:`Transitions` with episode ids, and the behaviour's probability of each action
        (``propensity``) for every policy but a callable.

    Raises:
        ValueError: If the env's spaces are not Discrete or the policy does not fit them.
    """
    import gymnasium as gym

    from bellkit.gym_make import make_env
    from bellkit.mdp.model import FiniteMDP

    if isinstance(env, FiniteMDP):
        env = env.to_env()
    elif isinstance(env, str):
        env = make_env(env)
    if not isinstance(env.observation_space, gym.spaces.Discrete) or not isinstance(
        env.action_space, gym.spaces.Discrete
    ):
        raise ValueError("collect needs Discrete observation and action spaces")
    steps = check_count("steps", steps)
    S, A = int(env.observation_space.n), int(env.action_space.n)
    rng = make_rng(seed)
    act = _as_callable(policy, S, A)
    probs = behavior_probabilities(policy, S, A)
    cols = {k: np.zeros(steps, dtype=np.int64) for k in ("s", "a", "s_next", "episode")}
    r = np.zeros(steps)
    terminated = np.zeros(steps, dtype=bool)
    truncated = np.zeros(steps, dtype=bool)
    s, _ = env.reset(seed=int(rng.integers(2**31)))
    episode = 0
    bar = _Progress(steps) if progress else None
    for t in range(steps):
        a = act(int(s), rng)
        s_next, reward, term, trunc, _ = env.step(a)
        cols["s"][t], cols["a"][t], cols["s_next"][t], cols["episode"][t] = s, a, s_next, episode
        r[t], terminated[t], truncated[t] = reward, term, trunc
        if term or trunc:
            s, _ = env.reset()
            episode += 1
        else:
            s = s_next
        if bar is not None and (t + 1) % 10_000 == 0:
            bar.advance(10_000)
    if bar is not None:
        bar.close()
    propensity = None if probs is None else probs[cols["s"], cols["a"]]
    return Transitions(
        cols["s"], cols["a"], r, cols["s_next"], terminated, truncated, cols["episode"], propensity
    )


def behavior_probabilities(policy: Any, S: int, A: int) -> FloatArray | None:
    """``mu(a | s)`` ``(S, A)`` of a policy :func:`collect` takes; ``None`` for a callable.

    Raises:
        ValueError: For a policy that does not fit ``S`` and ``A`` (as :func:`collect`).
    """
    _as_callable(policy, S, A)  # the one validation
    if isinstance(policy, str):
        return np.full((S, A), 1.0 / A)
    if isinstance(policy, EpsilonGreedyPolicy):
        return policy.probabilities()
    if callable(policy):
        return None
    arr = np.asarray(policy)
    if arr.shape == (S,):
        return np.asarray(np.eye(A)[arr])
    return np.asarray(arr, dtype=np.float64)


def _as_callable(policy: Any, S: int, A: int) -> Callable[[int, np.random.Generator], int]:
    if isinstance(policy, str):
        if policy != "random":
            raise ValueError(f"unknown policy {policy!r}; use 'random', an array, or a callable")
        return lambda s, rng: int(rng.integers(A))
    if isinstance(policy, EpsilonGreedyPolicy):
        if policy.Q.shape != (S, A):
            raise ValueError(f"the policy's Q has shape {policy.Q.shape}, the env needs ({S}, {A})")
        return policy
    if callable(policy):
        return lambda s, rng: int(policy(s, rng))
    arr = np.asarray(policy)
    if arr.shape == (S,) and np.issubdtype(arr.dtype, np.integer):
        bad = np.flatnonzero((arr < 0) | (arr >= A))
        if bad.size:
            raise ValueError(f"policy[{int(bad[0])}] = {arr[bad[0]]} is not an action in 0..{A - 1}")
        return lambda s, rng: int(arr[s])
    if arr.shape == (S, A):
        probs = np.asarray(arr, dtype=np.float64)
        if probs.min() < 0 or np.abs(probs.sum(axis=1) - 1).max() > 1e-8:
            raise ValueError("a stochastic policy's rows must be probabilities summing to 1")
        cdf = np.cumsum(probs, axis=1)
        return lambda s, rng: min(int(np.searchsorted(cdf[s], rng.random(), side="right")), A - 1)
    raise ValueError(
        f"policy must be 'random', an int array ({S},), a ({S}, {A}) array or a callable; "
        f"got shape {arr.shape}"
    )


class _Progress:
    def __init__(self, total: int) -> None:
        from bellkit._progress import progress_bar

        self._p = progress_bar(transient=True)
        self._p.start()
        self._task = self._p.add_task("collecting", total=total)

    def advance(self, n: int) -> None:
        self._p.advance(self._task, n)

    def close(self) -> None:
        self._p.stop()
