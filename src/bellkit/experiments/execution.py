"""How a sweep's runs execute: a job (a configuration and its seeds) with retries, on a pool or Ray."""

from __future__ import annotations

import contextlib
import os
import platform
import shutil
import socket
import tempfile
import time
import traceback
from collections import deque
from collections.abc import Mapping
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from bellkit.experiments.sweep import _Claims


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on."""
    from bellkit._version import __version__

    out = {"python": platform.python_version(), "numpy": np.__version__, "bellkit": __version__}
    for name in ("scipy", "numba", "gymnasium", "jax"):
        mod = __import__("sys").modules.get(name)
        if mod is not None:
            out[name] = str(getattr(mod, "__version__", "?"))
    return out


@dataclass(frozen=True)
class Job:
    """One unit of work: one configuration and one or more of its seeds."""

    config: dict[str, Any]
    seeds: tuple[int, ...]
    seed_indices: tuple[int, ...]
    keys: tuple[str, ...]
    vector: bool = False
    attempts: int = 1

    def again(self) -> Job:
        """The same job, one attempt later."""
        return Job(self.config, self.seeds, self.seed_indices, self.keys, self.vector, self.attempts + 1)


def _clean_output(out: Any) -> tuple[dict[str, float], dict[str, list[float]]]:
    if not isinstance(out, Mapping):
        raise TypeError(f"a run function must return a mapping of metrics, got {type(out).__name__}")
    metrics: dict[str, float] = {}
    curves: dict[str, list[float]] = {}
    for name, value in out.items():
        if name == "curves":
            if not isinstance(value, Mapping):
                raise TypeError(f"'curves' must map names to sequences, got {type(value).__name__}")
            curves = {
                str(k): [float(x) for x in np.asarray(v, dtype=np.float64).ravel()] for k, v in value.items()
            }
        else:
            try:
                metrics[str(name)] = float(value)
            except (TypeError, ValueError) as exc:
                raise TypeError(f"metric {name!r} must be a number, got {value!r}") from exc
    return metrics, curves


def execute(fn: Any, job: Job, retries: int, marker: str | None = None) -> list[dict[str, Any]]:
    """Run a job in the current process; exceptions are retried, then reported, never raised.

    ``marker``, when given, is a file that exists while the job runs: if the worker dies, the file
    stays, which tells the sweep which jobs were interrupted (and so get an attempt counted).

    Returns one plain dict per seed (``status``, ``metrics``, ``curves``, ``error``, timings).
    """
    if marker is None:
        return _execute(fn, job, retries)
    Path(marker).touch()
    out = _execute(fn, job, retries)
    Path(marker).unlink(missing_ok=True)
    return out


def _execute(fn: Any, job: Job, retries: int) -> list[dict[str, Any]]:
    worker = f"{socket.gethostname()}:{os.getpid()}"
    attempt = 0
    while True:
        attempt += 1
        started = time.time()
        try:
            if job.vector:
                outs = list(fn.run_seeds(dict(job.config), list(job.seeds)))
                if len(outs) != len(job.seeds):
                    raise ValueError(f"run_seeds returned {len(outs)} results for {len(job.seeds)} seeds")
            else:
                outs = [fn(dict(job.config), job.seeds[0])]
            cleaned = [_clean_output(o) for o in outs]
            finished = time.time()
            per = (finished - started) / len(job.seeds)
            return [
                {
                    "status": "ok",
                    "metrics": m,
                    "curves": c,
                    "error": "",
                    "started": started,
                    "finished": finished,
                    "duration_s": per,
                    "attempts": job.attempts + attempt - 1,
                    "worker": worker,
                }
                for m, c in cleaned
            ]
        except Exception:
            if attempt <= retries:
                continue
            finished = time.time()
            return [
                {
                    "status": "failed",
                    "metrics": {},
                    "curves": {},
                    "error": traceback.format_exc(),
                    "started": started,
                    "finished": finished,
                    "duration_s": finished - started,
                    "attempts": job.attempts + attempt - 1,
                    "worker": worker,
                }
                for _ in job.seeds
            ]


def _crashed(job: Job, message: str) -> list[dict[str, Any]]:
    now = time.time()
    return [
        {
            "status": "failed",
            "metrics": {},
            "curves": {},
            "error": message,
            "started": now,
            "finished": now,
            "duration_s": 0.0,
            "attempts": job.attempts,
            "worker": "",
        }
        for _ in job.seeds
    ]


class _Progress:
    def __init__(self, show: bool, total: int, label: str) -> None:
        self._bar: Any = None
        if show:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

            from bellkit._progress import progress_bar

            self._bar = progress_bar(
                TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn()
            )
            self._task = self._bar.add_task(label, total=total)
            self._bar.start()

    def advance(self, n: int) -> None:
        if self._bar is not None:
            self._bar.advance(self._task, n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def _run_local(
    fn: Any,
    jobs: list[Job],
    claims: _Claims,
    max_retries: int,
    workers: int | None,
    executor: Executor | None,
    progress: bool,
) -> None:
    bar = _Progress(progress, sum(len(j.seeds) for j in jobs), f"sweep {claims.name}")
    queue = deque(jobs)
    window = 2 * (workers or os.cpu_count() or 1)  # jobs claimed ahead of the workers
    markers = Path(tempfile.mkdtemp(prefix="bellkit-sweep-"))
    own = executor is None
    pool: Executor | None = None
    try:
        while queue:
            pool = executor if executor is not None else _process_pool(workers)
            broken = False
            inflight: dict[Future[list[dict[str, Any]]], Job] = {}
            while queue or inflight:
                while queue and not broken and len(inflight) < window:
                    job = claims.take(queue.popleft())
                    if job is None:
                        bar.advance(0)
                        continue
                    marker = str(markers / job.keys[0])
                    inflight[pool.submit(execute, fn, job, max_retries, marker)] = job
                if not inflight:
                    break
                done, _ = wait(inflight, timeout=5.0, return_when=FIRST_COMPLETED)
                claims.renew()
                for fut in done:
                    job = inflight.pop(fut)
                    try:
                        outcomes = fut.result()
                    except BrokenProcessPool:
                        # A worker died (killed, out of memory) and took the pool down. Jobs that were
                        # running (their marker is left) count an attempt; the others simply go again.
                        broken = True
                        marker_path = markers / job.keys[0]
                        if not marker_path.exists():
                            queue.appendleft(job)
                            continue
                        marker_path.unlink()
                        if job.attempts <= max_retries:
                            queue.appendleft(job.again())
                            continue
                        outcomes = _crashed(
                            job, "the worker process died (BrokenProcessPool) on every attempt"
                        )
                    claims.commit(job, outcomes)
                    bar.advance(len(job.seeds))
                if broken and not inflight:
                    break  # a new pool for what is left
            if own:
                pool.shutdown(wait=True, cancel_futures=True)
                pool = None
    except BaseException:
        if own and pool is not None:
            # Ctrl-C (or an error) ends the sweep now: a worker deep in a compiled kernel would hold
            # the exit until its run is done, and Python joins the pool's processes at exit. The
            # runs in flight are not committed; --resume runs them again.
            _stop_workers(pool)
        raise
    finally:
        if own and pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        bar.close()
        shutil.rmtree(markers, ignore_errors=True)


def _watch_parent(parent: int) -> None:
    """Pool initializer: exit this worker as soon as the sweep's process is gone (even after kill -9)."""
    import threading

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="bellkit-parent-watch", daemon=True).start()


