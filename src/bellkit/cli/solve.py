"""``bellkit solve``: plan on a finite MDP and print Q, V and the optimal policy."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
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
)
from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.registry import record
from bellkit.planning.registry import PLANNERS, plan, planner_code
from bellkit.planning.solution import Solution
from bellkit.specs import check_number

METHODS = {code: planner.description for code, planner in PLANNERS.items()}


def add_parser(sub: Any) -> None:
    """Register ``solve`` on the subcommand parser."""
    p = sub.add_parser(
        "solve",
        help="solve a finite MDP exactly (value/policy iteration, LP)",
        description="Plan on a finite MDP and print Q, V* and pi*. MDP is a built-in name "
        "(robot-line, gridworld-5x5, gridworld-4x4, gambler, car-rental), random:SxAxK, "
        "a saved .npz model, or a Gymnasium toy-text id (FrozenLake-v1, CliffWalking-v1, Taxi-v4).",
    )
    p.add_argument("mdp", metavar="MDP", help="model name, .npz file, or Gymnasium id")
    p.add_argument(
        "--method",
        choices=list(METHODS),
        default=None,
        help="planner (default: vi; rvi with --criterion average)",
    )
    p.add_argument(
        "--criterion",
        choices=["discounted", "average"],
        default=None,
        help="optimality criterion: discounted (gamma) or average reward per step (pi, rvi); "
        "default: the method's own",
    )
    p.add_argument(
        "--backend",
        choices=["auto", "numpy", "numba", "ray"],
        default="auto",
        help="where value iteration sweeps; ray: on Ray actors holding blocks of rows (default: auto)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="Ray actors for --backend ray (default: one per CPU)"
    )
    p.add_argument(
        "--address", default=None, help="Ray cluster address for --backend ray (default: a local one)"
    )
    p.add_argument("--gamma", type=float, default=None, help="discount (default: the model's own)")
    p.add_argument("--tol", type=float, default=1e-6, help="accuracy of V in the sup norm (default 1e-6)")
    p.add_argument("--iterations", type=int, default=100_000, help="iteration limit (default 100000)")
    p.add_argument(
        "--show-iterates",
        type=int,
        default=None,
        metavar="N",
        help="print the first N value-iteration iterates Q^1..Q^N (default 3 for models of at most 8 states)",
    )
    p.add_argument("--decimals", type=int, default=2, help="decimals in tables (default 2)")
    p.add_argument("--seed", type=int, default=0, help="seed for random: models (default 0)")
    p.add_argument(
        "--gym-kwargs",
        default="",
        metavar="K=V,...",
        help="gymnasium.make options, e.g. map_name=8x8",
    )
    p.add_argument("--format", choices=["table", "json"], default="table", help="output format")
    p.add_argument("--plot", metavar="FILE", default=None, help="draw V and pi to an image file")
    p.add_argument("--out", metavar="FILE.npz", default=None, help="save V, Q and pi to .npz")
    p.set_defaults(run=run)


def solve(
    mdp: FiniteMDP,
    method: str,
    tol: float,
    iterations: int,
    record: bool,
    callback: Callable[[int, float], None] | None = None,
    criterion: str | None = None,
    **where: Any,
) -> Solution:
    """Run the chosen planner (see :data:`bellkit.planning.registry.PLANNERS`).

    ``where`` holds ``backend``, ``workers`` and ``address`` (value iteration on Ray).
    """
    options = {"tol": tol, "max_iterations": iterations, "record": record, "callback": callback}
    return plan(mdp, method, criterion=criterion, **options, **where)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit solve``."""
    from bellkit.mdp.registry import resolve

    check_number("--decimals", args.decimals, low=0, integer=True)
    check_output(args.out, "--out")
    check_output(args.plot, "--plot")
    if args.method is None:
        args.method = "rvi" if args.criterion == "average" else "vi"
    criterion = args.criterion or PLANNERS[args.method].criteria[0]
    if criterion not in PLANNERS[args.method].criteria:
        able = ", ".join(p.code for p in PLANNERS.values() if criterion in p.criteria)
        raise ValueError(
            f"--method {args.method} does not solve --criterion {criterion}; methods that do: {able}"
        )
    named = resolve(args.mdp, gamma=args.gamma, seed=args.seed, **parse_kwargs(args.gym_kwargs))
    mdp = named.mdp
    n_iterates = args.show_iterates
    if n_iterates is None:
        n_iterates = 3 if args.method == "vi" and mdp.n_states <= 8 else 0
    check_number("--show-iterates", n_iterates, low=0, integer=True)
    if n_iterates and args.method != "vi":
        raise ValueError("--show-iterates applies to --method vi only")
    start = time.perf_counter()
    with _progress(args.method, show_progress(args.progress)) as callback:
        sol = solve(
            mdp,
            args.method,
            args.tol,
            args.iterations,
            record=n_iterates > 0,
            callback=callback,
            criterion=criterion,
            backend=args.backend,
            workers=args.workers,
            address=args.address,
        )
    seconds = time.perf_counter() - start
    iterates = sol.history[:n_iterates] if sol.history is not None and n_iterates else None
    if args.out:
        with atomic_output(args.out) as tmp:
            _save_solution(tmp, sol)
    if args.plot:
        from bellkit.plot import plot_solution

        with atomic_output(args.plot) as tmp:
            plot_solution(mdp, sol, tmp, grid=named.grid, title=f"{named.name}: V* and pi*")
    if args.format == "json":
        emit_json(_as_json(named.name, mdp, sol, iterates, seconds))
    else:
        _print_tables(named.name, mdp, sol, iterates, args.decimals, seconds)
    if not sol.converged:
        print(
            f"warning: {args.method} stopped at the iteration limit ({args.iterations}) before "
            f"reaching tol={args.tol:g}",
            file=sys.stderr,
        )
        return 1
    return 0


