"""``bellkit ope``: off-policy evaluation of logged bandit rounds or logged MDP episodes."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._files import check_input
from bellkit.cli.output import emit_json, fmt_number, print_table
from bellkit.specs import check_count, check_number


def add_parser(sub: Any) -> None:
    """Register ``ope``."""
    p = sub.add_parser(
        "ope",
        help="off-policy evaluation: estimate a policy's value from data another policy logged",
        description="Estimate the value of --policy from DATA: a bandit log (.npz from "
        "BanditLog.save: context, action, reward, pscore) or transitions with episode ids (.npz or "
        ".parquet from 'bellkit collect', or minari:ID for a local Minari dataset).",
    )
    p.add_argument("data", metavar="DATA")
    p.add_argument(
        "--policy",
        required=True,
        metavar="uniform|FILE",
        help="the evaluation policy: 'uniform'; a .npy array ((n, A) for a bandit log; (S,) actions or "
        "(S, A) probabilities for episodes); or, for episodes, a solution from 'bellkit solve --out' or "
        "a Q-table from 'bellkit learn --save' (greedy)",
    )
    p.add_argument(
        "--behavior",
        default=None,
        metavar="uniform|FILE",
        help="episodes: the logging policy, as --policy (default: the data's propensity column)",
    )
    p.add_argument(
        "--estimators", default=None, metavar="SPEC,...", help="estimators (default: all of the kind)"
    )
    p.add_argument("--gamma", type=float, default=0.9, help="episodes: discount")
    p.add_argument("--horizon", type=int, default=None, help="episodes: estimate the H-step value")
    p.add_argument("--states", type=int, default=None, help="episodes: |S| (default: from the policy)")
    p.add_argument("--actions", type=int, default=None, help="|A| (default: from the policy)")
    p.add_argument("--folds", type=int, default=1, help="bandit log: cross-fitting folds of the reward model")
    p.add_argument(
        "--interval",
        choices=["clt", "bootstrap"],
        default="clt",
        help="the interval: the CLT of the per-unit terms (the models' estimates on episodes keep a "
        "bootstrap that refits them), or a percentile bootstrap for every estimator",
    )
    p.add_argument("--confidence", type=float, default=0.95, help="coverage of the intervals")
    p.add_argument(
        "--bootstrap", type=int, default=200, metavar="N", dest="n_bootstrap", help="bootstrap resamples"
    )
    p.add_argument(
        "--true",
        metavar="MDP",
        default=None,
        help="episodes: the model that made them (a name, random:SxAxK with --seed, or a .npz); "
        "prints the exact value and each estimate's error",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.set_defaults(run=run_ope)


def _array(path: str, what: str) -> Any:
    p = Path(path)
    if p.suffix != ".npy":
        raise ValueError(f"{what} {path!r}: give 'uniform' or a .npy array")
    check_input(p, ".npy file")
    try:
        return np.load(p, allow_pickle=False)
    except ValueError as exc:
        if "pickled" in str(exc):  # numpy's own words suggest loading it unsafely: never
            raise ValueError(f"{path}: holds pickled objects, which bellkit never loads") from None
        raise ValueError(f"{path}: not a readable .npy array ({exc})") from None


def _episode_policy(text: str, S: int | None, A: int | None, what: str) -> Any:
    if text == "uniform":
        if S is None or A is None:
            raise ValueError(f"{what} uniform needs --states and --actions")
        return np.full((S, A), 1.0 / A)
    if Path(text).suffix == ".npz":
        from bellkit.cli.estimate import _load_policy

        policy = _load_policy(text, 0.0)
        return policy if isinstance(policy, np.ndarray) else policy.probabilities()
    return _array(text, what)


def _is_bandit_log(path: str) -> bool:
    if path.startswith("minari:") or Path(path).suffix != ".npz":
        return False
    from bellkit.mdp.io import read_npz

    fmt = str(read_npz(path, ("bellkit.BanditLog", "bellkit.Transitions"), 1)["format"])
    return fmt == "bellkit.BanditLog"


def run_ope(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit ope``."""
    check_number("--confidence", args.confidence, low=0.0, high=1.0, low_open=True, high_open=True)
    check_count("--bootstrap", args.n_bootstrap, low=0)
    truth: float | None = None
    if _is_bandit_log(args.data):
        if args.true is not None:
            raise ValueError("--true is for episodes; a synthetic bandit log carries its expected rewards")
        rows = _bandit(args)
        kind = "bandit"
    else:
        rows, truth = _episodes(args)
        kind = "mdp"
    if args.format == "json":
        doc: dict[str, Any] = {
            "data": args.data,
            "kind": kind,
            "confidence": args.confidence,
            "estimates": rows,
        }
        if truth is not None:
            doc["truth"] = truth
        emit_json(doc)
        return 0

    title = f"off-policy estimates from {args.data}"
    if truth is not None:
        title += f"; exact value {fmt_number(truth, 6)}"
    pct = f"{100 * args.confidence:g}%"
    cols = ["estimator", "value", f"{pct} low", f"{pct} high"]
    cols += ["used"] if kind == "bandit" else (["error"] if truth is not None else [])
    cells = []
    for key, e in rows.items():
        row = [key, fmt_number(e["value"], 6), fmt_number(e["low"], 6), fmt_number(e["high"], 6)]
        if kind == "bandit":
            row.append(e["used"])
        elif truth is not None:
            row.append(fmt_number(e["value"] - truth, 6))
        cells.append(row)
    print_table(title, cols, cells, left=("estimator", "used"))
    return 0


