"""``bellkit learn``: tabular Q-learning and its family on a model or a Gymnasium env, many seeds."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from bellkit.cli.output import atomic_output, check_output, emit_json, parse_kwargs, print_table, status
from bellkit.specs import check_number
from bellkit.tabular.parsing import parse_alpha, parse_exploration

ALGOS = {
    "q_learning": "Q-learning",
    "sarsa": "SARSA",
    "expected_sarsa": "Expected SARSA",
    "double_q": "Double Q",
}


def add_parser(sub: Any) -> None:
    """Register ``learn`` on the subcommand parser."""
    p = sub.add_parser(
        "learn",
        help="tabular Q-learning, SARSA, Expected SARSA, Double Q on a model or Gymnasium env",
        description="Learn a Q-table. ALGO: q_learning, sarsa, expected_sarsa, double_q. ENV: a "
        "built-in model (robot-line, gridworld-5x5, ...), random:SxAxK, a .npz model, or a Gymnasium "
        "id with Discrete spaces (FrozenLake-v1, Taxi-v4, CliffWalking-v1).",
    )
    p.add_argument("algo", metavar="ALGO", help=", ".join(ALGOS))
    p.add_argument("env", metavar="ENV")
    p.add_argument("--steps", type=int, default=100_000, help="environment steps per seed (default 100000)")
    p.add_argument("--alpha", default="0.1", help="step size: a number, or count:OMEGA for 1/N^omega")
    p.add_argument(
        "--gamma", type=float, default=None, help="discount (default: the model's; 0.99 for Gymnasium)"
    )
    p.add_argument(
        "--epsilon",
        default="0.1",
        metavar="SCHEDULE",
        help="0.1, linear:1:0.05:50000, exp:1:0.01:0.9999, softmax:TEMP, or ucb:C",
    )
    p.add_argument("--q-init", type=float, default=0.0, help="initial Q values (optimism)")
    p.add_argument("--max-episode-steps", type=int, default=None, help="time limit (default: the env's own)")
    p.add_argument("--seeds", type=int, default=8, help="independent runs (default 8)")
    p.add_argument("--seed", type=int, default=0, help="entry seed (default 0)")
    p.add_argument(
        "--backend",
        choices=["auto", "python", "numba"],
        default="auto",
        help="numba: compiled, samples from the model; python: drives env.step",
    )
    p.add_argument("--gym-kwargs", default="", metavar="K=V,...", help="gymnasium.make options")
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.add_argument("--plot", metavar="FILE", default=None, help="learning curve (mean and 95%% interval)")
    p.add_argument("--save", metavar="FILE.npz", default=None, help="save the Q-tables (.npz, no pickle)")
    p.set_defaults(run=run)


UNBOUNDED = (-math.inf, math.inf)
PROBABILITY = (0.0, 1.0)


def interval(x: np.ndarray, support: tuple[float, float] = UNBOUNDED) -> tuple[float, float, float]:
    """Mean and a 95% Student-t interval across seeds, cut to ``support`` (non-finite values left out)."""
    from bellkit.stats import mean_bounds

    mean, low, high = mean_bounds(np.ravel(x), support=support)
    return float(mean), float(low), float(high)


def _reward_range(mdp: Any) -> tuple[float, float]:
    """The smallest and largest finite expected reward (0 for a model with none)."""
    R = np.asarray(mdp.R)[np.isfinite(mdp.R)]
    return (float(R.min()), float(R.max())) if R.size else (0.0, 0.0)


def _value_support(mdp: Any, values: np.ndarray, optimal: float) -> tuple[float, float]:
    """The range a policy's value can take: up to the optimal value, down to what the rewards allow."""
    r_min = _reward_range(mdp)[0]
    if r_min >= 0.0:
        low = 0.0
    else:
        low = r_min / (1.0 - mdp.gamma) if mdp.gamma < 1.0 else -math.inf
    return low, max(optimal, float(np.nanmax(values, initial=optimal)))


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit learn``."""
    import gymnasium as gym

    from bellkit.gym_make import make_env
    from bellkit.mdp.registry import resolve
    from bellkit.tabular import TabularConfig, learn
    from bellkit.tabular.config import algorithm_name

    algo = algorithm_name(args.algo)
    check_output(args.save, "--save")
    check_output(args.plot, "--plot")
    gym_kwargs = parse_kwargs(args.gym_kwargs)
    if args.backend == "python" and args.env in gym.registry:
        target: Any = make_env(args.env, **gym_kwargs)
        name, limit, mdp, goal_reward = args.env, None, None, False
        gamma = 0.99 if args.gamma is None else args.gamma
    else:
        named = resolve(args.env, gamma=args.gamma, seed=args.seed, **gym_kwargs)
        target, name, limit, mdp, gamma = (
            named.mdp,
            named.name,
            named.max_episode_steps,
            named.mdp,
            named.mdp.gamma,
        )
        goal_reward = named.record is not None and named.record.goal_reward
    config = TabularConfig(
        algorithm=algo,
        steps=args.steps,
        alpha=parse_alpha(args.alpha),
        epsilon=parse_exploration(args.epsilon),
        gamma=gamma,
        q_init=args.q_init,
        max_episode_steps=limit if args.max_episode_steps is None else args.max_episode_steps,
    )
    check_number("--seeds", args.seeds, low=1, integer=True)
    from bellkit.tabular.fast import kernels_loaded

    message = f"{ALGOS[algo]} on {name}: {args.seeds} seeds x {args.steps:,} steps"
    if mdp is not None and args.backend != "python" and not kernels_loaded():
        message += " (compiling kernels, once per machine)"
    with status(args.progress, message):
        res = learn(target, config, seed=args.seed, seeds=args.seeds, backend=args.backend)
    summary = _summary(res, mdp)
    if mdp is not None and goal_reward:
        # Reward 1 only on reaching the goal: the undiscounted value is the success probability.
        summary["greedy success probability (exact)"] = list(interval(_success(mdp, res.policy), PROBABILITY))
    if args.save:
        with atomic_output(args.save) as tmp:
            _save(tmp, res, name)
    if args.plot:
        with atomic_output(args.plot) as tmp:
            _plot(res, tmp, f"{ALGOS[algo]} on {name} ({args.seeds} seeds)")
    if args.format == "json":
        emit_json(
            {
                "algorithm": algo,
                "env": name,
                "steps": args.steps,
                "seeds": args.seeds,
                "backend": res.backend,
                "seconds": res.seconds,
                "summary": summary,
                "checkpoints": res.checkpoints.tolist(),
                "greedy_value": None if res.greedy_value is None else res.greedy_value.tolist(),
                "q_error": None if res.q_error is None else res.q_error.tolist(),
            }
        )
    else:
        _print(summary, res, name, ALGOS[algo])
    return 0


def _summary(res: Any, mdp: Any) -> dict[str, list[float]]:
    final = []
    success = []
    for r in res.episode_returns:
        tail = r[-max(1, len(r) // 10) :] if len(r) else np.array([np.nan])
        final.append(float(np.mean(tail)))
        success.append(float(np.mean(tail > 0)) if len(r) else math.nan)
    binary = all(np.isin(np.unique(r), [0.0, 1.0]).all() for r in res.episode_returns if len(r))
    if binary:  # a return of 0 or 1: its mean is a probability
        returns = PROBABILITY
    elif mdp is not None:  # rewards of one sign: so are the returns
        r_min, r_max = _reward_range(mdp)
        returns = (0.0 if r_min >= 0 else -math.inf, 0.0 if r_max <= 0 else math.inf)
    else:
        returns = UNBOUNDED
    out = {"return while learning (last 10% of episodes)": list(interval(np.array(final), returns))}
    if binary:
        out["success rate while learning (last 10%)"] = list(interval(np.array(success), PROBABILITY))
    if res.greedy_value is not None:
        values = res.greedy_value[:, -1]
        support = _value_support(mdp, values, res.optimal_value) if mdp is not None else UNBOUNDED
        out["greedy policy value (exact)"] = list(interval(values, support))
        out["optimal value"] = [res.optimal_value, res.optimal_value, res.optimal_value]
        out["||Q - Q*||_inf"] = list(interval(res.q_error[:, -1], (0.0, math.inf)))
    return out


def _success(mdp: Any, policies: np.ndarray) -> np.ndarray:
    from bellkit.planning import evaluate_policy

    undiscounted = mdp.replace(gamma=1.0)
    pols = policies.reshape(-1, mdp.n_states)
    return np.array([float(undiscounted.initial @ evaluate_policy(undiscounted, p)) for p in pols])


def _print(summary: dict[str, list[float]], res: Any, name: str, algo: str) -> None:
    print_table(
        f"{algo} on {name}: {res.n_seeds} seeds x {res.config.steps:,} steps "
        f"({res.backend}, {res.steps_per_second / 1e6:.2f} M steps/s)",
        ("metric", "mean", "95% interval"),
        (
            (key, f"{m:.4g}", "-" if math.isnan(lo) or lo == hi else f"[{lo:.4g}, {hi:.4g}]")
            for key, (m, lo, hi) in summary.items()
        ),
        left=("metric",),
    )


def _plot(res: Any, path: str | Path, title: str) -> None:
    from bellkit.plot import plot_learning_curve

    if res.greedy_value is not None:
        plot_learning_curve(
            res.checkpoints,
            res.greedy_value,
            path,
            title,
            "exact value of the greedy policy",
            reference=res.optimal_value,
        )
        return
    # No model: average return of the episodes finished in each checkpoint window.
    curves = np.full((res.n_seeds, res.checkpoints.size), np.nan)
    for i, (r, lengths) in enumerate(zip(res.episode_returns, res.episode_lengths, strict=True)):
        ends = np.cumsum(lengths)
        bins = np.searchsorted(res.checkpoints, ends, side="left")
        for j in range(res.checkpoints.size):
            sel = r[bins == j]
            if sel.size:
                curves[i, j] = sel.mean()
    plot_learning_curve(res.checkpoints, curves, path, title, "episode return")


def _save(path: str | Path, res: Any, name: str) -> None:
    from bellkit.tabular.io import save_q_table

    save_q_table(path, res, name)
