"""Planning at scale: the suites of ``benchmarks/planning.py --suite grid|mdpsolver|big|ray``.

* ``grid``: the slowly mixing N x N grid (``bk.examples.slow_grid``: 4 moves, 0.9 intended /
  0.1 stay, -1 per step, absorbing goal in a corner) for N in 100, 200, 300, 1000 and gamma in
  0.99, 0.999, 0.9999: bellkit's value iteration, modified PI, policy iteration and inexact PI,
  against mdpsolver (C++, parallel; VI / MPI / PI) and QuantEcon's ``DiscreteDP`` (VI / MPI / PI
  on its sparse state-action formulation). Peers get the goal as an absorbing, reward-0 state (the
  same values). Every run has a time budget; a run over it is reported as such.
* ``mdpsolver``: mdpsolver's own README protocol (5 actions, 20 successors, exponential weights,
  N(0, 1) rewards, discount 0.9, its tolerance 1e-3, modified policy iteration), bellkit's VI and
  MPI on the same model, at the protocol's tolerance and at 1e-6.
* ``big``: ``random_mdp(10**7, 4, 10)`` generated and solved to 1e-6 in one process: seconds and
  peak RSS.
* ``ray``: ``ShardedMDP.random(S, 4, 10)`` value iteration on a local Ray cluster with 1 and 2
  workers, against the local compiled sweep: seconds per sweep, bytes broadcast per sweep and each
  worker's rate (stored probabilities per second), the figures the 10^9-state estimate rests on.

Accuracy is compared where it is certified: every row shows the solver's error against a
reference ``V*`` (bellkit's policy iteration, exact up to round-off, or a 1e-9 value iteration).
Each measurement runs in its own subprocess.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time

import numpy as np

BUDGET_S = 30.0


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class OverBudgetError(Exception):
    """Raised by a callback once a run has used up its time budget."""


def _budgeted(budget: float):
    start = time.perf_counter()

    def callback(k: int, residual: float) -> None:
        if time.perf_counter() - start > budget:
            raise OverBudgetError(k)

    return callback


# ------------------------------------------------------------------------------------------ models
def grid_arrays(n: int, gamma: float):
    """The slow grid with its goal as an absorbing, reward-0 state (for peers without terminal states)."""
    import scipy.sparse as sp

    import bellkit as bk

    mdp = bk.examples.slow_grid(n, gamma)
    S, A = mdp.n_states, mdp.n_actions
    T = sp.lil_array(mdp.csr())
    goal = S - 1
    for a in range(A):
        T[goal * A + a, :] = 0.0
        T[goal * A + a, goal] = 1.0
    R = np.array(mdp.R)
    R[goal] = 0.0
    return mdp, sp.csr_array(T), R


def protocol_model(S: int, seed: int = 0):
    """mdpsolver's README protocol: 5 actions, 20 successors, exponential weights, N(0, 1) rewards."""
    import bellkit as bk

    base = bk.examples.random_mdp(S, 5, 20, seed=seed, gamma=0.9)
    R = np.random.default_rng(seed + 1).normal(size=(S, 5))
    return base.replace(R=R)


def mdpsolver_rows(T, S: int, A: int) -> dict:
    """mdpsolver 0.10's sparse input: per state and action, the lists of probabilities and of columns."""

    def row(s: int, a: int) -> slice:
        return slice(T.indptr[s * A + a], T.indptr[s * A + a + 1])

    return {
        "tranMatProbs": [[T.data[row(s, a)].tolist() for a in range(A)] for s in range(S)],
        "tranMatColumns": [[T.indices[row(s, a)].tolist() for a in range(A)] for s in range(S)],
    }


