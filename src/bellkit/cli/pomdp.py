"""``bellkit pomdp solve|simulate``: POMDPs, solved in-process with the bounds they prove."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from bellkit.cli.output import check_output, emit_json, print_table, show_progress
from bellkit.specs import check_number

MODEL_HELP = (
    "tiger, baby, 4x3, tag, rock-sample:zmdp-4-4 (also zmdp-5-5, zmdp-5-7, zmdp-7-8, zmdp-10-10), "
    "a .pomdp file (Cassandra's format) or a saved .npz model"
)


def add_parser(sub: Any) -> None:
    """Register ``bellkit pomdp solve|simulate``."""
    from bellkit.pomdp.solve import SOLVERS

    p = sub.add_parser("pomdp", help="POMDPs: exact and bounded solvers, simulation", description=__doc__)
    psub = p.add_subparsers(dest="pomdp_command", metavar="SUBCOMMAND", required=True)
    methods = ", ".join(f"{k} ({v[0]})" for k, v in SOLVERS.items())

    s = psub.add_parser("solve", help="solve a POMDP and print the bounds on V*(b0) it proves")
    s.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    s.add_argument("--method", default="ip", choices=list(SOLVERS), help=f"the solver: {methods}")
    s.add_argument("--tol", type=float, default=None, help="ip: the certified gap to stop at (default 1e-6)")
    s.add_argument(
        "--gap", type=float, default=None, help="hsvi: the proven gap at b0 to stop at (default 1e-3)"
    )
    s.add_argument("--time", type=float, default=None, metavar="S", help="ip, pbvi, hsvi: seconds at most")
    s.add_argument("--gamma", type=float, default=None, help="replace the model's discount")
    s.add_argument("--seed", type=int, default=0, help="pbvi: the seed of the walks that gather its beliefs")
    s.add_argument("--out", default=None, metavar="POLICY.npz", help="save the alpha-vectors")
    s.add_argument("--format", choices=["table", "json"], default="table")
    s.set_defaults(run=run_solve)

    m = psub.add_parser("simulate", help="run a solved policy with exact beliefs: its return and interval")
    m.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    m.add_argument(
        "--policy", default=None, metavar="POLICY.npz", help="a saved policy (default: solve with --method)"
    )
    m.add_argument(
        "--method", default="ip", choices=list(SOLVERS), help="the solver when no --policy is given"
    )
    m.add_argument("--episodes", type=int, default=1000)
    m.add_argument(
        "--horizon", type=int, default=None, help="steps per episode (default: to 1e-3 of the value)"
    )
    m.add_argument("--gamma", type=float, default=None, help="replace the model's discount")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--format", choices=["table", "json"], default="table")
    m.set_defaults(run=run_simulate)


def _progress(requested: bool | None) -> Any:
    """SARSOP's log on stderr: time, iteration (epoch or trial), lower, upper, gap, vectors."""
    if not show_progress(requested):
        return None
    print(f"{'time':>9} {'iter':>6} {'lower':>12} {'upper':>12} {'gap':>10} {'vectors':>8}", file=sys.stderr)

    def line(epoch: int, seconds: float, lower: float, upper: float, vectors: int) -> None:
        print(
            f"{seconds:9.3f} {epoch:6d} {lower:12.6g} {upper:12.6g} {upper - lower:10.3g} {vectors:8d}",
            file=sys.stderr,
        )

    return line


def _finite(x: float) -> float | None:
    return x if x == x and abs(x) != float("inf") else None


def run_solve(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit pomdp solve``."""
    from bellkit.pomdp import resolve, solve

    check_output(args.out, "--out")
    if args.tol is not None:
        check_number("--tol", args.tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    if args.time is not None:
        check_number("--time", args.time, low=0.0, finite=True)
    if args.gap is not None:
        check_number("--gap", args.gap, low=0.0, low_open=True, finite=True, allowed="a positive number")
    model = resolve(args.model, args.gamma)
    start = time.perf_counter()
    pol = solve(
        model, args.method, args.tol, args.time, _progress(args.progress), gap=args.gap, seed=args.seed
    )
    seconds = time.perf_counter() - start
    if args.out is not None:
        pol.save(args.out)
    actions = [str(model.actions[a]) for a in pol.actions]
    if args.format == "json":
        emit_json(
            {
                "model": args.model,
                "method": args.method,
                "seed": args.seed,
                "gamma": model.gamma,
                "lower": _finite(pol.lower),
                "upper": _finite(pol.upper),
                "gap": _finite(pol.gap),
                "bound": _finite(pol.bound),
                "converged": pol.converged,
                "iterations": pol.iterations,
                "seconds": seconds,
                "vectors": pol.vectors.tolist(),
                "actions": actions,
            }
        )
        return 0
    rows = [[args.method, f"{pol.lower:.6g}", f"{pol.upper:.6g}", f"{pol.gap:.3g}", str(pol.n_vectors),
             str(pol.iterations), "yes" if pol.converged else "no", f"{seconds:.3f}"]]  # fmt: skip
    print_table(
        f"{args.model}: {model.n_states} states, {model.n_actions} actions, {model.n_observations} "
        f"observations, gamma = {model.gamma:g}; bounds on V*(b0)",
        ["method", "lower", "upper", "gap", "vectors", "iterations", "converged", "seconds"],
        rows,
        left=["method", "converged"],
    )
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit pomdp simulate``."""
    from bellkit.pomdp import AlphaVectorPolicy, resolve, simulate, solve

    model = resolve(args.model, args.gamma)
    pol = (
        AlphaVectorPolicy.load(args.policy)
        if args.policy is not None
        else solve(model, args.method, seed=args.seed)
    )
    if pol.vectors.shape[1] != model.n_states or int(pol.actions.max()) >= model.n_actions:
        raise ValueError(
            f"--policy {args.policy!r} has vectors over {pol.vectors.shape[1]} states and actions up to "
            f"{int(pol.actions.max())}; {args.model!r} has {model.n_states} states and "
            f"{model.n_actions} actions"
        )
    sim = simulate(model, pol, args.episodes, args.horizon, seed=args.seed)
    v = sim.value
    if args.format == "json":
        emit_json(
            {
                "model": args.model,
                "episodes": args.episodes,
                "horizon": sim.horizon,
                "seed": args.seed,
                "mean return": v.value,
                "interval": [v.low, v.high],
                "confidence": v.confidence,
                "truncation": _finite(sim.truncation),
                "lower": _finite(pol.lower),
                "upper": _finite(pol.upper),
            }
        )
        return 0
    print_table(
        f"{args.model}: {args.episodes} episodes of {sim.horizon} steps (seed {args.seed})",
        ["policy", "mean return", "95% interval", "proved lower", "proved upper"],
        [
            [
                pol.method,
                f"{v.value:.6g}",
                f"[{v.low:.6g}, {v.high:.6g}]",
                f"{pol.lower:.6g}",
                f"{pol.upper:.6g}",
            ]
        ],
        left=["policy"],
    )
    return 0
