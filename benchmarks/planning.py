"""Planning benchmark: value iteration on random sparse MDPs, bellkit vs pymdptoolbox vs numpy.

Run with ``make bench`` (it builds ``.bench-venv`` with pymdptoolbox, which is not a bellkit
dependency). Each configuration runs in its own subprocess so that peak RSS is per solve.

For every S in 10^3..10^6 (A = 4, 10 successors, rewards U[0, 1)) and gamma in {0.99, 0.9}:

* bellkit ``value_iteration(tol=1e-6)`` (span rule + MacQueen correction): sweeps, seconds per
  sweep (the compiled kernel alone), total seconds to tolerance, peak RSS, and the ratio of a
  sweep to this machine's floor, measured in the same process: streaming the bytes a sweep must
  read (``data`` + ``indices`` + ``indptr`` + ``R``) with a parallel read kernel, and gathering
  ``V[indices]`` in the same order. The floor is the larger of the two.
* pymdptoolbox ``ValueIteration`` run for the number of sweeps K that plain value iteration from 0
  needs to be within 1e-6 of V* (its own span rule stops far earlier, with V off by up to
  ``gamma^k / (1 - gamma)``; that row is shown too). At S >= 10^5 its ``util.check`` (which forms
  dense S x S comparisons) and ``_boundIter`` (a Python loop over the S columns) are bypassed, since
  they do not finish; the sweeps themselves are pymdptoolbox's own. Where a full run would exceed
  ``--peer-budget`` seconds, its time is K times its measured per-sweep time (20 sweeps timed).
* pymdptoolbox's own construction (its validation) is timed separately and not counted in its
  solve times, just as bellkit's model validation is not counted in bellkit's.
* pymdptoolbox ``PolicyIteration`` where it fits in memory (it builds a dense S x S matrix), and a
  plain numpy loop (sup-norm rule) at small S.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

A, K_SUCC, TOL = 4, 10, 1e-6
NONE = np.zeros(0)  # no uniform part in these models


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


# ------------------------------------------------------------------------------------------ workers
def worker_bellkit(S: int, gamma: float, vstar_path: str) -> dict:
    import numba
    from numba import njit, prange

    import bellkit as bk
    from bellkit.planning._kernels import bellman_max_csr
    from bellkit.planning.bellman import masked_rewards

    t = time.perf_counter()
    mdp = bk.examples.random_mdp(S, A, K_SUCC, seed=0, gamma=gamma)
    build_s = time.perf_counter() - t
    rss_build = rss_mb()
    T = mdp.csr()
    R_flat = np.ascontiguousarray(masked_rewards(mdp).ravel())
    V = np.random.default_rng(1).random(S)
    out = np.empty(S)
    t = time.perf_counter()
    bellman_max_csr(T.indptr, T.indices, T.data, R_flat, gamma, V, mdp.terminal, A, out, NONE, 0.0)
    compile_s = time.perf_counter() - t  # cached on disk after the first run on a machine
    repeats = 20 if S <= 10**5 else 10
    sweep_s = median_time(
        lambda: bellman_max_csr(
            T.indptr, T.indices, T.data, R_flat, gamma, V, mdp.terminal, A, out, NONE, 0.0
        ),
        repeats,
    )

    @njit(parallel=True, cache=True)
    def stream(data, indices, indptr, R):  # reads exactly the bytes a sweep must read
        acc = 0.0
        for k in prange(data.size):
            acc += data[k] + indices[k]
        for k in prange(R.size):
            acc += R[k] + indptr[k]
        return acc

    @njit(parallel=True, cache=True)
    def gather(indices, V):  # reads indices and gathers V in the sweep's order
        acc = 0.0
        for k in prange(indices.size):
            acc += V[indices[k]]
        return acc

    stream(T.data, T.indices, T.indptr, R_flat)
    gather(T.indices, V)
    stream_s = median_time(lambda: stream(T.data, T.indices, T.indptr, R_flat), repeats)
    gather_s = median_time(lambda: gather(T.indices, V), repeats)
    sweep_bytes = T.data.nbytes + T.indices.nbytes + T.indptr.nbytes + R_flat.nbytes + 8 * S

    t = time.perf_counter()
    sol = bk.value_iteration(mdp, tol=TOL)
    solve_s = time.perf_counter() - t
    sup = bk.value_iteration(mdp, tol=TOL, stopping="sup")
    # Reference V*: a certified solve to 1e-11.
    ref = bk.value_iteration(mdp, tol=1e-11)
    np.save(vstar_path, ref.V)
    err = float(np.abs(sol.V - ref.V).max())
    # K: sweeps plain value iteration from 0 needs for ||V_K - V*|| <= 1e-6.
    Vk, nxt, K = np.zeros(S), np.empty(S), 0
    while np.abs(Vk - ref.V).max() > TOL:
        bellman_max_csr(T.indptr, T.indices, T.data, R_flat, gamma, Vk, mdp.terminal, A, nxt, NONE, 0.0)
        Vk, nxt = nxt, Vk
        K += 1
    return {
        "build_s": build_s,
        "compile_s": compile_s,
        "threads": numba.get_num_threads(),
        "sweep_s": sweep_s,
        "stream_s": stream_s,
        "gather_s": gather_s,
        "bandwidth_gbs": sweep_bytes / stream_s / 1e9,
        "solve_s": solve_s,
        "sweeps": sol.iterations,
        "sup_sweeps": sup.iterations,
        "error": err,
        "error_bound": sol.error_bound,
        "K_plain": K,
        "rss_build_mb": rss_build,
        "rss_peak_mb": rss_mb(),
    }


def _mdptoolbox_inputs(S: int, gamma: float):
    import scipy.sparse as sp

    import bellkit as bk

    mdp = bk.examples.random_mdp(S, A, K_SUCC, seed=0, gamma=gamma)
    T = mdp.csr()
    P = [sp.csr_matrix(T[a::A]) for a in range(A)]
    return P, np.array(mdp.R)


def worker_mdptoolbox(S: int, gamma: float, vstar_path: str, K: int, budget: float, with_pi: bool) -> dict:
    import mdptoolbox.mdp as mdpt

    P, R = _mdptoolbox_inputs(S, gamma)
    vstar = np.load(vstar_path)
    out: dict = {"bypassed": S >= 10**5}
    if S >= 10**5:
        mdpt._util.check = lambda P, R: None  # dense S x S comparisons: do not finish at this size
    mdpt.ValueIteration._boundIter = lambda self, epsilon: None  # Python loop over S columns

    # As its docs use it: epsilon = 1e-6 with its own (uncorrected) span rule.
    t = time.perf_counter()
    vi = mdpt.ValueIteration(P, R, gamma, epsilon=TOL, max_iter=10**6)
    out["build_s"] = time.perf_counter() - t  # its own validation (util.check), not counted below
    t = time.perf_counter()
    vi.run()
    out["own_rule_s"] = time.perf_counter() - t
    out["own_rule_sweeps"] = vi.iter
    out["own_rule_error"] = float(np.abs(np.array(vi.V) - vstar).max())

    # To the same accuracy as bellkit: K sweeps (epsilon so small its span rule cannot fire first).
    vi = mdpt.ValueIteration(P, R, gamma, epsilon=1e-300, max_iter=20)
    t = time.perf_counter()
    vi.run()
    per_sweep = (time.perf_counter() - t) / vi.iter
    out["sweep_s"] = per_sweep
    if per_sweep * K <= budget:
        vi = mdpt.ValueIteration(P, R, gamma, epsilon=1e-300, max_iter=K)
        t = time.perf_counter()
        vi.run()
        out["to_tol_s"] = time.perf_counter() - t
        out["to_tol_error"] = float(np.abs(np.array(vi.V) - vstar).max())
        out["extrapolated"] = False
    else:
        out["to_tol_s"] = per_sweep * K
        out["to_tol_error"] = None
        out["extrapolated"] = True
    if with_pi:
        pi = mdpt.PolicyIteration(P, R, gamma, max_iter=1000)
        t = time.perf_counter()
        pi.run()
        out["pi_s"] = time.perf_counter() - t
        out["pi_error"] = float(np.abs(np.array(pi.V) - vstar).max())
    out["rss_peak_mb"] = rss_mb()
    return out


def worker_numpy(S: int, gamma: float, vstar_path: str) -> dict:
    import bellkit as bk

    mdp = bk.examples.random_mdp(S, A, K_SUCC, seed=0, gamma=gamma)
    T, R = mdp.csr(), np.array(mdp.R)
    vstar = np.load(vstar_path)
    t = time.perf_counter()
    V = np.zeros(S)
    sweeps = 0
    while True:  # the loop people write: sup-norm rule, ||V' - V|| < tol (1 - gamma) / gamma
        V_new = (R + gamma * (T @ V).reshape(S, A)).max(axis=1)
        sweeps += 1
        if np.abs(V_new - V).max() < TOL * (1 - gamma) / gamma:
            V = V_new
            break
        V = V_new
    return {"to_tol_s": time.perf_counter() - t, "sweeps": sweeps, "error": float(np.abs(V - vstar).max())}


def worker_bellkit_pi(S: int, gamma: float, vstar_path: str) -> dict:
    import bellkit as bk

    mdp = bk.examples.random_mdp(S, A, K_SUCC, seed=0, gamma=gamma)
    t = time.perf_counter()
    sol = bk.policy_iteration(mdp)
    return {"pi_s": time.perf_counter() - t, "error": float(np.abs(sol.V - np.load(vstar_path)).max())}


# ------------------------------------------------------------------------------------------ driver
def run_worker(*args: str) -> dict:
    proc = subprocess.run(
        [sys.executable, __file__, "--worker", *args], capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        return {"failed": proc.stderr.strip().splitlines()[-1] if proc.stderr else f"exit {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def startup_time() -> float:
    """Wall time of ``bellkit solve robot-line`` including interpreter start (median of 5)."""
    bellkit = str(Path(sys.executable).with_name("bellkit"))
    cmd = (
        [bellkit, "solve", "robot-line"]
        if Path(bellkit).exists()
        else [sys.executable, "-m", "bellkit.cli.main", "solve", "robot-line"]
    )
    return median_time(lambda: subprocess.run(cmd, capture_output=True, check=True), 5)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,10000,100000,1000000")
    parser.add_argument("--gammas", default="0.99,0.9")
    parser.add_argument("--peer-budget", type=float, default=240.0, help="max seconds for one full peer run")
    parser.add_argument(
        "--pi-max", type=int, default=10_000, help="largest S for pymdptoolbox PolicyIteration"
    )
    parser.add_argument("--numpy-max", type=int, default=100_000)
    parser.add_argument("--json", default=None, help="also write the raw figures here")
    parser.add_argument(
        "--suite",
        choices=["random", "grid", "grid-rerun", "mdpsolver", "big", "ray"],
        default="random",
        help="random: the table above; the others: see benchmarks/planning_scale.py",
    )
    parser.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.suite != "random" and not args.worker:
        from rich.console import Console

        sys.path.insert(0, str(Path(__file__).parent))
        import planning_scale

        console = Console(width=250)
        where = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
        console.print(
            f"[bold]planning benchmark, suite {args.suite}[/bold] on {where}, "
            f"Python {platform.python_version()}"
        )
        result = planning_scale.SUITES[args.suite](console)
        if args.json:
            Path(args.json).write_text(json.dumps(result, indent=1))
        return
    if args.worker:
        kind, S, gamma, vpath, *rest = args.worker
        S, gamma = int(S), float(gamma)
        if kind == "bellkit":
            result = worker_bellkit(S, gamma, vpath)
        elif kind == "mdptoolbox":
            result = worker_mdptoolbox(S, gamma, vpath, int(rest[0]), float(rest[1]), rest[2] == "1")
        elif kind == "numpy":
            result = worker_numpy(S, gamma, vpath)
        else:
            result = worker_bellkit_pi(S, gamma, vpath)
        print(json.dumps(result))
        return

    from rich.console import Console
    from rich.table import Table

    console = Console(width=250)
    rows = []
    cpu = platform.processor() or platform.machine()
    machine = f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
    console.print(f"[bold]planning benchmark[/bold] on {machine}")
    start_s = startup_time()
    console.print(
        f"bellkit solve robot-line, wall time incl. interpreter start (median of 5): {start_s:.3f} s"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for gamma in map(float, args.gammas.split(",")):
            for S in map(int, args.sizes.split(",")):
                vpath = os.path.join(tmp, f"v_{S}_{gamma}.npy")
                console.print(f"S = {S:,}, gamma = {gamma} ...", end=" ")
                bk = run_worker("bellkit", str(S), str(gamma), vpath)
                if "failed" in bk:
                    console.print(f"bellkit failed: {bk['failed']}")
                    continue
                peer = run_worker(
                    "mdptoolbox",
                    str(S),
                    str(gamma),
                    vpath,
                    str(bk["K_plain"]),
                    str(args.peer_budget),
                    "1" if args.pi_max >= S else "0",
                )
                npy = run_worker("numpy", str(S), str(gamma), vpath) if args.numpy_max >= S else {}
                bkpi = run_worker("bellkit_pi", str(S), str(gamma), vpath) if args.pi_max >= S else {}
                rows.append(
                    {
                        "S": S,
                        "gamma": gamma,
                        "bellkit": bk,
                        "mdptoolbox": peer,
                        "numpy": npy,
                        "bellkit_pi": bkpi,
                    }
                )
                console.print("done")
    table = Table(title="Value iteration to ||V - V*|| <= 1e-6 (A = 4, 10 successors)")
    for col in (
        "S",
        "gamma",
        "bellkit sweeps (span/sup)",
        "s/sweep",
        "floor s (stream, gather)",
        "sweep/floor",
        "bellkit total s",
        "err",
        "peak RSS MB",
        "plain-VI K",
        "mdptoolbox s/sweep",
        "mdptoolbox to 1e-6 s",
        "ratio",
        "numpy loop s",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        b, p, n = r["bellkit"], r["mdptoolbox"], r["numpy"]
        floor = max(b["stream_s"], b["gather_s"])
        peer_t = p.get("to_tol_s")
        table.add_row(
            f"{r['S']:,}",
            f"{r['gamma']}",
            f"{b['sweeps']}/{b['sup_sweeps']}",
            f"{b['sweep_s']:.4f}",
            f"{floor:.4f} ({b['stream_s']:.4f}, {b['gather_s']:.4f})",
            f"{b['sweep_s'] / floor:.2f}",
            f"{b['solve_s']:.3f}",
            f"{b['error']:.1e}",
            f"{b['rss_peak_mb']:.0f}",
            str(b["K_plain"]),
            f"{p['sweep_s']:.4f}" if "sweep_s" in p else p.get("failed", "-"),
            (f"{peer_t:.1f}" + (" (extrap.)" if p.get("extrapolated") else "")) if peer_t else "-",
            f"{peer_t / b['solve_s']:.0f}x" if peer_t else "-",
            f"{n['to_tol_s']:.2f}" if n else "-",
        )
    console.print(table)
    extra = Table(title="Peers as documented, and policy iteration")
    for col in (
        "S",
        "gamma",
        "mdptoolbox own rule: sweeps, s, |V - V*|",
        "mdptoolbox PI s (err)",
        "bellkit PI s (err)",
    ):
        extra.add_column(col, justify="right")
    for r in rows:
        p, q = r["mdptoolbox"], r["bellkit_pi"]
        extra.add_row(
            f"{r['S']:,}",
            f"{r['gamma']}",
            f"{p['own_rule_sweeps']}, {p['own_rule_s']:.2f}, {p['own_rule_error']:.2g}"
            if "own_rule_s" in p
            else "-",
            f"{p['pi_s']:.2f} ({p['pi_error']:.1e})" if "pi_s" in p else "dense S x S: not run",
            f"{q['pi_s']:.2f} ({q['error']:.1e})" if q else "-",
        )
    console.print(extra)
    if rows:
        b = rows[0]["bellkit"]
        console.print(
            f"numba threads: {b['threads']}; measured read bandwidth {b['bandwidth_gbs']:.1f} GB/s "
            f"(S = {rows[0]['S']:,})"
        )
    if args.json:
        Path(args.json).write_text(
            json.dumps({"machine": machine, "startup_s": start_s, "rows": rows}, indent=1)
        )


if __name__ == "__main__":
    main()