# ------------------------------------------------------------------------------------------ workers
def worker_bellkit_grid(n: int, gamma: float, budget: float) -> dict:
    import bellkit as bk

    warm = bk.examples.slow_grid(20, gamma)  # load every compiled kernel before the clock starts
    bk.policy_iteration(warm)
    for backend in ("numpy", "numba"):
        bk.value_iteration(warm, backend=backend)
    bk.modified_policy_iteration(bk.examples.slow_grid(200, gamma), max_iterations=2)  # its compiled sweeper
    mdp = bk.examples.slow_grid(n, gamma)
    out: dict = {}
    ref = None
    for name, run in (
        ("vi", lambda cb: bk.value_iteration(mdp, tol=1e-6, callback=cb)),
        ("mpi", lambda cb: bk.modified_policy_iteration(mdp, tol=1e-6, callback=cb)),
        ("pi", lambda cb: bk.policy_iteration(mdp, callback=cb)),
        ("ipi", lambda cb: bk.inexact_policy_iteration(mdp, tol=1e-6, callback=cb)),
    ):
        t = time.perf_counter()
        try:
            sol = run(_budgeted(budget))
        except OverBudgetError as stop:
            out[name] = {"over_budget": budget, "iterations_done": int(stop.args[0])}
            continue
        out[name] = {"s": time.perf_counter() - t, "iterations": sol.iterations, "bound": sol.error_bound}
        if name == "pi":
            ref = sol.V
        out[name]["V"] = sol.V
    if ref is None:  # policy iteration over budget: the best certified answer that finished
        done = [out[m] for m in ("ipi", "mpi", "vi") if "V" in out[m]]
        ref = done[0]["V"] if done else None
        out["reference"] = "certified within its bound (PI over budget)" if done else "none"
    for name in ("vi", "mpi", "pi", "ipi"):
        V = out[name].pop("V", None)
        if V is not None and ref is not None:
            out[name]["error"] = float(np.abs(V - ref).max())
    if ref is not None:
        np.save(f"/tmp/bellkit-grid-{n}-{gamma}.npy", ref)
    return out


def worker_mdpsolver_grid(n: int, gamma: float, algorithm: str, tolerance: float) -> dict:
    import mdpsolver

    mdp, T, R = grid_arrays(n, gamma)
    model = mdpsolver.model()
    model.mdp(discount=gamma, rewards=R.tolist(), **mdpsolver_rows(T, mdp.n_states, mdp.n_actions))
    t = time.perf_counter()
    model.solve(algorithm=algorithm, tolerance=tolerance, parallel=True)
    wall = time.perf_counter() - t
    V = np.array(model.getValueVector())
    ref = np.load(f"/tmp/bellkit-grid-{n}-{gamma}.npy")
    return {"s": model.getRuntime() / 1000.0, "wall_s": wall, "error": float(np.abs(V - ref).max())}


def worker_quantecon_grid(n: int, gamma: float, method: str) -> dict:
    import quantecon as qe

    def model(n: int):
        mdp, T, R = grid_arrays(n, gamma)
        S, A = mdp.n_states, mdp.n_actions
        return qe.markov.DiscreteDP(R.ravel(), T, gamma, np.repeat(np.arange(S), A), np.tile(np.arange(A), S))

    model(10).solve(method=method, epsilon=2e-6, max_iter=50)  # its numba functions compile here, untimed
    ddp = model(n)
    t = time.perf_counter()
    # Its value iteration stops once ||v' - v|| < epsilon (1 - beta) / (2 beta): |v - v*| <= epsilon / 2.
    # Its policy iteration takes a plain argmax, so on a grid's tied actions it can cycle among equally
    # good policies for ever: it is given 4 N + 100 steps (bellkit's needs about 2 N) and reported
    # as not stable when it uses them all.
    max_iter = 4 * n + 100 if method == "policy_iteration" else 10**6
    res = ddp.solve(method=method, epsilon=2e-6, max_iter=max_iter)
    wall = time.perf_counter() - t
    ref = np.load(f"/tmp/bellkit-grid-{n}-{gamma}.npy")
    out = {"s": wall, "iterations": int(res.num_iter), "error": float(np.abs(res.v - ref).max())}
    out["stable"] = bool(res.num_iter < max_iter)
    return out


