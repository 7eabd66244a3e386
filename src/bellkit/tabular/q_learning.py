"""Q-learning (the lecture's Algorithm 2) and its family: SARSA, Expected SARSA, Double Q-learning.

Algorithm 2 (Q-Learning)::

    Initialize Q(s, a) = 0 for all s, a
    Initialize s
    for t = 1, 2, ...
        a = select_action(s, Q)                      # epsilon-greedy
        r, s' = execute(a)
        Q(s, a) = (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a'))
        s = s'

All four algorithms share the loop below and differ only in their target
(:mod:`bellkit.tabular.updates`). Given a Gymnasium env, the loop drives ``env.step`` in Python
with the agent's own work kept to a few list operations. Given a :class:`~bellkit.mdp.FiniteMDP`
(or an env made by ``mdp.to_env()``), a compiled kernel samples transitions from ``T`` itself and
runs many seeds at once (:mod:`bellkit.tabular.fast`).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.mdp.model import FiniteMDP
from bellkit.tabular.exploration import EpsilonGreedy, Exploration, argmax_random, as_exploration
from bellkit.tabular.schedules import Constant, Schedule
from bellkit.tabular.step_sizes import StepSize, as_step_size
from bellkit.tabular.updates import (
    double_q_target,
    expected_sarsa_target,
    q_learning_target,
    sarsa_target,
    td_update,
)

__all__ = [
    "ALGORITHMS",
    "TabularConfig",
    "TabularResult",
    "double_q_learning",
    "expected_sarsa",
    "learn",
    "q_learning",
    "sarsa",
]

Algorithm = Literal["q_learning", "sarsa", "expected_sarsa", "double_q"]
ALGORITHMS: tuple[str, ...] = ("q_learning", "sarsa", "expected_sarsa", "double_q")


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


@dataclass(frozen=True, eq=False)
class TabularResult:
    """What a tabular learner produced, for one or many seeds (leading axis ``n_seeds``).

    Attributes:
        config: The configuration used.
        Q_seeds: Learned action values ``(n_seeds, S, A)``.
        episode_returns: Per seed, the undiscounted return of each finished episode.
        episode_lengths: Per seed, the length of each finished episode.
        checkpoints: Steps at which Q was snapshotted ``(n_checkpoints,)``.
        snapshots: Q at each checkpoint ``(n_seeds, n_checkpoints, S, A)``.
        q_error: ``||Q_t - Q*||_inf`` at the checkpoints ``(n_seeds, n_checkpoints)`` when the env's
            model is known, else ``None``.
        greedy_value: Exact value of the greedy policy from the initial distribution at the
            checkpoints ``(n_seeds, n_checkpoints)``, when the model is known.
        optimal_value: The optimal value from the initial distribution, when the model is known.
        seeds: The integer seed of each run (spawned from the entry seed).
        backend: ``"python"`` (Gymnasium env.step loop) or ``"numba"`` (compiled, sampling from T).
        seconds: Wall time of the learning loop (compilation excluded).
    """

    config: TabularConfig
    Q_seeds: FloatArray
    episode_returns: tuple[FloatArray, ...]
    episode_lengths: tuple[IntArray, ...]
    checkpoints: IntArray
    snapshots: FloatArray = field(repr=False)
    q_error: FloatArray | None
    greedy_value: FloatArray | None
    optimal_value: float | None
    seeds: tuple[int, ...]
    backend: str
    seconds: float

    @property
    def n_seeds(self) -> int:
        """Number of independent runs."""
        return int(self.Q_seeds.shape[0])

    @property
    def Q(self) -> FloatArray:
        """``(S, A)`` for one seed, ``(n_seeds, S, A)`` for many."""
        return self.Q_seeds[0] if self.n_seeds == 1 else self.Q_seeds

    @property
    def policy(self) -> IntArray:
        """Greedy policy ``(S,)`` (or ``(n_seeds, S)``), ties to the lowest action index."""
        pol: IntArray = np.argmax(self.Q_seeds, axis=-1).astype(np.int64)
        return pol[0] if self.n_seeds == 1 else pol

    @property
    def returns(self) -> FloatArray | tuple[FloatArray, ...]:
        """Episode returns: an array for one seed, a tuple of arrays for many."""
        return self.episode_returns[0] if self.n_seeds == 1 else self.episode_returns

    @property
    def steps_per_second(self) -> float:
        """Environment steps per second over all seeds."""
        return self.config.steps * self.n_seeds / self.seconds if self.seconds > 0 else float("inf")


# ---------------------------------------------------------------------- public entry points
def learn(
    env_or_mdp: Any,
    config: TabularConfig,
    seed: Seed = None,
    n_seeds: int = 1,
    backend: Literal["auto", "python", "numba"] = "auto",
    evaluate: bool = True,
    run_seeds: Sequence[int] | None = None,
) -> TabularResult:
    """Run a tabular learner on a Gymnasium env with Discrete spaces or on a FiniteMDP.

    Args:
        env_or_mdp: A :class:`~bellkit.mdp.FiniteMDP`, an env from ``mdp.to_env()``, any Gymnasium
            env with ``Discrete`` observation and action spaces, or a registered id.
        config: The learner's configuration.
        seed: Entry seed; run ``i`` uses ``SeedSequence(seed).spawn(n_seeds)[i]``.
        n_seeds: Independent runs.
        backend: ``"numba"`` samples from the model in a compiled loop (needs a FiniteMDP or an
            env that wraps one), ``"python"`` drives ``env.step``; ``"auto"`` picks numba when a
            model is available.
        evaluate: When the model is known, compute ``q_error`` and ``greedy_value`` curves.
        run_seeds: Explicit integer seeds, one per run (instead of ``seed`` and ``n_seeds``); run
            ``i`` then gives the same numbers whatever other seeds run beside it (sweeps use this).

    Returns:
        A :class:`TabularResult`.

    Raises:
        ValueError: For a bad configuration, an env without Discrete spaces, or a missing gamma.
    """
    if not isinstance(n_seeds, (int, np.integer)) or n_seeds < 1:
        raise ValueError(f"n_seeds must be a positive integer, got {n_seeds!r}")
    if backend not in ("auto", "python", "numba"):
        raise ValueError(f"backend must be 'auto', 'python' or 'numba', got {backend!r}")
    env, mdp = _resolve(env_or_mdp)
    gamma = config.gamma if config.gamma is not None else (mdp.gamma if mdp is not None else None)
    if gamma is None:
        raise ValueError("gamma is required for a Gymnasium env (pass gamma=..., or give a FiniteMDP)")
    use_numba = backend == "numba" or (backend == "auto" and mdp is not None)
    if use_numba and mdp is None:
        raise ValueError("backend='numba' needs a FiniteMDP (or an env made by FiniteMDP.to_env())")
    if run_seeds is not None:
        seeds = [int(x) for x in run_seeds]
        if not seeds or min(seeds) < 0:
            raise ValueError(f"run_seeds must be a non-empty list of non-negative ints, got {run_seeds!r}")
    else:
        seeds = _spawn(seed, n_seeds)
    checkpoints = np.unique(np.linspace(0, config.steps, config.n_checkpoints + 1).round().astype(np.int64))[
        1:
    ]
    if use_numba:
        from bellkit.tabular.fast import learn_compiled

        assert mdp is not None
        raw = learn_compiled(mdp.replace(gamma=gamma), config, seeds, checkpoints)
        backend_used = "numba"
    else:
        raw = _learn_python(env, config, gamma, seeds, checkpoints, None if mdp is None else mdp.allowed)
        backend_used = "python"
    Q_seeds, snapshots, rets, lens, seconds = raw
    q_error = greedy_value = optimal = None
    if evaluate and mdp is not None:
        q_error, greedy_value, optimal = _evaluate(mdp.replace(gamma=gamma), snapshots)
    return TabularResult(
        config=config,
        Q_seeds=Q_seeds,
        episode_returns=tuple(rets),
        episode_lengths=tuple(lens),
        checkpoints=checkpoints,
        snapshots=snapshots,
        q_error=q_error,
        greedy_value=greedy_value,
        optimal_value=optimal,
        seeds=tuple(seeds),
        backend=backend_used,
        seconds=seconds,
    )


def q_learning(
    env_or_mdp: Any,
    steps: int = 100_000,
    alpha: float | StepSize = 0.1,
    epsilon: float | Schedule | Exploration = 0.1,
    seed: Seed = None,
    **kwargs: Any,
) -> TabularResult:
    """Q-learning, the lecture's Algorithm 2: ``Q(s,a) <- (1-alpha) Q(s,a) + alpha (r + gamma max Q(s',.))``.

    Args:
        env_or_mdp: A FiniteMDP, or a Gymnasium env with Discrete spaces.
        steps: Environment steps (per seed).
        alpha: Step size (a number, ``ConstantStep`` or ``CountStep``).
        epsilon: Epsilon-greedy rate (number or schedule) or another exploration strategy.
        seed: Seed; same seed, same Q bit for bit.
        **kwargs: ``gamma``, ``q_init``, ``max_episode_steps``, ``n_checkpoints`` (see
            :class:`TabularConfig`), and ``n_seeds``, ``backend``, ``evaluate`` (see :func:`learn`).

    Returns:
        A :class:`TabularResult` with ``.Q``, ``.policy``, ``.returns`` and learning curves.

    References:
        Watkins and Dayan, "Q-learning", Machine Learning 8 (1992).
    """
    return _run("q_learning", env_or_mdp, steps, alpha, epsilon, seed, kwargs)


def sarsa(
    env_or_mdp: Any,
    steps: int = 100_000,
    alpha: float | StepSize = 0.1,
    epsilon: float | Schedule | Exploration = 0.1,
    seed: Seed = None,
    **kwargs: Any,
) -> TabularResult:
    """SARSA: on-policy TD control with target ``r + gamma Q(s', a')``; arguments as :func:`q_learning`.

    References:
        Rummery and Niranjan, "On-line Q-learning using connectionist systems" (1994); Sutton and
        Barto (2018), Section 6.4.
    """
    return _run("sarsa", env_or_mdp, steps, alpha, epsilon, seed, kwargs)


def expected_sarsa(
    env_or_mdp: Any,
    steps: int = 100_000,
    alpha: float | StepSize = 0.1,
    epsilon: float | Schedule | Exploration = 0.1,
    seed: Seed = None,
    **kwargs: Any,
) -> TabularResult:
    """Expected SARSA: target ``r + gamma sum_a' pi(a'|s') Q(s', a')``; arguments as :func:`q_learning`.

    References:
        van Seijen, van Hasselt, Whiteson and Wiering, "A theoretical and empirical analysis of
        Expected Sarsa", ADPRL 2009; Sutton and Barto (2018), Section 6.6.
    """
    return _run("expected_sarsa", env_or_mdp, steps, alpha, epsilon, seed, kwargs)


def double_q_learning(
    env_or_mdp: Any,
    steps: int = 100_000,
    alpha: float | StepSize = 0.1,
    epsilon: float | Schedule | Exploration = 0.1,
    seed: Seed = None,
    **kwargs: Any,
) -> TabularResult:
    """Double Q-learning: two tables, each updated with the other's value of its own argmax.

    Acts epsilon-greedily in ``Q_A + Q_B``; ``.Q`` is ``(Q_A + Q_B) / 2``. Arguments as
    :func:`q_learning`.

    References:
        van Hasselt, "Double Q-learning", NeurIPS 2010.
    """
    return _run("double_q", env_or_mdp, steps, alpha, epsilon, seed, kwargs)


def _run(
    algorithm: str, env_or_mdp: Any, steps: int, alpha: Any, epsilon: Any, seed: Seed, kwargs: dict[str, Any]
) -> TabularResult:
    run_keys = {"n_seeds", "backend", "evaluate"}
    run_kwargs = {k: kwargs.pop(k) for k in list(kwargs) if k in run_keys}
    config = TabularConfig(algorithm=algorithm, steps=steps, alpha=alpha, epsilon=epsilon, **kwargs)  # type: ignore[arg-type]
    return learn(env_or_mdp, config, seed=seed, **run_kwargs)


# ---------------------------------------------------------------------- the generic loop
def _learn_python(
    env: Any,
    config: TabularConfig,
    gamma: float,
    seeds: Sequence[int],
    checkpoints: IntArray,
    allowed: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray, list[FloatArray], list[IntArray], float]:
    S, A = int(env.observation_space.n), int(env.action_space.n)
    Qs, snaps, rets, lens = [], [], [], []
    seconds = 0.0
    for seed in seeds:
        start = time.perf_counter()
        Q, snap, ep_ret, ep_len = _run_one(env, config, gamma, seed, checkpoints, S, A, allowed)
        seconds += time.perf_counter() - start
        Qs.append(Q)
        snaps.append(snap)
        rets.append(np.asarray(ep_ret, dtype=np.float64))
        lens.append(np.asarray(ep_len, dtype=np.int64))
    return np.stack(Qs), np.stack(snaps), rets, lens, seconds


def _run_one(
    env: Any,
    config: TabularConfig,
    gamma: float,
    seed: int,
    checkpoints: IntArray,
    S: int,
    A: int,
    allowed: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray, list[float], list[int]]:
    """One run of the shared loop; Q is a list of lists so that each step costs a few list reads."""
    algorithm, steps, max_len = config.algorithm, config.steps, config.max_episode_steps
    explore, step_size = config.exploration, config.step_size
    rng = random.Random(seed)
    # Disallowed actions (a model's `allowed` mask) carry Q = -inf: never greedy, never a target.
    start = [
        [config.q_init if allowed is None or allowed[s, a] else -math.inf for a in range(A)] for s in range(S)
    ]
    acts = None if allowed is None else [np.flatnonzero(row).tolist() for row in allowed]
    Q = [row[:] for row in start]
    Q2 = [row[:] for row in start] if algorithm == "double_q" else None
    N = [[0] * A for _ in range(S)]
    # Fast path for the common case: epsilon-greedy with a constant epsilon and a constant alpha.
    eps_const = (
        explore.epsilon.value_
        if isinstance(explore, EpsilonGreedy) and isinstance(explore.epsilon, Constant)
        else None
    )
    alpha_const = step_size.alpha if step_size.kind == 0 else None  # type: ignore[union-attr]

    uniform = rng.random

    def act(s: int, t: int) -> int:
        q = Q[s] if Q2 is None else [x + y for x, y in zip(Q[s], Q2[s], strict=True)]
        if eps_const is not None:
            if uniform() < eps_const:
                if acts is None:
                    return int(uniform() * A)
                return acts[s][int(uniform() * len(acts[s]))]
            return argmax_random(q, rng)
        return explore.select(q, t, rng, N[s])

    snapshots = np.zeros((len(checkpoints), S, A))
    ck_steps = [int(c) for c in checkpoints] + [-1]
    ck, next_ck = 0, ck_steps[0]
    returns: list[float] = []
    lengths: list[int] = []
    is_q, is_sarsa, is_expected = (
        algorithm == "q_learning",
        algorithm == "sarsa",
        algorithm == "expected_sarsa",
    )
    limit = max_len if max_len is not None else steps + 1
    s, _ = env.reset(seed=int(rng.random() * 2**31))
    s = int(s)
    a = act(s, 0)
    ep_return, ep_len = 0.0, 0
    for t in range(steps):
        s_next, r, terminated, truncated, _ = env.step(a)
        s_next = int(s_next)
        ep_len += 1
        if ep_len >= limit:
            truncated = True
        counts = N[s]
        counts[a] += 1
        alpha = alpha_const if alpha_const is not None else step_size.value(counts[a])
        q_next = Q[s_next]
        if is_q:
            target = q_learning_target(r, q_next, gamma, terminated)
        elif is_sarsa:
            # SARSA picks a' before the update (Sutton and Barto, Section 6.4); the others act after it.
            a_next = act(s_next, t + 1)
            target = sarsa_target(r, q_next, a_next, gamma, terminated)
        elif is_expected:
            probs = explore.probabilities(q_next, t + 1, N[s_next])
            target = expected_sarsa_target(r, q_next, probs, gamma, terminated)
        else:
            assert Q2 is not None
            if uniform() < 0.5:
                target = double_q_target(r, q_next, Q2[s_next], gamma, terminated)
                Q[s][a] = td_update(Q[s][a], target, alpha)
            else:
                target = double_q_target(r, Q2[s_next], q_next, gamma, terminated)
                Q2[s][a] = td_update(Q2[s][a], target, alpha)
        if Q2 is None:
            row = Q[s]
            row[a] = td_update(row[a], target, alpha)
        ep_return += r
        if t + 1 == next_ck:
            snapshots[ck] = _table(Q, Q2)
            ck += 1
            next_ck = ck_steps[ck]
        if terminated or truncated:
            returns.append(ep_return)
            lengths.append(ep_len)
            ep_return, ep_len = 0.0, 0
            s, _ = env.reset()
            s = int(s)
            a = act(s, t + 1)
        else:
            s = s_next
            a = a_next if is_sarsa else act(s, t + 1)
    return _table(Q, Q2), snapshots, returns, lengths


def _table(Q: list[list[float]], Q2: list[list[float]] | None) -> FloatArray:
    arr = np.array(Q, dtype=np.float64)
    return arr if Q2 is None else (arr + np.array(Q2, dtype=np.float64)) / 2


# ---------------------------------------------------------------------- helpers
def _resolve(env_or_mdp: Any) -> tuple[Any, FiniteMDP | None]:
    """``(env, model)``: the model is known for a FiniteMDP or an env made by ``to_env``."""
    import gymnasium as gym

    from bellkit.gym_make import make_env
    from bellkit.mdp.env import FiniteMDPEnv

    if isinstance(env_or_mdp, FiniteMDP):
        return env_or_mdp.to_env(), env_or_mdp
    if isinstance(env_or_mdp, str):
        env_or_mdp = make_env(env_or_mdp)
    if not isinstance(env_or_mdp, gym.Env):
        raise TypeError(f"expected a FiniteMDP or a gymnasium.Env, got {type(env_or_mdp).__name__}")
    if not isinstance(env_or_mdp.observation_space, gym.spaces.Discrete) or not isinstance(
        env_or_mdp.action_space, gym.spaces.Discrete
    ):
        raise ValueError(
            f"tabular learners need Discrete observation and action spaces, got "
            f"{env_or_mdp.observation_space} and {env_or_mdp.action_space}"
        )
    base = env_or_mdp.unwrapped
    return env_or_mdp, (base.mdp if isinstance(base, FiniteMDPEnv) else None)


def _spawn(seed: Seed, n: int) -> list[int]:
    """Integer seeds for ``n`` runs from ``SeedSequence(seed).spawn(n)``."""
    if isinstance(seed, np.random.Generator):
        root = np.random.SeedSequence(int(seed.integers(0, 2**63)))
    elif isinstance(seed, np.random.SeedSequence):
        root = seed
    elif seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        root = np.random.SeedSequence(seed)
    else:
        raise TypeError(f"seed must be a non-negative int, a Generator, a SeedSequence or None, got {seed!r}")
    return [int(child.generate_state(1, np.uint64)[0]) for child in root.spawn(n)]


def _evaluate(mdp: FiniteMDP, snapshots: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    from bellkit.planning import evaluate_policy, policy_iteration

    opt = policy_iteration(mdp)
    Q_star = np.where(np.isfinite(opt.Q), opt.Q, 0.0)
    mask = np.isfinite(opt.Q) & ~mdp.terminal[:, None]  # terminal rows are never learned
    n_seeds, n_ck = snapshots.shape[:2]
    q_error = np.zeros((n_seeds, n_ck))
    value = np.zeros((n_seeds, n_ck))
    cache: dict[bytes, float] = {}
    for i in range(n_seeds):
        for j in range(n_ck):
            Qt = snapshots[i, j]
            q_error[i, j] = float(np.abs(np.where(mask, Qt, 0.0) - Q_star).max())
            pol = _greedy_allowed(mdp, Qt)
            key = pol.tobytes()
            if key not in cache:
                cache[key] = greedy_start_value(mdp, pol, evaluate_policy)
            value[i, j] = cache[key]
    return q_error, value, float(mdp.initial @ opt.V)


def greedy_start_value(mdp: FiniteMDP, policy: IntArray, evaluate: Any = None) -> float:
    """The exact value of ``policy`` from the start distribution, over the states it reaches only.

    States the policy never visits from the start cannot change that value, so they are treated as
    terminal: at gamma = 1 a never-reached state that loops forever does not make the value
    undefined. ``nan`` when a reached state never terminates (at gamma = 1).
    """
    from bellkit.mdp.graph import reachable_under_policy

    if evaluate is None:
        from bellkit.planning import evaluate_policy as evaluate
    reached = reachable_under_policy(mdp, policy)
    model = mdp if reached.all() else mdp.replace(terminal=mdp.terminal | ~reached)
    try:
        return float(model.initial @ evaluate(model, policy))
    except ValueError:  # gamma = 1 and a reached state never terminates
        return float("nan")


def _greedy_allowed(mdp: FiniteMDP, Q: FloatArray) -> IntArray:
    if mdp.allowed is not None:
        Q = np.where(mdp.allowed, Q, -np.inf)
    return np.asarray(np.argmax(Q, axis=1), dtype=np.int64)