@contextmanager
def _progress(method: str, show: bool) -> Iterator[Callable[[int, float], None] | None]:
    """A rich progress bar fed by the planner's callback; shown only after half a second."""
    if not show:
        yield None
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    started = time.perf_counter()
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console(stderr=True),
        transient=True,
        auto_refresh=False,
    ) as progress:
        task = progress.add_task(METHODS[method], total=None, visible=False)

        def callback(iteration: int, residual: float) -> None:
            if time.perf_counter() - started > 0.5:
                progress.update(
                    task,
                    visible=True,
                    description=f"{method}: iteration {iteration}, residual {residual:.3g}",
                )
                progress.refresh()

        yield callback


def _labels(mdp: FiniteMDP) -> tuple[list[str], list[str]]:
    return [_label(x) for x in mdp.states], [str(a) for a in mdp.actions]


def _label(x: Any) -> str:
    return ",".join(map(str, x)) if isinstance(x, tuple) else str(x)


def _print_tables(
    name: str,
    mdp: FiniteMDP,
    sol: Solution,
    iterates: np.ndarray | None,
    decimals: int,
    seconds: float,
) -> None:
    out = console()
    states, actions = _labels(mdp)
    shown = list(range(min(mdp.n_states, 30)))
    more = mdp.n_states - len(shown)
    wide = mdp.n_states <= 8  # the lecture's layout: one column per state

    def table(title: str, rows: dict[str, list[str]]) -> None:
        """``rows`` maps a row name (an action, V*, pi*) to one cell per shown state."""
        if wide:
            columns = ["", *(states[s] for s in shown)]
            body = [[key, *cells] for key, cells in rows.items()]
        else:
            columns = ["state", *rows]
            body = [[states[s], *(cells[i] for cells in rows.values())] for i, s in enumerate(shown)]
            if more:
                body.append([f"[dim]... {more} more[/dim]", *([""] * len(rows))])
        print_table(title, columns, body, left=columns[:1], edge=False, names_rows=True, out=out)

    def q_rows(Q: np.ndarray, number: Callable[[float], str]) -> dict[str, list[str]]:
        return {
            f"Q(s, {a})" if not wide else a: [number(Q[s, j]) if np.isfinite(Q[s, j]) else "-" for s in shown]
            for j, a in enumerate(actions)
        }

    discount = "average reward" if sol.criterion == "average" else f"gamma = {mdp.gamma:g}"
    out.print(f"[bold]{name}[/bold]: {mdp.n_states} states, {mdp.n_actions} actions, {discount}")
    if iterates is not None:
        for t, Q in enumerate(iterates, start=1):
            title = f"Q^{t}" + (" (initial)" if t == 1 else f" (after {t - 1} sweep{'s' if t > 2 else ''})")
            table(title, q_rows(Q, lambda x: fmt_number(x, 4)))
    rows = q_rows(sol.Q, lambda x: f"{x:.{decimals}f}") if mdp.n_actions <= 6 else {}
    average = sol.criterion == "average"
    value = "h (bias)" if average else "V*"
    rows[value] = [f"{sol.V[s]:.{decimals}f}" for s in shown]
    rows["pi*"] = ["(end)" if mdp.terminal[s] else actions[sol.policy[s]] for s in shown]
    title = ("Q, " if mdp.n_actions <= 6 else "") + (
        "h and pi* (average reward)" if average else "V* and pi*"
    )
    if average:
        out.print(
            f"gain (average reward per step) = {sol.gain:.{max(decimals, 6)}g} +/- {sol.gain_bound:.2g}"
        )
    table(title + ("" if sol.converged else " (NOT converged)"), rows)
    bound = "" if math.isnan(sol.error_bound) else f", |V - V*| <= {sol.error_bound:.2g}"
    out.print(
        f"{METHODS.get(planner_code(sol.method), sol.method)}: {sol.iterations} iterations, "
        f"stopping rule {sol.stopping_rule}{bound}, {seconds:.3f} s"
    )
    rec = record(name)
    if rec is not None and rec.notes and iterates is not None:
        out.print(f"[dim]{rec.notes}[/dim]")


