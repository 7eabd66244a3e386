"""``bellkit bandit``: compare explore/exploit policies on k-armed bandits, many runs at once."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from bellkit.cli.output import atomic_output, check_output, console, emit_json, print_table, status
from bellkit.specs import check_number
from bellkit.stats import mean_bounds


def add_parser(sub: Any) -> None:
    """Register ``bandit``."""
    p = sub.add_parser(
        "bandit",
        help="k-armed bandits: compare policies (average reward, %% optimal, regret)",
        description="PROBLEM: testbed (Sutton & Barto's 10-armed testbed), nonstationary (its "
        "random-walk variant), bernoulli P1,P2,..., or gaussian M1,M2,... . Policies: eps:E, greedy, "
        "optimistic:Q1, ucb:C, klucb, ts, ts:gaussian, exp3:G, grad:A, grad-nobase:A, ducb:D.",
    )
    p.add_argument("problem", choices=["testbed", "nonstationary", "bernoulli", "gaussian", "digits"])
    p.add_argument("means", nargs="?", default=None, help="comma-separated arm means (bernoulli, gaussian)")
    p.add_argument(
        "--policies",
        "--policy",
        default=None,
        help="comma-separated (default eps:0.1,ucb:2,grad:0.1; "
        "for digits: linucb:0.5,lints:0.25,egreedy:0.05,full)",
    )
    p.add_argument("--runs", type=int, default=2000)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--k", type=int, default=10, help="arms of the testbed (default 10)")
    p.add_argument("--offset", type=float, default=0.0, help="testbed: mean of the arm means (Figure 2.5: 4)")
    p.add_argument("--sd", type=float, default=1.0, help="gaussian: reward standard deviation")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.add_argument("--plot", metavar="FILE", default=None, help="average reward, %% optimal and regret")
    p.set_defaults(run=run)


def _problem(args: argparse.Namespace) -> Any:
    from bellkit.bandits.problems import make_problem

    means = None
    if args.means:
        try:
            means = [float(x) for x in args.means.split(",")]
        except ValueError:
            raise ValueError(f"cannot parse arm means {args.means!r}; use comma-separated numbers") from None
    if means is None and args.problem in ("bernoulli", "gaussian"):
        raise ValueError(f"{args.problem} needs arm means, e.g. 'bellkit bandit {args.problem} 0.5,0.6'")
    return make_problem(args.problem, means, k=args.k, offset=args.offset, sd=args.sd)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit bandit``."""
    from bellkit import bandits as b

    check_output(args.plot, "--plot")
    for name in ("runs", "steps"):
        check_number(f"--{name}", getattr(args, name), low=1, integer=True)
    if args.problem == "digits":
        return _digits(args)
    problem = _problem(args)
    names = [x.strip() for x in (args.policies or "eps:0.1,ucb:2,grad:0.1").split(",") if x.strip()]
    if not names:
        raise ValueError("--policies is empty")
    policies = {name: b.parse_policy(name) for name in names}
    start = time.perf_counter()
    label = f"{len(policies)} policies x {args.runs} runs x {args.steps} steps"
    with status(args.progress, label) as spinner:
        order = list(policies)

        def tick(name: str) -> None:
            spinner.update(f"{label}: {name} ({order.index(name) + 1}/{len(order)})")

        results = b.simulate(problem, policies, args.runs, args.steps, seed=args.seed, progress=tick)
    seconds = time.perf_counter() - start
    tail = max(1, args.steps // 10)
    summary = {}
    for name, r in results.items():
        regret_m, regret_h = r.mean_and_halfwidth(r.cumulative_regret[:, -1:])
        # the pseudo-regret is never negative: the interval stops at 0
        _, low, high = mean_bounds(r.cumulative_regret[:, -1], method="normal", support=(0.0, math.inf))
        summary[name] = {
            "average reward (last 10%)": float(r.rewards[:, -tail:].mean()),
            "% optimal (last 10%)": 100 * float(r.optimal[:, -tail:].mean()),
            "cumulative regret": float(regret_m[0]),
            "cumulative regret 95% half-width": float(regret_h[0]),
            "cumulative regret 95% interval": [float(low), float(high)],
        }
    lai = None
    if isinstance(problem, b.BernoulliBandit):
        lai = b.lai_robbins_constant(problem.means)
    if args.plot:
        with atomic_output(args.plot) as tmp:
            _plot(results, tmp, lai, f"{args.problem}: {args.runs} runs")
    if args.format == "json":
        emit_json(
            {
                "problem": args.problem,
                "runs": args.runs,
                "steps": args.steps,
                "seconds": seconds,
                "lai_robbins_constant": lai,
                "policies": summary,
            }
        )
        return 0
    print_table(
        f"{args.problem}: {args.runs} runs x {args.steps} steps ({seconds:.2f} s)",
        ("policy", "average reward (last 10%)", "% optimal (last 10%)", "cumulative regret (95% CI)"),
        (
            (
                name,
                f"{s['average reward (last 10%)']:.3f}",
                f"{s['% optimal (last 10%)']:.1f}",
                _regret_cell(s),
            )
            for name, s in summary.items()
        ),
    )
    if lai is not None:
        bound = lai * math.log(args.steps)
        console().print(f"Lai-Robbins lower bound at T = {args.steps}: {lai:.2f} x ln T = {bound:.1f}")
    return 0


def parse_contextual(text: str) -> Any:
    """``linucb:ALPHA``, ``lints:V``, ``egreedy:EPS`` or ``full`` (the full-information learner)."""
    from bellkit.bandits import parse_contextual_policy

    return parse_contextual_policy(text)


def _digits(args: argparse.Namespace) -> int:
    from bellkit import bandits as b

    problem = b.digits_bandit()
    names = [
        x.strip()
        for x in (args.policies or "linucb:0.5,lints:0.25,egreedy:0.05,full").split(",")
        if x.strip()
    ]
    policies = {name: parse_contextual(name) for name in names}
    results = {}
    with status(args.progress, "digits") as spinner:
        for i, (name, pol) in enumerate(policies.items()):
            spinner.update(f"digits: {name} ({i + 1}/{len(policies)})")
            results[name] = b.run_contextual(problem, pol, seed=args.seed)
    rows = {
        name: {
            "cumulative accuracy": r.cumulative_accuracy,
            "seconds": r.seconds,
            "feedback": policies[name].feedback,
        }
        for name, r in results.items()
    }
    if args.format == "json":
        emit_json({"problem": "digits", "rounds": int(problem.y.size), "policies": rows})
        return 0
    print_table(
        f"digits as a bandit: one pass over {problem.y.size} images, 10 actions",
        ("policy", "feedback", "cumulative accuracy", "seconds"),
        (
            (name, str(row["feedback"]), f"{row['cumulative accuracy']:.3f}", f"{row['seconds']:.2f}")
            for name, row in rows.items()
        ),
    )
    return 0


def _plot(results: dict[str, Any], path: str | Path, lai: float | None, title: str) -> None:
    from bellkit.plot import plot_bandits

    plot_bandits(results, path, lai, title)


def _regret_cell(s: dict[str, Any]) -> str:
    """``3.7 ± 1.0``, or the interval's ends where 0 cut it: ``3.7 [0.0, 9.2]``."""
    from bellkit._display import pm_text

    low, high = s["cumulative regret 95% interval"]
    return pm_text(s["cumulative regret"], s["cumulative regret 95% half-width"], low, high, "{:.1f}".format)
