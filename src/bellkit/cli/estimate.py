"""``bellkit collect``, ``bellkit estimate`` and ``bellkit explore``: learning the model from data."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from bellkit.cli.output import (
    atomic_output,
    check_output,
    console,
    emit_json,
    parse_kwargs,
    print_table,
    show_progress,
    status,
)
from bellkit.specs import check_number

DEFAULT_AGENTS = "ce:0.1,rmax:20,q-learning:0.1"
"""What ``bellkit explore`` runs without ``--agents``: the lecture's comparison of exploring to learn."""


def add_parsers(sub: Any) -> None:
    """Register ``collect``, ``estimate`` and ``explore``."""
    p = sub.add_parser(
        "collect",
        help="roll out a policy in a discrete env and save the transitions",
        description="Record transitions (s, a, r, s_next, terminated, truncated, episode) from ENV: a "
        "Gymnasium id with Discrete spaces, a built-in model, random:SxAxK or a .npz model.",
    )
    p.add_argument("env", metavar="ENV")
    p.add_argument("--steps", type=int, default=10_000, help="transitions to record (default 10000)")
    p.add_argument(
        "--policy",
        default="random",
        metavar="random|FILE",
        help="'random', a Q-table from 'bellkit learn --save', or a solution from 'bellkit solve --out'",
    )
    p.add_argument("--epsilon", type=float, default=0.0, help="with a FILE policy: act at random this often")
    p.add_argument("--out", default=None, metavar="DATA.(npz|parquet)", help="write a transitions file")
    p.add_argument(
        "--to",
        default=None,
        metavar="minari:ID",
        help="write a local Minari dataset instead (the offline extra), with the env spec and each "
        "action's behaviour probability in the infos",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gym-kwargs", default="", metavar="K=V,...")
    p.set_defaults(run=run_collect)

    p = sub.add_parser(
        "estimate",
        help="estimate T and R from transitions (Laplace correction) and optionally plan on them",
        description="Estimate a model from DATA (.npz or .parquet) with T_hat = (#(s,a,s') + L) / "
        "(#(s,a) + L |S|) and R_hat the mean reward, and print what the data covers.",
    )
    p.add_argument("data", metavar="DATA")
    p.add_argument("--states", type=int, required=True, help="|S|")
    p.add_argument("--actions", type=int, required=True, help="|A|")
    p.add_argument("--laplace", type=float, default=1.0, help="pseudo-count L (default 1, the lecture's)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount of the estimated model")
    p.add_argument("--solve", action="store_true", help="plan on the estimate: V*, pi*")
    p.add_argument("--true", metavar="MDP", default=None, help="compare with this model (name or .npz)")
    p.add_argument("--save", metavar="MODEL.npz", default=None, help="save the estimated model")
    p.add_argument("--seed", type=int, default=0, help="seed for a random: --true model")
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.set_defaults(run=run_estimate)

    p = sub.add_parser(
        "explore",
        help="exploration in MDPs: exact regret of certainty equivalence, R-MAX, MBIE, UCRL2, PSRL, ...",
        description="Run each exploration agent SEEDS times on each ENV and report its total reward "
        "(95%% interval), the fraction of the exact ceiling it reached, its exact regret and, for a "
        "continuing run, the median number of steps before the policy it acts on is optimal.",
    )
    p.add_argument("envs", metavar="ENV", nargs="+")
    p.add_argument(
        "--steps", type=int, default=None, help="budget per run (default: 5000 robot-line, 50000 others)"
    )
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--agents",
        default=DEFAULT_AGENTS,
        metavar="SPEC,...",
        help="exploration agents: ce[:EPS[:LAPLACE]], rmax:M, mbie[:DELTA[:SCALE]], mbie-eb[:BETA], "
        "ucbvi[:bernstein|hoeffding], psrl, ucrl2[:DELTA], q-learning[:EPS[:ALPHA]], optimistic-q "
        f"(default {DEFAULT_AGENTS})",
    )
    p.add_argument(
        "--horizon",
        type=int,
        default=None,
        help="episode length (default: the model's own, 20 for riverswim-osband; else continuing)",
    )
    # retired in 0.2.0 with the second mode they belonged to: their values are the agents' specs now
    p.add_argument("--m", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--epsilon", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--plot", metavar="FILE", default=None, help="the regret curves, with intervals")
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.set_defaults(run=run_explore)


