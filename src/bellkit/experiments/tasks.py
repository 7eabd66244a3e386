"""Built-in run functions for sweeps over bellkit's own algorithms (what ``bellkit sweep`` runs).

Each task is a frozen dataclass, so worker processes receive it by value, and is called as
``task(config, seed) -> metrics``. The tabular and DQN tasks also have ``run_seeds(config, seeds)``,
which runs all seeds of a configuration in one vectorised call (compiled tabular learners; the
compiled DQN on envs with a JAX version); seed ``s`` gives the same numbers either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from bellkit.planning.registry import PLANNERS
from bellkit.specs import Param, check_options

TABULAR = ("q_learning", "sarsa", "expected_sarsa", "double_q")


def _pop(config: dict[str, Any], key: str, default: Any) -> Any:
    return config.pop(key, default)


_GAMMA = Param("gamma", "float", default=None, low=0.0, high=1.0)
_STEPS = Param("steps", "int", default=None, low=1)


@dataclass(frozen=True)
class PlanningTask:
    """Solve a model with a planner; metrics: iterations, seconds, mean of V, error bound.

    Attributes:
        method: ``vi``, ``gs``, ``pi``, ``mpi`` or ``lp``.
        env: A built-in model, ``random:SxAxK`` (the seed draws the model) or a Gymnasium toy-text id.
    """

    method: str
    env: str
    name: str = "planning"
    metrics: tuple[str, ...] = ("iterations", "seconds", "value_mean", "error_bound")

    def __post_init__(self) -> None:
        """Check the method name."""
        if self.method not in PLANNERS:
            raise ValueError(f"unknown planning method {self.method!r}; known: {', '.join(PLANNERS)}")

    def validate(self, config: dict[str, Any]) -> dict[str, Any]:
        """The checked options of ``config`` (``gamma``, ``tol``); raises ``ValueError`` naming a bad one."""
        return check_options(
            config,
            {"gamma": _GAMMA, "tol": Param("tol", "float", default=1e-6, low=0.0, low_open=True)},
            "planning",
        )

    def __call__(self, config: dict[str, Any], seed: int) -> dict[str, Any]:
        """Solve once."""
        import time

        from bellkit.mdp.registry import resolve
        from bellkit.planning.registry import plan

        opts = self.validate(config)
        gamma, tol = opts["gamma"], opts["tol"]
        mdp = resolve(self.env, gamma=gamma, seed=seed).mdp
        t0 = time.perf_counter()
        sol = plan(mdp, self.method, tol=tol)
        seconds = time.perf_counter() - t0
        bound = sol.error_bound if sol.error_bound is not None else 0.0
        return {
            "iterations": sol.iterations,
            "seconds": seconds,
            "value_mean": float(np.mean(sol.V)),
            "error_bound": bound,
        }


@dataclass(frozen=True)
class TabularTask:
    """A tabular learner on a model (compiled path) or a Gymnasium env.

    Metrics: ``final_return`` (mean return of the last 10% of episodes), and when the model is known
    ``greedy_value`` (exact value of the final greedy policy, averaged over the initial distribution)
    and ``q_error`` (``||Q - Q*||_inf``); curves: ``greedy_value`` and ``q_error`` at the checkpoints.

    Attributes:
        algorithm: ``q_learning``, ``sarsa``, ``expected_sarsa`` or ``double_q``.
        env: A built-in model, a Gymnasium toy-text id, or ``random:SxAxK``.
    """

    algorithm: str
    env: str
    name: str = "tabular"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    metrics: tuple[str, ...] = ("final_return", "episodes", "greedy_value", "q_error")

    def __post_init__(self) -> None:
        """Check the algorithm name."""
        if self.algorithm not in TABULAR:
            raise ValueError(f"unknown tabular algorithm {self.algorithm!r}; known: {', '.join(TABULAR)}")

    def validate(self, config: dict[str, Any]) -> dict[str, Any]:
        """The checked options (``steps``, ``alpha``, ``epsilon``, ``gamma``, ``q_init``)."""
        from bellkit.tabular.parsing import ALPHA, EXPLORATION

        opts = check_options(
            config,
            {
                "steps": Param("steps", "int", default=100_000, low=1),
                "alpha": ALPHA,
                "epsilon": EXPLORATION,
                "gamma": _GAMMA,
                "q_init": Param("q_init", "float", default=0.0),
            },
            "tabular",
        )
        opts.setdefault("alpha", ALPHA.parse("0.1"))
        opts.setdefault("epsilon", EXPLORATION.parse("0.1"))
        return opts

    def __call__(self, config: dict[str, Any], seed: int) -> dict[str, Any]:
        """One seed."""
        return self.run_seeds(config, [seed])[0]

    def run_seeds(self, config: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
        """All seeds in one (compiled, parallel) call."""
        from bellkit.mdp.registry import resolve
        from bellkit.tabular import TabularConfig, learn

        opts = self.validate(config)
        steps, alpha, epsilon, gamma, q_init = (
            opts[k] for k in ("steps", "alpha", "epsilon", "gamma", "q_init")
        )
        named = resolve(self.env, gamma=gamma, seed=0, **self.env_kwargs)
        tc = TabularConfig(
            algorithm=cast(Any, self.algorithm),
            steps=steps,
            alpha=alpha,
            epsilon=epsilon,
            gamma=named.mdp.gamma,
            q_init=q_init,
            max_episode_steps=named.max_episode_steps,
        )
        res = learn(named.mdp, tc, seeds=seeds)
        out = []
        for i in range(len(seeds)):
            rets = np.asarray(res.episode_returns[i], dtype=np.float64)
            tail = rets[-max(1, len(rets) // 10) :] if rets.size else np.array([np.nan])
            row: dict[str, Any] = {"final_return": float(tail.mean()), "episodes": float(rets.size)}
            curves: dict[str, Any] = {}
            if res.greedy_value is not None:  # from the initial distribution, at the checkpoints
                row["greedy_value"] = float(res.greedy_value[i][-1])
                curves["greedy_value"] = res.greedy_value[i]
            if res.q_error is not None:
                row["q_error"] = float(res.q_error[i][-1])
                curves["q_error"] = res.q_error[i]
            row["curves"] = curves
            out.append(row)
        return out


@dataclass(frozen=True)
class BanditTask:
    """A bandit policy on a problem, ``runs`` runs per seed (vectorised inside ``simulate``).

    Metrics: ``mean_reward`` (over all pulls), ``final_optimal`` (fraction of optimal pulls in the
    last 10% of steps), ``regret`` (total pseudo-regret); curve: ``optimal`` (fraction per step).

    Attributes:
        problem: ``testbed``, ``bernoulli:0.5,0.6`` or ``gaussian:0,1,2``.
        policy: The default policy spec (``eps:0.1``, ``ucb:2``, ...); a ``policy`` config key overrides it.
    """

    problem: str
    policy: str = "eps:0.1"
    name: str = "bandit"
    metrics: tuple[str, ...] = ("mean_reward", "final_optimal", "regret")

    def __post_init__(self) -> None:
        """Check the problem and the default policy."""
        from bellkit import bandits as b

        self._problem()
        b.parse_policy(self.policy)

    def validate(self, config: dict[str, Any]) -> dict[str, Any]:
        """The checked options (``policy``, ``runs``, ``steps``)."""
        from bellkit import bandits as b

        opts = check_options(
            config,
            {
                "policy": b.POLICIES,
                "runs": Param("runs", "int", default=200, low=1),
                "steps": Param("steps", "int", default=1_000, low=1),
            },
            "bandit",
        )
        opts.setdefault("policy", b.parse_policy(self.policy))
        return opts

    def __call__(self, config: dict[str, Any], seed: int) -> dict[str, Any]:
        """One simulation."""
        from bellkit import bandits as b

        opts = self.validate(config)
        policy, runs, steps = opts["policy"], opts["runs"], opts["steps"]
        res = b.simulate(self._problem(), policy, runs=runs, steps=steps, seed=seed)
        optimal = res.optimal.mean(axis=0)
        return {
            "mean_reward": float(res.rewards.mean()),
            "final_optimal": float(optimal[-max(1, steps // 10) :].mean()),
            "regret": float(res.regret.sum(axis=1).mean()),
            "curves": {"optimal": optimal},
        }

    def _problem(self) -> Any:
        from bellkit import bandits as b

        head, _, rest = self.problem.partition(":")
        if head == "testbed":
            return b.Testbed()
        if head in ("bernoulli", "gaussian") and rest:
            try:
                means = np.array([float(x) for x in rest.split(",")])
            except ValueError:
                raise ValueError(f"cannot read the arm means of {self.problem!r}; use numbers") from None
            return b.BernoulliBandit(means) if head == "bernoulli" else b.GaussianBandit(means)
        raise ValueError(
            f"unknown bandit problem {self.problem!r}; use testbed, bernoulli:P1,P2,... or gaussian:M1,..."
        )


@dataclass(frozen=True)
class DQNTask:
    """DQN on a Gymnasium env; config keys are ``DQNConfig`` fields plus ``steps``.

    Metrics: ``eval_return`` (greedy, 10 episodes), ``train_return`` (last 10 training episodes);
    curve: ``return`` (learning curve at 20 points). ``run_seeds`` trains all seeds in one compiled
    call when the env has a JAX version (CartPole-v1). The sweep's 63-bit seed ``s`` is used as
    ``s mod 2**31`` (JAX keys are made from 32-bit seeds), the same on both paths.
    """

    env: str
    name: str = "dqn"
    metrics: tuple[str, ...] = ("eval_return", "train_return")

    def validate(self, config: dict[str, Any]) -> tuple[Any, int]:
        """The ``DQNConfig`` and step budget of ``config``; raises ``ValueError`` naming a bad field."""
        return self._config(config)

    def _config(self, config: dict[str, Any]) -> tuple[Any, int]:
        from bellkit.deep import DQNConfig

        cfg = dict(config)
        steps = check_options({"steps": _pop(cfg, "steps", 50_000)}, {"steps": _STEPS}, "dqn")["steps"]
        if "hidden_sizes" in cfg:
            try:
                cfg["hidden_sizes"] = tuple(int(x) for x in cfg["hidden_sizes"])
            except (TypeError, ValueError):
                raise ValueError(f"dqn option hidden_sizes={cfg['hidden_sizes']!r}: a list of ints") from None
        try:
            return DQNConfig.from_dict(cfg), steps
        except TypeError as exc:
            raise ValueError(f"invalid dqn options {cfg}: {exc}") from None

    def __call__(self, config: dict[str, Any], seed: int) -> dict[str, Any]:
        """One seed on the Gymnasium env."""
        from bellkit.deep import DQN

        dqn_config, steps = self._config(config)
        agent = DQN(self.env, dqn_config, seed=int(seed % 2**31)).learn(steps)
        rets = np.asarray(agent.episode_returns, dtype=np.float64)
        ends = np.asarray(agent.episode_ends)
        points = np.linspace(steps / 20, steps, 20)
        curve = [float(rets[ends <= p][-10:].mean()) if (ends <= p).any() else float("nan") for p in points]
        return {
            "eval_return": float(agent.evaluate(episodes=10).mean()),
            "train_return": float(rets[-10:].mean()) if rets.size else float("nan"),
            "curves": {"return": curve},
        }

    @property
    def vectorized(self) -> bool:
        """Whether ``run_seeds`` compiles (the env has a JAX version)."""
        from bellkit.deep.envs import JAX_ENVS

        return self.env in JAX_ENVS

    def run_seeds(self, config: dict[str, Any], seeds: list[int]) -> list[dict[str, Any]]:
        """All seeds in one compiled call (or one after another when the env has no JAX version)."""
        if not self.vectorized:
            return [self(config, s) for s in seeds]
        from bellkit.deep import train_many

        dqn_config, steps = self._config(config)
        res = train_many(dqn_config, self.env, [int(s % 2**31) for s in seeds], steps, eval_episodes=10)
        _, curves = res.learning_curve(points=20)
        out = []
        for i in range(len(seeds)):
            rets = res.episode_return[i]
            out.append(
                {
                    "eval_return": float(res.eval_returns[i].mean()),
                    "train_return": float(rets[-10:].mean()) if rets.size else float("nan"),
                    "curves": {"return": curves[i]},
                }
            )
        return out


def make_task(algorithm: str, env: str, **options: Any) -> Any:
    """The task for an algorithm name: a planner, a tabular learner, ``bandit`` or ``dqn``."""
    if algorithm in PLANNERS:
        return PlanningTask(algorithm, env)
    if algorithm in TABULAR:
        return TabularTask(algorithm, env, env_kwargs=dict(options.get("env_kwargs", {})))
    if algorithm == "bandit":
        return BanditTask(env, str(options.get("policy", "eps:0.1")))
    if algorithm == "dqn":
        return DQNTask(env)
    known = [*PLANNERS, *TABULAR, "bandit", "dqn"]
    raise ValueError(f"unknown algorithm {algorithm!r}; known: {', '.join(known)}")
