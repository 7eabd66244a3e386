"""Q-learning (the lecture's Algorithm 2) and its family: SARSA, Expected SARSA, Double Q-learning.

Algorithm 2 (Q-Learning)::

    Initialize Q(s, a) = 0 for all s, a
    Initialize s
    for t = 1, 2, ...
        a = select_action(s, Q)                      # epsilon-greedy
        r, s' = execute(a)
        Q(s, a) = (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a'))
        s = s'

All four algorithms share one step, :func:`bellkit.tabular.step.act` and
:func:`bellkit.tabular.step.update`, and differ only in their target. Two drivers call it: the
Python loop below drives ``env.step`` of a Gymnasium env (or samples a FiniteMDP itself), and the
compiled driver (:func:`bellkit.tabular.step.run_many`) samples ``T`` for many seeds at once. Both
draw from the same per-seed stream, so on a :class:`~bellkit.mdp.FiniteMDP` ``backend="python"``
and ``backend="numba"`` give the same numbers bit for bit.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.choice import greedy, masked
from bellkit.mdp.model import FiniteMDP
from bellkit.seeding import seed_list
from bellkit.tabular.config import ALGORITHMS, TabularConfig
from bellkit.tabular.exploration import Exploration
from bellkit.tabular.result import TabularResult
from bellkit.tabular.schedules import Schedule
from bellkit.tabular.step_sizes import StepSize

if TYPE_CHECKING:
    from bellkit.tabular.step import Learner, Model, Run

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


# ---------------------------------------------------------------------- public entry points
def learn(
    env_or_mdp: Any,
    config: TabularConfig,
    seed: Seed = None,
    seeds: int | Sequence[Seed] = 1,
    backend: Literal["auto", "python", "numba"] = "auto",
    evaluate: bool = True,
    *,
    n_seeds: int | None = None,
    run_seeds: Sequence[int] | None = None,
) -> TabularResult:
    """Run a tabular learner on a Gymnasium env with Discrete spaces or on a FiniteMDP.

    Args:
        env_or_mdp: A :class:`~bellkit.mdp.FiniteMDP`, an env from ``mdp.to_env()``, any Gymnasium
            env with ``Discrete`` observation and action spaces, or a registered id.
        config: The learner's configuration.
        seed: Entry seed; run ``i`` of ``seeds = n`` uses ``SeedSequence(seed).spawn(n)[i]``.
        seeds: How many independent runs (their seeds spawned from ``seed``), or the seeds
            themselves (:func:`bellkit.seeding.seed_list`); run ``i`` of a list gives the same
            numbers whatever other seeds run beside it (sweeps use this).
        backend: ``"numba"`` samples from the model in a compiled loop (needs a FiniteMDP or an
            env that wraps one), ``"python"`` drives ``env.step``; ``"auto"`` picks numba when a
            model is available.
        evaluate: When the model is known, compute ``q_error`` and ``greedy_value`` curves.
        n_seeds: The old name of a count of ``seeds`` (until 0.3.0, with a ``DeprecationWarning``).
        run_seeds: The old name of a list of ``seeds`` (until 0.3.0, with a ``DeprecationWarning``).

    Returns:
        A :class:`TabularResult`.

    Raises:
        ValueError: For a bad configuration, an env without Discrete spaces, or a missing gamma.
    """
    seeds = _renamed_seeds(seeds, n_seeds, run_seeds)
    run_list = seed_list(seeds, seed)
    if backend not in ("auto", "python", "numba"):
        raise ValueError(f"backend must be 'auto', 'python' or 'numba', got {backend!r}")
    env, mdp = _resolve(env_or_mdp)
    gamma = config.gamma if config.gamma is not None else (mdp.gamma if mdp is not None else None)
    if gamma is None:
        raise ValueError("gamma is required for a Gymnasium env (pass gamma=..., or give a FiniteMDP)")
    use_numba = backend == "numba" or (backend == "auto" and mdp is not None)
    if use_numba and mdp is None:
        raise ValueError("backend='numba' needs a FiniteMDP (or an env made by FiniteMDP.to_env())")
    checkpoints = np.unique(np.linspace(0, config.steps, config.n_checkpoints + 1).round().astype(np.int64))[
        1:
    ]
    if use_numba:
        from bellkit.tabular.fast import learn_compiled

        assert mdp is not None
        raw = learn_compiled(mdp.replace(gamma=gamma), config, run_list, checkpoints)
        backend_used = "numba"
    else:
        # A FiniteMDP given as such is sampled by the driver itself, as the compiled one does.
        model = env_or_mdp.replace(gamma=gamma) if isinstance(env_or_mdp, FiniteMDP) else None
        raw = _learn_python(
            env, model, config, gamma, run_list, checkpoints, None if mdp is None else mdp.allowed
        )
        backend_used = "python"
    Q_seeds, snapshots, visits, rets, lens, seconds = raw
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
        visits=visits,
        q_error=q_error,
        greedy_value=greedy_value,
        optimal_value=optimal,
        seeds=tuple(run_list),
        backend=backend_used,
        seconds=seconds,
    )


def _renamed_seeds(seeds: Any, n_seeds: int | None, run_seeds: Sequence[int] | None) -> Any:
    """``seeds``, or what the old names ``n_seeds`` / ``run_seeds`` gave (with a warning), not both."""
    import warnings

    old = {"n_seeds": n_seeds, "run_seeds": run_seeds}
    given = [name for name, value in old.items() if value is not None]
    if not given:
        return seeds
    if len(given) > 1 or not (isinstance(seeds, int) and seeds == 1):
        raise ValueError(f"give seeds= alone ({', '.join(given)} is its old name)")
    warnings.warn(
        f"learn({given[0]}=...) is now learn(seeds=...): a count or a list of seeds; "
        "the old name goes in bellkit 0.3.0",
        DeprecationWarning,
        stacklevel=3,
    )
    return old[given[0]]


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
            :class:`TabularConfig`), and ``seeds``, ``backend``, ``evaluate`` (see :func:`learn`).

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
    run_keys = {"seeds", "n_seeds", "run_seeds", "backend", "evaluate"}
    run_kwargs = {k: kwargs.pop(k) for k in list(kwargs) if k in run_keys}
    config = TabularConfig(algorithm=algorithm, steps=steps, alpha=alpha, epsilon=epsilon, **kwargs)  # type: ignore[arg-type]
    return learn(env_or_mdp, config, seed=seed, **run_kwargs)


# ---------------------------------------------------------------------- the Python driver
def _learn_python(
    env: Any,
    mdp: FiniteMDP | None,
    config: TabularConfig,
    gamma: float,
    seeds: Sequence[int],
    checkpoints: IntArray,
    allowed: np.ndarray | None = None,
) -> tuple[FloatArray, FloatArray, IntArray, list[FloatArray], list[IntArray], float]:
    """Every seed in turn; with ``mdp`` given, transitions are sampled from it instead of ``env.step``."""
    from bellkit.tabular.step import stream

    S, A = int(env.observation_space.n), int(env.action_space.n)
    learner, run = config.learner(gamma), config.run(checkpoints)
    Qs, snaps, counts, rets, lens = [], [], [], [], []
    seconds = 0.0
    for seed in seeds:
        numbers = stream(seed)
        source = env if mdp is None else _Sampler(mdp, numbers)
        start = time.perf_counter()
        Q, snap, visits, ep_ret, ep_len = _run_python(
            source, learner, run, numbers, S, A, allowed, mdp is None
        )
        seconds += time.perf_counter() - start
        Qs.append(Q)
        snaps.append(snap)
        counts.append(visits)
        rets.append(np.asarray(ep_ret, dtype=np.float64))
        lens.append(np.asarray(ep_len, dtype=np.int64))
    return np.stack(Qs), np.stack(snaps), np.stack(counts), rets, lens, seconds


def _run_python(
    env: Any,
    learner: Learner,
    run: Run,
    numbers: Iterator[float],
    S: int,
    A: int,
    allowed: np.ndarray | None,
    seed_env: bool,
) -> tuple[FloatArray, FloatArray, IntArray, list[float], list[int]]:
    """One run: the loop of the compiled :func:`~bellkit.tabular.step.run_seed`, on ``env.step``.

    Q is a list of lists so that each step costs a few list reads. ``seed_env``: the first
    ``env.reset`` gets a seed drawn from the stream (a Gymnasium env has its own generator).
    """
    from bellkit.tabular.step import DOUBLE_Q, SARSA, act, update

    # Disallowed actions (a model's `allowed` mask) carry Q = -inf: never greedy, never a target.
    start = [
        [run.q_init if allowed is None or allowed[s, a] else -math.inf for a in range(A)] for s in range(S)
    ]
    Q = [row[:] for row in start]
    Q2 = [row[:] for row in start] if learner.algorithm == DOUBLE_Q else None
    N = [[0] * A for _ in range(S)]
    buf, tmp, probs = [0.0] * A, [0.0] * A, [0.0] * A
    snapshots = np.zeros((len(run.checkpoints), S, A))
    visits = np.zeros((len(run.checkpoints), S, A), dtype=np.int64)
    ck_steps = [int(c) for c in run.checkpoints] + [-1]
    ck, next_ck = 0, ck_steps[0]
    returns: list[float] = []
    lengths: list[int] = []
    is_sarsa = learner.algorithm == SARSA
    limit = run.max_len if run.max_len > 0 else run.steps + 1
    s, _ = env.reset(seed=int(next(numbers) * 2**31)) if seed_env else env.reset()
    s = int(s)
    a = act(Q, Q2, N, s, 0, learner, numbers, buf, tmp)
    ep_return, ep_len = 0.0, 0
    for t in range(run.steps):
        s_next, r, terminated, truncated, _ = env.step(a)
        s_next = int(s_next)
        ep_len += 1
        if ep_len >= limit:
            truncated = True
        a_next = update(Q, Q2, N, s, a, r, s_next, terminated, t, learner, numbers, buf, tmp, probs)
        ep_return += r
        if t + 1 == next_ck:
            snapshots[ck] = _table(Q, Q2)
            visits[ck] = N
            ck += 1
            next_ck = ck_steps[ck]
        if terminated or truncated:
            returns.append(ep_return)
            lengths.append(ep_len)
            ep_return, ep_len = 0.0, 0
            s, _ = env.reset()
            s = int(s)
            a = act(Q, Q2, N, s, t + 1, learner, numbers, buf, tmp)
        else:
            s = s_next
            a = a_next if is_sarsa else act(Q, Q2, N, s, t + 1, learner, numbers, buf, tmp)
    return _table(Q, Q2), snapshots, visits, returns, lengths


class _Sampler:
    """``reset`` and ``step`` of a FiniteMDP, drawing from the run's stream as the compiled driver does."""

    def __init__(self, mdp: FiniteMDP, numbers: Iterator[float]) -> None:
        from bellkit.tabular.fast import compiled_model
        from bellkit.tabular.step import sample_index

        self.sample = sample_index
        model: Model = compiled_model(mdp)
        self.indptr, self.indices, self.cum = (
            model.indptr.tolist(),
            model.indices.tolist(),
            model.cum.tolist(),
        )
        self.reward, self.terminal = model.reward.tolist(), model.terminal.tolist()
        self.init_cdf, self.A, self.numbers, self.s = model.init_cdf.tolist(), mdp.n_actions, numbers, 0

    def reset(self, seed: int | None = None) -> tuple[int, dict[str, Any]]:
        self.s = int(self.sample(self.init_cdf, 0, len(self.init_cdf), self.numbers))
        return self.s, {}

    def step(self, a: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        row = self.s * self.A + a
        k = self.sample(self.cum, self.indptr[row], self.indptr[row + 1], self.numbers)
        s2, r = self.indices[k], self.reward[k]
        self.s = s2
        return s2, r, self.terminal[s2], False, {}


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
    return greedy(masked(Q, mdp.allowed))