def worker_protocol(S: int, tol: float, who: str) -> dict:
    if who == "bellkit":
        import bellkit as bk

        bk.value_iteration(protocol_model(2000))  # load the compiled kernels
        mdp = protocol_model(S)
        ref = bk.value_iteration(mdp, tol=1e-10).V
        np.save(f"/tmp/bellkit-protocol-{S}.npy", ref)
        out = {}
        for name, fn in (("vi", bk.value_iteration), ("mpi", bk.modified_policy_iteration)):
            t = time.perf_counter()
            sol = fn(mdp, tol=tol)
            out[name] = {
                "s": time.perf_counter() - t,
                "error": float(np.abs(sol.V - ref).max()),
                "bound": sol.error_bound,
            }
        out["rss_mb"] = rss_mb()
        return out
    import mdpsolver

    mdp = protocol_model(S)
    model = mdpsolver.model()
    model.mdp(discount=0.9, rewards=np.asarray(mdp.R).tolist(), **mdpsolver_rows(mdp.csr(), S, 5))
    t = time.perf_counter()
    model.solve(algorithm="mpi", tolerance=tol, parallel=True)
    wall = time.perf_counter() - t
    V = np.array(model.getValueVector())
    ref = np.load(f"/tmp/bellkit-protocol-{S}.npy")
    return {"mpi": {"s": model.getRuntime() / 1000.0, "wall_s": wall, "error": float(np.abs(V - ref).max())}}


def worker_big(S: int) -> dict:
    import bellkit as bk

    t = time.perf_counter()
    mdp = bk.examples.random_mdp(S, 4, 10, seed=0, gamma=0.9)
    gen = time.perf_counter() - t
    rss_gen = rss_mb()
    t = time.perf_counter()
    sol = bk.value_iteration(mdp, tol=1e-6)
    solve = time.perf_counter() - t
    return {
        "generate_s": gen,
        "solve_s": solve,
        "total_s": gen + solve,
        "sweeps": sol.iterations,
        "bound": sol.error_bound,
        "rss_after_generate_mb": rss_gen,
        "rss_peak_mb": rss_mb(),
        "model_mb": (mdp.T.data.nbytes + mdp.T.indices.nbytes + mdp.T.indptr.nbytes + mdp.R.nbytes) / 2**20,
    }


def worker_ray(S: int) -> dict:
    import ray

    import bellkit as bk
    from bellkit.planning import ShardedMDP

    sharded = ShardedMDP.random(S, 4, 10, seed=0, gamma=0.9, blocks=4)
    local_mdp = sharded.gather()
    bk.value_iteration(bk.examples.random_mdp(10**5, 4, 10, seed=0))
    ts = [time.perf_counter()]
    local = bk.value_iteration(local_mdp, tol=1e-6, callback=lambda t, r: ts.append(time.perf_counter()))
    out: dict = {"local": {"sweep_s": float(np.median(np.diff(ts))), "sweeps": local.iterations}}
    nnz = local_mdp.nnz
    del local_mdp
    for workers in (1, 2):
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        try:
            t0 = time.perf_counter()
            ts: list[float] = []
            sol = bk.value_iteration(
                sharded,
                tol=1e-6,
                workers=workers,
                callback=lambda t, r, ts=ts: ts.append(time.perf_counter()),
            )
            total = time.perf_counter() - t0
        finally:
            ray.shutdown()
        sweep = float(np.median(np.diff(ts)))
        out[f"ray{workers}"] = {
            "sweep_s": sweep,
            "total_s": total,
            "sweeps": sol.iterations,
            "max_diff_to_local": float(np.abs(sol.V - local.V).max()),
            "same_policy": bool((sol.policy == local.policy).all()),
            "nnz_per_s_per_worker": nnz / sweep / workers,
            "broadcast_mb_per_sweep": 8 * S / 2**20,
        }
    return out