def _as_json(
    name: str, mdp: FiniteMDP, sol: Solution, iterates: np.ndarray | None, seconds: float
) -> dict[str, Any]:
    def finite(a: np.ndarray) -> Any:
        return (
            [[None if not np.isfinite(x) else float(x) for x in row] for row in a]
            if a.ndim == 2
            else [None if not np.isfinite(x) else float(x) for x in a]
        )

    states, actions = _labels(mdp)
    return {
        "mdp": name,
        "n_states": mdp.n_states,
        "n_actions": mdp.n_actions,
        "gamma": mdp.gamma,
        "states": states,
        "actions": actions,
        "method": sol.method,
        "criterion": sol.criterion,
        "gain": None if math.isnan(sol.gain) else sol.gain,
        "gain_bound": None if math.isnan(sol.gain_bound) else sol.gain_bound,
        "iterations": sol.iterations,
        "converged": sol.converged,
        "stopping_rule": sol.stopping_rule,
        "error_bound": None if math.isnan(sol.error_bound) else sol.error_bound,
        "policy_gap_bound": None if math.isnan(sol.policy_gap_bound) else sol.policy_gap_bound,
        "seconds": seconds,
        "V": finite(sol.V),
        "Q": finite(sol.Q),
        "policy": [None if mdp.terminal[s] else actions[a] for s, a in enumerate(sol.policy)],
        "policy_index": sol.policy.tolist(),
        "iterates": [finite(Q) for Q in iterates] if iterates is not None else [],
    }


def _save_solution(path: str | Path, sol: Solution) -> None:
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            format=np.array("bellkit.Solution"),
            version=np.array(1),
            V=sol.V,
            Q=sol.Q,
            policy=sol.policy,
            iterations=np.array(sol.iterations),
            converged=np.array(sol.converged),
            method=np.array(sol.method),
        )