def _bandit(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    from bellkit.ope import BanditLog
    from bellkit.ope.bandit import ESTIMATORS, evaluate

    for option, value in (
        ("--behavior", args.behavior),
        ("--horizon", args.horizon),
        ("--states", args.states),
    ):
        if value is not None:
            raise ValueError(f"{option} is for episodes; a bandit log carries its propensities (pscore)")
    log = BanditLog.load(args.data)
    A = int(log.n_actions or 0)
    if args.actions is not None and args.actions != A:
        raise ValueError(f"--actions {args.actions} but the log has {A} actions")
    pi = np.full((log.n_rounds, A), 1.0 / A) if args.policy == "uniform" else _array(args.policy, "--policy")
    specs = _specs(args.estimators) or [f.name for f in ESTIMATORS.forms]
    out = evaluate(
        log,
        pi,
        specs,
        folds=args.folds,
        interval=args.interval,
        confidence=args.confidence,
        n_bootstrap=args.n_bootstrap,
        seed=args.seed,
    )
    return {
        k: {
            "value": e.value,
            "low": e.low,
            "high": e.high,
            "parameter": e.parameter,
            "used": k if e.parameter is None else f"{k.split(':')[0]}:{e.parameter:g}",
        }
        for k, e in out.items()
    }


def _episodes(args: argparse.Namespace) -> tuple[dict[str, dict[str, Any]], float | None]:
    from bellkit.estimation import Transitions
    from bellkit.ope.mdp import DEFAULT_ESTIMATORS, evaluate

    if args.folds != 1:
        raise ValueError("--folds is for bandit logs (the cross-fitting of their reward model)")
    if args.data.startswith("minari:"):
        from bellkit.estimation.offline import from_minari

        data = from_minari(args.data.removeprefix("minari:"))
    else:
        data = Transitions.load(args.data)
    pi = _episode_policy(args.policy, args.states, args.actions, "--policy")
    S = args.states if args.states is not None else int(np.shape(pi)[0])
    A = args.actions if args.actions is not None else (int(np.shape(pi)[1]) if np.ndim(pi) == 2 else None)
    mu = None if args.behavior is None else _episode_policy(args.behavior, S, A, "--behavior")
    if A is None and mu is not None and np.ndim(mu) == 2:
        A = int(np.shape(mu)[1])
    specs = _specs(args.estimators) or list(DEFAULT_ESTIMATORS)
    out = evaluate(
        data,
        pi,
        mu,
        args.gamma,
        specs,
        n_states=S,
        n_actions=A,
        horizon=args.horizon,
        interval=args.interval,
        confidence=args.confidence,
        n_bootstrap=args.n_bootstrap,
        seed=args.seed,
    )
    truth = None
    if args.true is not None:
        from bellkit.mdp.registry import resolve
        from bellkit.ope import true_value

        mdp = resolve(args.true, gamma=args.gamma, seed=args.seed).mdp
        if (mdp.n_states, mdp.n_actions) != (S, np.shape(pi)[1] if np.ndim(pi) == 2 else mdp.n_actions):
            raise ValueError(f"--true {args.true} has {mdp.n_states} states and {mdp.n_actions} actions")
        truth = true_value(mdp, pi, args.horizon)
    return {k: {"value": e.value, "low": e.low, "high": e.high} for k, e in out.items()}, truth


def _specs(text: str | None) -> list[str] | None:
    if text is None:
        return None
    specs = [s.strip() for s in text.split(",")]
    if any(not s for s in specs):
        raise ValueError(f"--estimators {text!r} has an empty entry; write SPEC,SPEC,...")
    return specs
