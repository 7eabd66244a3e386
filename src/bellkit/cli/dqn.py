"""``bellkit dqn``: train, evaluate and ablate DQN (needs the ``deep`` extra)."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from bellkit.cli.output import (
    atomic_output,
    check_output,
    console,
    emit_json,
    fmt_number,
    parse_kwargs,
    print_table,
    show_progress,
    status,
)
from bellkit.specs import check_number

#: A file that cannot be verified is refused unless the user says so.
NO_VERIFY_HELP = "load a file that has no SHA-256 of its contents (or an older one) without checking it"


def add_parser(sub: Any) -> None:
    """Register ``bellkit dqn train|eval|ablation``."""
    p = sub.add_parser("dqn", help="neural Q-learning (DQN) on Gymnasium envs", description=__doc__)
    dsub = p.add_subparsers(dest="dqn_command", metavar="SUBCOMMAND", required=True)

    t = dsub.add_parser("train", help="train a DQN agent and report its greedy return")
    t.add_argument("env", metavar="ENV", help="Gymnasium env id, e.g. CartPole-v1")
    t.add_argument(
        "--steps", type=int, default=None, help="environment steps (default: RL-Zoo's budget or 50000)"
    )
    t.add_argument(
        "--config",
        default="",
        metavar="K=V,...",
        help="DQNConfig fields, e.g. learning_rate=1e-3,double_dqn=true",
    )
    t.add_argument(
        "--preset",
        default=None,
        metavar="NAME",
        help="a named variant: dqn, double, c51, qr-dqn, per, rainbow-lite (C51 + PER + 3-step + dueling + "
        "Double) or bootstrapped (10 heads with priors); --config changes apply on top",
    )
    t.add_argument(
        "--rl-zoo",
        action="store_true",
        help="start from RL-Zoo's tuned hyperparameters for ENV (CartPole, Acrobot, MountainCar)",
    )
    t.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    t.add_argument(
        "--compiled", action="store_true", help="train on the JAX version of ENV, all seeds in one call"
    )
    t.add_argument(
        "--seeds",
        type=int,
        default=1,
        help="with --compiled: N runs, their seeds spawned from --seed (default 1)",
    )
    t.add_argument("--eval-episodes", type=int, default=20, help="greedy evaluation episodes (default 20)")
    t.add_argument("--save", metavar="FILE", default=None, help="write the trained weights (.safetensors)")
    t.add_argument("--checkpoint", metavar="FILE", default=None, help="keep a resumable checkpoint there")
    t.add_argument(
        "--checkpoint-every", type=int, default=10_000, help="steps between checkpoints (default 10000)"
    )
    t.add_argument("--resume", metavar="FILE", default=None, help="continue the run saved in this checkpoint")
    t.add_argument(
        "--no-verify",
        action="store_true",
        help="load a file without a SHA-256 (or whose SHA-256 covers only its tensors) without checking it",
    )
    t.add_argument("--log-dir", metavar="DIR", default=None, help="progress.csv and TensorBoard scalars")
    t.add_argument("--eval-every", type=int, default=0, help="steps between evaluations in the log (0: none)")
    t.add_argument("--format", choices=["table", "json"], default="table")
    t.set_defaults(run=run_train)

    e = dsub.add_parser("eval", help="evaluate a saved agent greedily")
    e.add_argument("model", metavar="FILE", help="a file written by `bellkit dqn train --save`")
    e.add_argument("--env", default=None, help="env id (default: the one saved with the model)")
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--seed", type=int, default=0, help="first reset seed (default 0)")
    e.add_argument(
        "--no-verify",
        action="store_true",
        help="load a file without a SHA-256 (or whose SHA-256 covers only its tensors) without checking it",
    )
    e.add_argument("--format", choices=["table", "json"], default="table")
    e.set_defaults(run=run_eval)

    a = dsub.add_parser(
        "ablation", help="no replay/target vs replay vs replay + target network, many seeds, with intervals"
    )
    a.add_argument("env", metavar="ENV", help="an env with a JAX version (CartPole-v1)")
    a.add_argument(
        "--seeds", type=int, default=10, help="seeds per variant, spawned from --seed (default 10)"
    )
    a.add_argument("--seed", type=int, default=0, help="the entry seed (default 0)")
    a.add_argument("--steps", type=int, default=50_000, help="environment steps per seed (default 50000)")
    a.add_argument("--plot", metavar="FILE", default=None, help="learning curves with 95%% bands")
    a.add_argument("--format", choices=["table", "json"], default="table")
    a.set_defaults(run=run_ablation)


def _config(args: argparse.Namespace) -> tuple[Any, int]:
    from bellkit.deep import RL_ZOO, DQNConfig, preset

    if args.rl_zoo:
        if args.env not in RL_ZOO:
            raise ValueError(
                f"no RL-Zoo hyperparameters for {args.env!r}; known: {', '.join(sorted(RL_ZOO))}"
            )
        config, budget = RL_ZOO[args.env]
    else:
        config, budget = DQNConfig(), 50_000
    if args.preset is not None:
        config = preset(args.preset, config)
    changes = parse_kwargs(args.config)
    if "hidden_sizes" in changes:
        text = str(changes["hidden_sizes"])
        changes["hidden_sizes"] = tuple(int(x) for x in text.replace("x", " ").replace(":", " ").split())
    config = config.replace(**changes) if changes else config
    return config, args.steps if args.steps is not None else budget


def _summary_row(returns: np.ndarray) -> dict[str, float]:
    return {"mean": float(returns.mean()), "std": float(returns.std()), "min": float(returns.min())}


def run_train(args: argparse.Namespace) -> int:
    """Train, evaluate, print; optionally save weights and checkpoints."""
    from bellkit.deep import DQN, train_many
    from bellkit.gym_make import check_env_id

    for name in ("save", "checkpoint"):
        check_output(getattr(args, name), f"--{name}")
    for name in ("steps", "seeds", "eval_episodes", "checkpoint_every"):
        if getattr(args, name) is not None:
            check_number(f"--{name.replace('_', '-')}", getattr(args, name), low=1, integer=True)
    check_number("--eval-every", args.eval_every, low=0, integer=True)
    check_env_id(args.env)
    config, steps = _config(args)
    start = time.perf_counter()
    if args.compiled:
        if args.resume or args.checkpoint or args.save:
            raise ValueError(
                "--compiled trains in one call: --resume, --checkpoint and --save need the Gymnasium path"
            )
        with status(
            args.progress, f"training {args.seeds} seed(s) on the JAX {args.env} (one compiled call)"
        ):
            res = train_many(
                config, args.env, args.seeds, steps, seed=args.seed, eval_episodes=args.eval_episodes
            )
        per_seed = {int(s): _summary_row(r) for s, r in zip(res.seeds, res.eval_returns, strict=True)}
    else:
        if args.resume:
            asked = config if (args.config or args.rl_zoo or args.preset) else None
            agent = DQN.resume(args.resume, env=args.env, config=asked, verify=not args.no_verify)
            config = agent.config
        else:
            agent = DQN(args.env, config, seed=args.seed)
        agent.learn(
            steps,
            progress=show_progress(args.progress),
            log_dir=args.log_dir,
            eval_every=args.eval_every,
            checkpoint=args.checkpoint,
            checkpoint_every=args.checkpoint_every if args.checkpoint else 0,
        )
        if args.save:
            with atomic_output(args.save) as tmp:
                agent.save(tmp)
        per_seed = {agent.seed: _summary_row(agent.evaluate(episodes=args.eval_episodes))}
    elapsed = time.perf_counter() - start
    report = {
        "env": args.env,
        "steps": steps,
        "wall_s": elapsed,
        "config": config.to_dict(),
        "eval": per_seed,
    }
    if args.format == "json":
        emit_json(report, indent=2)
        return 0
    print_table(
        f"DQN on {args.env}: greedy return over {args.eval_episodes} episodes "
        f"({steps} steps, {elapsed:.1f} s)",
        ("seed", "mean", "std", "min"),
        (
            (str(seed), *(fmt_number(row[k], 1) for k in ("mean", "std", "min")))
            for seed, row in per_seed.items()
        ),
    )
    if args.save:
        console().print(f"saved weights to {args.save}")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    """Evaluate a saved agent."""
    from bellkit.deep import DQN

    check_number("--episodes", args.episodes, low=1, integer=True)
    agent = DQN.load(args.model, env=args.env, verify=not args.no_verify)
    returns = agent.evaluate(episodes=args.episodes, seed=args.seed)
    row = _summary_row(returns)
    if args.format == "json":
        emit_json({"model": args.model, "env": agent.env_id, "returns": returns, **row}, indent=2)
        return 0
    console().print(
        f"{agent.env_id}: mean return {fmt_number(row['mean'], 2)} (std {fmt_number(row['std'], 2)}, "
        f"min {fmt_number(row['min'], 1)}) over {args.episodes} greedy episodes"
    )
    return 0


def run_ablation(args: argparse.Namespace) -> int:
    """The three variants, their final returns with IQM intervals, and learning curves."""
    from bellkit.deep.ablation import ablation
    from bellkit.stats import aggregate, probability_of_improvement

    check_output(args.plot, "--plot")
    for name in ("seeds", "steps"):
        check_number(f"--{name}", getattr(args, name), low=1, integer=True)
    label = f"training 3 variants x {args.seeds} seeds on {args.env}"
    with status(args.progress, label) as spinner:

        def tick(variant: str, done: int, total: int) -> None:
            spinner.update(f"{label}: {variant} ({done}/{total})")

        res = ablation(args.env, seeds=args.seeds, total_steps=args.steps, progress=tick, seed=args.seed)
    rows = {}
    for name, final in res.final.items():
        iqm = aggregate(final, "iqm")
        mean = aggregate(final, "mean")
        rows[name] = {
            "iqm": iqm.value,
            "iqm_low": iqm.low,
            "iqm_high": iqm.high,
            "mean": mean.value,
            "mean_low": mean.low,
            "mean_high": mean.high,
            "solved": int((final >= 475).sum()),
            "seeds": len(final),
        }
    poi = probability_of_improvement(res.final["replay+target"], res.final["neither"])
    if args.plot:
        from bellkit.plot import plot_curves

        with atomic_output(args.plot) as tmp:
            plot_curves(
                res.steps, res.curves, tmp, f"DQN ablation on {args.env}", "return (last 10 episodes)"
            )
    if args.format == "json":
        emit_json(
            {"env": args.env, "steps": args.steps, "variants": rows, "p_improvement": poi.value}, indent=2
        )
        return 0
    out = console()
    print_table(
        f"DQN ablation on {args.env}: greedy return of the final network ({args.steps} steps)",
        ("variant", "IQM [95% CI]", "mean [95% CI]", "seeds >= 475"),
        (
            (
                name,
                f"{r['iqm']:.1f} [{r['iqm_low']:.1f}, {r['iqm_high']:.1f}]",
                f"{r['mean']:.1f} [{r['mean_low']:.1f}, {r['mean_high']:.1f}]",
                f"{r['solved']}/{r['seeds']}",
            )
            for name, r in rows.items()
        ),
        out=out,
    )
    out.print(
        f"P(replay+target > neither) = {poi.value:.2f} [{poi.low:.2f}, {poi.high:.2f}]"
        + (f"; curves written to {args.plot}" if args.plot else "")
    )
    return 0
