"""Sweep benchmark: per-run overhead (local pool vs Ray), 1 -> 2 worker speed-up, vectorised seeds.

Run with ``make bench-sweep``. In one run:

1. Overhead per run for trivial runs (return at once) and 0.5 s runs (sleep), 2 workers, on the
   local process pool (its start-up included) and on a local Ray cluster started beforehand (its
   start-up reported apart): ``(wall * workers - work) / runs``.
2. CPU-bound runs (about 1 s of pure-Python arithmetic each): wall time with 1 and 2 workers, and
   the speed-up.
3. 64 seeds of tabular Q-learning on FrozenLake 8x8 (200k steps each): the vectorised path (one job,
   the compiled learner runs all 64 seeds in parallel) against one job per seed on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path


def trivial(config, seed):
    return {"v": 0.0}


def sleepy(config, seed):
    time.sleep(0.5)
    return {"v": 0.0}


def busy(config, seed):
    total, x = 0, seed % 1000
    for _ in range(config["n"]):
        x = (x * 1103515245 + 12345) % 2147483648
        total += x & 7
    return {"v": float(total)}


def timed(fn, grid, seeds, **kw) -> float:
    from bellkit.experiments import sweep

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = sweep(fn, grid, seeds=seeds, store=Path(d) / "b.sqlite", **kw)
        wall = time.perf_counter() - t0
        assert not res.failed, res.failed[0].error
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None)
    parser.add_argument("--skip", default="", help="comma-separated: overhead,scaling,vectorized")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    report: dict = {
        "machine": {"cpu": platform.processor(), "cores": os.cpu_count(), "python": platform.python_version()}
    }
    if "overhead" not in skip:
        report["overhead"] = {}
        import ray

        for backend in ("local", "ray"):
            if backend == "ray":  # start the local cluster once; its start-up is reported apart
                t0 = time.perf_counter()
                ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
                report["ray_startup_s"] = time.perf_counter() - t0
                print(f"ray: local cluster started in {report['ray_startup_s']:.2f} s", flush=True)
            for label, fn, n, work in (("trivial", trivial, 200, 0.0), ("0.5 s", sleepy, 16, 0.5)):
                walls = [timed(fn, {"c": [0]}, seeds=n, backend=backend, workers=2) for _ in range(3)]
                wall = sorted(walls)[1]
                per_run = (wall * 2 - n * work) / n
                report["overhead"][f"{backend}/{label}"] = {
                    "runs": n,
                    "wall_s": wall,
                    "overhead_ms_per_run": per_run * 1e3,
                }
                print(
                    f"{backend:5s} {label:8s}: {n} runs in {wall:.2f} s (median of 3): "
                    f"{per_run * 1e3:.1f} ms per run of overhead",
                    flush=True,
                )
            if backend == "ray":
                ray.shutdown()
    if "scaling" not in skip:
        n_iter = 4_000_000
        t1 = timed(busy, {"n": [n_iter]}, seeds=8, workers=1)
        t2 = timed(busy, {"n": [n_iter]}, seeds=8, workers=2)
        report["scaling"] = {"runs": 8, "one_worker_s": t1, "two_workers_s": t2, "speedup": t1 / t2}
        print(
            f"CPU-bound, 8 runs: 1 worker {t1:.2f} s, 2 workers {t2:.2f} s: speed-up {t1 / t2:.2f}x",
            flush=True,
        )
    if "vectorized" not in skip:
        from bellkit.experiments.tasks import TabularTask

        task = TabularTask("q_learning", "FrozenLake-v1", env_kwargs={"map_name": "8x8"})
        grid = {"steps": [200_000], "alpha": ["0.1"], "epsilon": ["0.1"]}
        timed(task, grid, seeds=2, workers=1)  # warm the numba cache
        tv = timed(task, grid, seeds=64, workers=2, vectorize=True)
        tp = timed(task, grid, seeds=64, workers=2, vectorize=False)
        report["vectorized"] = {"seeds": 64, "vectorized_s": tv, "per_process_s": tp, "ratio": tp / tv}
        print(
            f"64 Q-learning seeds: vectorised {tv:.2f} s, one job per seed on 2 workers {tp:.2f} s: "
            f"{tp / tv:.1f}x",
            flush=True,
        )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