def _stop_workers(pool: Executor) -> None:
    """Terminate a process pool's workers at once (``ProcessPoolExecutor`` has no public way on 3.11)."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        with contextlib.suppress(Exception):
            process.terminate()
    for process in list(processes.values()):
        with contextlib.suppress(Exception):
            process.join(timeout=1.0)


def _process_pool(workers: int | None) -> ProcessPoolExecutor:
    import multiprocessing

    # spawn: fresh interpreters (no inherited JAX or numba threads, no forked locks)
    return ProcessPoolExecutor(
        max_workers=workers or os.cpu_count() or 1,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )


def _run_ray(
    fn: Any,
    jobs: list[Job],
    claims: _Claims,
    max_retries: int,
    workers: int | None,
    address: str | None,
    progress: bool,
) -> None:
    from bellkit._ray import ray_session

    with ray_session(address, workers) as ray:
        _sweep_on_ray(ray, fn, jobs, claims, max_retries, progress)


def _sweep_on_ray(
    ray: Any, fn: Any, jobs: list[Job], claims: _Claims, max_retries: int, progress: bool
) -> None:
    bar = _Progress(progress, sum(len(j.seeds) for j in jobs), f"sweep {claims.name} (ray)")
    try:
        remote = ray.remote(max_retries=max_retries, retry_exceptions=False)(_ray_task)
        owned = [j for j in (claims.take(job) for job in jobs) if j is not None]
        refs = {remote.remote(fn, job, max_retries): job for job in owned}
        waiting = list(refs)
        while waiting:
            done, waiting = ray.wait(waiting, num_returns=1, timeout=5.0)
            claims.renew()
            if not done:
                continue
            job = refs[done[0]]
            try:
                outcomes = ray.get(done[0])
            except Exception as exc:  # the worker died on every attempt: record it, never drop it
                last = Job(job.config, job.seeds, job.seed_indices, job.keys, job.vector, max_retries + 1)
                outcomes = _crashed(last, f"{type(exc).__name__}: {exc}")
            claims.commit(job, outcomes)
            bar.advance(len(job.seeds))
    finally:
        bar.close()


def _ray_task(fn: Any, job: Job, retries: int) -> list[dict[str, Any]]:
    """Run a job in a Ray worker.

    Exceptions are retried here (and counted in ``attempts``); Ray's own retries cover a worker that
    dies, which the record cannot count.
    """
    return execute(fn, job, retries)