# ------------------------------------------------------------------------------------------ drivers
def suite_grid(console, sizes=(100, 200, 300, 1000), gammas=(0.99, 0.999, 0.9999), budget=BUDGET_S) -> list:

    rows = []
    for n in sizes:
        for gamma in gammas:
            console.print(f"grid N = {n}, gamma = {gamma} ...", end=" ")
            row: dict = {
                "N": n,
                "gamma": gamma,
                "bellkit": run("bellkit_grid", n, gamma, budget, timeout=6 * budget),
            }
            for algo in ("vi", "mpi", "pi"):
                got = {}
                for tol in (1e-6, 1e-7, 1e-8):
                    got = run(
                        "mdpsolver_grid", n, gamma, algo, tol, timeout=budget + 60
                    )  # + building its lists
                    got["tolerance"] = tol
                    if "error" not in got or got["error"] <= 1e-6:
                        break
                row[f"mdpsolver_{algo}"] = got
            for method, code in (
                ("value_iteration", "vi"),
                ("modified_policy_iteration", "mpi"),
                ("policy_iteration", "pi"),
            ):
                row[f"quantecon_{code}"] = run("quantecon_grid", n, gamma, method, timeout=budget + 10)
            rows.append(row)
            console.print("done")
    _grid_table(console, rows, budget)
    return rows


def _grid_table(console, rows: list, budget: float) -> None:
    from rich.table import Table

    table = Table(
        title="Slow grid (4 moves, 0.9 / 0.1 stay, -1 per step), seconds to |V - V*| <= 1e-6; "
        f"budget {budget:.0f} s"
    )
    columns = ["N", "gamma", "bk VI", "bk MPI", "bk PI", "bk iPI"]
    columns += [
        "mdpsolver VI",
        "mdpsolver MPI",
        "mdpsolver PI",
        "QuantEcon VI",
        "QuantEcon MPI",
        "QuantEcon PI",
    ]
    for col in [*columns, "best peer / best bellkit"]:
        table.add_column(col, justify="right")
    for r in rows:
        b = r["bellkit"]
        cells, best_bk, best_peer = [], np.inf, np.inf
        for name in ("vi", "mpi", "pi", "ipi"):
            c = b.get(name, {})
            cells.append(_cell(c))
            if "s" in c and c.get("error", 1) <= 1.01e-6:
                best_bk = min(best_bk, c["s"])
        for key in (
            "mdpsolver_vi",
            "mdpsolver_mpi",
            "mdpsolver_pi",
            "quantecon_vi",
            "quantecon_mpi",
            "quantecon_pi",
        ):
            c = r[key]
            cells.append(_cell(c))
            if "s" in c and c.get("error", 1) <= 1.01e-6:
                best_peer = min(best_peer, c["s"])
        ratio = f"{best_peer / best_bk:.1f}x" if np.isfinite(best_peer) and np.isfinite(best_bk) else "-"
        table.add_row(str(r["N"]), str(r["gamma"]), *cells, ratio)
    console.print(table)
    console.print(
        "cells: seconds (error vs V*); '>B s' = over the budget; mdpsolver's own runtime (getRuntime)"
    )


def suite_grid_rerun(console, path="benchmarks/results/planning-grid.json", budget=BUDGET_S) -> list:
    """bellkit and QuantEcon again with every JIT warmed up first (mdpsolver's rows kept: it has none)."""
    with open(path) as fh:
        rows = json.load(fh)
    for row in rows:
        if row["N"] > 300:
            continue
        n, gamma = row["N"], row["gamma"]
        console.print(f"grid N = {n}, gamma = {gamma} (bellkit, QuantEcon warmed) ...", end=" ")
        row["bellkit"] = run("bellkit_grid", n, gamma, budget, timeout=6 * budget)
        for method, code in (
            ("value_iteration", "vi"),
            ("modified_policy_iteration", "mpi"),
            ("policy_iteration", "pi"),
        ):
            row[f"quantecon_{code}"] = run("quantecon_grid", n, gamma, method, timeout=budget + 10)
        console.print("done")
    _grid_table(console, rows, budget)
    return rows