def run_collect(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit collect``."""
    import gymnasium as gym

    from bellkit.estimation import EpsilonGreedyPolicy, collect
    from bellkit.gym_make import make_env
    from bellkit.mdp.registry import resolve

    if (args.out is None) == (args.to is None):
        raise ValueError("give one of --out DATA.(npz|parquet) and --to minari:ID")
    if args.to is not None and not args.to.startswith("minari:"):
        raise ValueError(f"--to {args.to!r}: write minari:ID, e.g. minari:bellkit/frozenlake-random-v0")
    if args.to is not None:  # before any work: the extra is there and the id is free
        from bellkit.estimation.offline import check_dataset_id

        check_dataset_id(args.to.removeprefix("minari:"))
    check_output(args.out, "--out")
    check_number("--steps", args.steps, low=1, integer=True)
    check_number("--epsilon", args.epsilon, low=0.0, high=1.0)
    kwargs = parse_kwargs(args.gym_kwargs)
    env = make_env(args.env, **kwargs) if args.env in gym.registry else resolve(args.env, seed=args.seed).mdp
    policy: Any = "random"
    if args.policy != "random":
        policy = _load_policy(args.policy, args.epsilon)
        if isinstance(policy, np.ndarray) and args.epsilon > 0:
            n_actions = int(getattr(env, "n_actions", 0) or env.action_space.n)  # type: ignore[union-attr]
            Q = np.zeros((policy.size, n_actions))
            Q[np.arange(policy.size), policy] = 1.0
            policy = EpsilonGreedyPolicy(Q, args.epsilon)
    data = collect(env, policy, args.steps, seed=args.seed, progress=show_progress(args.progress))
    if args.to is not None:
        from bellkit.estimation.offline import to_minari

        dataset_id = args.to.removeprefix("minari:")
        from bellkit.mdp.model import FiniteMDP

        # a Gymnasium env's spec, with its options; a bellkit model has none: its spaces are recorded
        if isinstance(env, FiniteMDP):
            spec, n_states, n_actions = None, env.n_states, env.n_actions
        else:
            spec, n_states, n_actions = env.spec, int(env.observation_space.n), int(env.action_space.n)
        to_minari(
            data,
            dataset_id,
            env=spec,
            n_states=n_states,
            n_actions=n_actions,
            algorithm_name=f"bellkit collect --policy {args.policy}",
        )
        where = args.to
    else:
        with atomic_output(args.out) as tmp:
            data.save(tmp)
        where = args.out
    episodes = int(data.episode.max()) + 1 if data.episode is not None and len(data) else 0
    console().print(f"{len(data):,} transitions, {episodes:,} episodes, return {data.r.sum():g} -> {where}")
    return 0


def _load_policy(path: str, epsilon: float) -> Any:
    from bellkit.estimation import EpsilonGreedyPolicy
    from bellkit.mdp.io import read_npz

    fmt = str(read_npz(path, ("bellkit.QTable", "bellkit.Solution"), 1)["format"])
    if fmt == "bellkit.QTable":
        from bellkit.tabular import load_q_table

        return EpsilonGreedyPolicy(load_q_table(path).Q[0], epsilon)
    if fmt == "bellkit.Solution":
        return np.asarray(read_npz(path, "bellkit.Solution", 1)["policy"], dtype=np.int64)
    raise ValueError(f"{path}: not a bellkit Q-table or solution (format field is {fmt!r})")


def run_estimate(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit estimate``."""
    from bellkit.estimation import Transitions, estimate_mdp
    from bellkit.mdp.registry import resolve
    from bellkit.planning import evaluate_policy, policy_iteration, value_iteration

    check_output(args.save, "--save")
    data = Transitions.load(args.data)
    est = estimate_mdp(data, args.states, args.actions, args.gamma, laplace=args.laplace)
    mdp = est.mdp
    visits = est.visits
    report: dict[str, Any] = {
        "transitions": est.n_transitions,
        "states": args.states,
        "actions": args.actions,
        "laplace": args.laplace,
        "visited pairs": int(est.visited.sum()),
        "unvisited pairs": int((~est.visited).sum()),
        "visits per visited pair (min / median / max)": [
            int(visits[est.visited].min()),
            float(np.median(visits[est.visited])),
            int(visits.max()),
        ]
        if est.visited.any()
        else [0, 0, 0],
        "distinct (s, a, s') seen": int(est.counts.nnz),
        "terminal states inferred": np.flatnonzero(mdp.terminal).tolist(),
    }
    if args.save:
        with atomic_output(args.save) as tmp:
            mdp.save(tmp)
    sol = value_iteration(mdp, tol=1e-8) if args.solve or args.true else None
    if sol is not None:
        report["pi* (estimated)"] = sol.policy.tolist()
        report["V* (estimated)"] = [round(float(v), 6) for v in sol.V]
    if args.true:
        true = resolve(args.true, gamma=args.gamma, seed=args.seed).mdp
        if (true.n_states, true.n_actions) != (args.states, args.actions):
            raise ValueError(
                f"--true model has {true.n_states} states and {true.n_actions} actions, not "
                f"{args.states} and {args.actions}"
            )
        opt = policy_iteration(true)
        assert sol is not None
        V_planned = evaluate_policy(true, sol.policy)
        report["true: max |V_hat - V*|"] = float(np.abs(sol.V - opt.V).max())
        report["true: value of planned policy from the start"] = float(true.initial @ V_planned)
        report["true: optimal value from the start"] = float(true.initial @ opt.V)
        report["true: states where the planned action is optimal"] = int(
            opt.optimal_actions(1e-6)[np.arange(true.n_states), sol.policy].sum()
        )
    if args.format == "json":
        emit_json(report)
        return 0
    shown = {
        key: f"{value[:30]} ... ({len(value)} in all; use --format json)"
        if isinstance(value, list) and len(value) > 30
        else str(value)
        for key, value in report.items()
    }
    print_table(f"estimated model from {args.data}", ("", " "), shown.items(), left=("", " "), header=False)
    return 0


def run_explore(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit explore``: the agents' table, exact regret, steps to optimal."""
    from bellkit.exploration import optimal_total_reward, parse_agent, run, steps_to_optimal
    from bellkit.mdp.registry import ModelRecord, resolve

    check_output(args.plot, "--plot")
    for option, value, form in (
        ("--m", args.m, "rmax:M"),
        ("--epsilon", args.epsilon, "ce:EPS, q-learning:EPS"),
    ):
        if value is not None:
            raise ValueError(
                f"{option} was retired in 0.2.0; give it in the agent's spec ({form}) with --agents"
            )
    check_number("--seeds", args.seeds, low=1, integer=True)
    if args.steps is not None:
        check_number("--steps", args.steps, low=1, integer=True)
    if args.horizon is not None:
        check_number("--horizon", args.horizon, low=1, integer=True)
    agents = [parse_agent(spec) for spec in args.agents.split(",") if spec.strip()]
    if not agents:
        raise ValueError(f"--agents must list at least one agent spec, got {args.agents!r}")
    models = {name: resolve(name, seed=args.seed) for name in args.envs}  # all named before any work
    results: dict[str, dict[str, Any]] = {}
    reached: dict[str, dict[str, Any]] = {}
    for name, named in models.items():
        budget = named.record.explore_steps if named.record is not None else ModelRecord.explore_steps
        steps = args.steps if args.steps is not None else budget
        horizon = args.horizon if args.horizon is not None else named.horizon
        for agent in agents:  # every agent checked against the model before any run
            if agent.episodic_only and horizon is None:
                raise ValueError(f"{agent.name} is episodic: give --horizon H ({name} is continuing)")
        results[name], reached[name] = {}, {}
        for agent in agents:
            with status(args.progress, f"{name}: {agent.spec}, {args.seeds} seeds x {steps:,} steps"):
                res = run(named.mdp, agent, steps, args.seeds, args.seed, horizon=horizon, checkpoints=100)
                results[name][agent.spec] = res
                if horizon is None:
                    reached[name][agent.spec] = _reached(steps_to_optimal(res, named.mdp))
        results[name]["__ceiling__"] = optimal_total_reward(named.mdp, steps, horizon)
    if args.plot:
        with atomic_output(args.plot) as tmp:
            _plot_regret(results, tmp)
    if args.format == "json":
        emit_json(_explore_json(results, reached))
    else:
        _explore_table(results, reached, args.seeds)
    return 0


def _explore_json(results: dict[str, dict[str, Any]], reached: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``bellkit explore --format json``: per model, the ceiling and each agent's summary."""
    return {
        name: {
            "steps": next(iter(r.values())).steps,
            "horizon": next(iter(r.values())).horizon,
            "ceiling": r["__ceiling__"],
            "agents": {
                spec: {**res.summary(), "steps to optimal": reached[name].get(spec)}
                for spec, res in r.items()
                if spec != "__ceiling__"
            },
        }
        for name, r in results.items()
    }


def _explore_table(
    results: dict[str, dict[str, Any]], reached: dict[str, dict[str, Any]], seeds: int
) -> None:
    """``bellkit explore``'s table: per model and agent, the reward, the regret, the steps to optimal."""
    cells = []
    for name, r in results.items():
        cells.append(
            (name, "[bold]ceiling (exact)[/bold]", f"{r['__ceiling__']:,.0f}", "", "100.0%", "0", *[""] * 4)
        )
        for spec, res in r.items():
            if spec == "__ceiling__":
                continue
            s, got = res.summary(), reached[name].get(spec)
            low, high = s["regret interval"]
            cells.append(
                (
                    name,
                    spec,
                    f"{s['total reward']:,.0f}",
                    f"{s['total reward +-']:,.0f}",
                    "n/a"
                    if math.isnan(s["fraction of ceiling"])
                    else f"{100 * s['fraction of ceiling']:.1f}%",
                    f"{s['regret']:,.0f}",
                    "" if math.isnan(low) else f"[{low:,.0f}, {high:,.0f}]",
                    "" if got is None else _steps(got["median"]),
                    "" if got is None else "[{}, {}]".format(*(_steps(x) for x in got["interval"])),
                    "" if got is None else f"{got['reached']}/{seeds}",
                )
            )
    print_table(
        f"exploration: total reward over the run ({seeds} seeds; mean and 95% interval)",
        ("env", "agent", "total reward", "+-", "of ceiling", "regret", "95% interval", "steps to optimal",
         "median's 95% interval", "runs optimal"),
        cells,
    )  # fmt: skip
    console().print(
        "regret: the optimal gain minus the gain of the policy in force, summed over the steps "
        "(episodic: the optimal episode value minus the policy's), exact against the true model; "
        "steps to optimal: the first of 100 checkpoints at which the policy acted on is optimal "
        "(continuing runs; '> budget': never)"
    )


def _reached(steps: Any) -> dict[str, Any]:
    """Steps to optimal per seed as the output shows them: median, its 95% interval, runs there."""
    from bellkit.stats import median_interval

    finite = np.isfinite(steps)
    lo, hi = median_interval(steps)
    return {
        "median": float(np.median(steps)),
        "interval": [lo, hi],
        "reached": int(finite.sum()),
        "runs": [float(x) if np.isfinite(x) else None for x in steps],
    }


def _plot_regret(results: dict[str, dict[str, Any]], path: str | Path) -> None:
    from bellkit.plot import _pyplot, draw_curves, finish

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 3.8), squeeze=False)
    for ax, (name, r) in zip(axes[0], results.items(), strict=True):
        runs = {spec: res for spec, res in r.items() if spec != "__ceiling__"}
        steps = np.arange(1, next(iter(runs.values())).steps + 1)
        curves = {spec: res.regret for spec, res in runs.items()}
        draw_curves(ax, steps, curves, f"{name} (mean, 95% interval)", "cumulative regret (exact)", "step")
    finish(fig, path)


def _steps(x: float) -> str:
    return "> budget" if math.isinf(x) else f"{x:,.0f}"