def _cell(c: dict) -> str:
    if "s" in c:
        err = c.get("error")
        text = f"{c['s']:.2f} ({err:.0e})" if err is not None else f"{c['s']:.2f}"
        return text + (" never stable" if c.get("stable") is False else "")
    if "over_budget" in c:
        return f">{c['over_budget']:.0f} s"
    return c.get("failed", "-")[:40]


def suite_mdpsolver(console, sizes=(10**4, 10**5)) -> list:
    from rich.table import Table

    rows = []
    for S in sizes:
        for tol in (1e-3, 1e-6):
            console.print(f"mdpsolver protocol S = {S:,}, tol = {tol:g} ...", end=" ")
            bk = run("protocol", S, tol, "bellkit")
            peer = run("protocol", S, tol, "mdpsolver", timeout=BUDGET_S * 5)
            rows.append({"S": S, "tol": tol, "bellkit": bk, "mdpsolver": peer})
            console.print("done")
    table = Table(
        title="mdpsolver's README protocol (5 actions, 20 successors, exp weights, N(0,1) rewards, gamma 0.9)"
    )
    for col in ("S", "tol", "bellkit VI s (err)", "bellkit MPI s (err)", "mdpsolver MPI s (err)", "ratio"):
        table.add_column(col, justify="right")
    for r in rows:
        b, p = r["bellkit"], r["mdpsolver"]
        best = min(b["vi"]["s"], b["mpi"]["s"]) if "vi" in b else np.nan
        pm = p.get("mpi", p)
        table.add_row(
            f"{r['S']:,}", f"{r['tol']:g}", _cell(b.get("vi", b)), _cell(b.get("mpi", b)), _cell(pm),
            f"{pm['s'] / best:.1f}x" if "s" in pm else "-",
        )  # fmt: skip
    console.print(table)
    return rows


def suite_big(console, S=10**7) -> dict:
    console.print(f"random_mdp({S:,}, 4, 10) generated and solved to 1e-6 in one process ...")
    out = run("big", S)
    console.print(json.dumps(out, indent=1))
    return out


def suite_ray(console, S=10**6) -> dict:
    console.print(f"ShardedMDP.random({S:,}, 4, 10) value iteration, local vs Ray 1 and 2 workers ...")
    out = run("ray", S)
    console.print(json.dumps(out, indent=1))
    return out


SUITES = {
    "grid": suite_grid,
    "grid-rerun": suite_grid_rerun,
    "mdpsolver": suite_mdpsolver,
    "big": suite_big,
    "ray": suite_ray,
}


WORKERS = {
    "bellkit_grid": lambda a: worker_bellkit_grid(int(a[0]), float(a[1]), float(a[2])),
    "mdpsolver_grid": lambda a: worker_mdpsolver_grid(int(a[0]), float(a[1]), a[2], float(a[3])),
    "quantecon_grid": lambda a: worker_quantecon_grid(int(a[0]), float(a[1]), a[2]),
    "protocol": lambda a: worker_protocol(int(a[0]), float(a[1]), a[2]),
    "big": lambda a: worker_big(int(a[0])),
    "ray": lambda a: worker_ray(int(a[0])),
}


def run(kind: str, *args: object, timeout: float | None = None) -> dict:
    """One worker in a fresh process (its own peak RSS, no state shared)."""
    cmd = [sys.executable, __file__, kind, *map(str, args)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return {"over_budget": timeout}
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines()
        return {"failed": lines[-1] if lines else f"exit {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    print(json.dumps(WORKERS[sys.argv[1]](sys.argv[2:])))
