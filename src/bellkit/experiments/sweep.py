"""Sweeps: every configuration of a grid times every seed, on a local process pool or a Ray cluster.

``sweep(fn, grid, seeds)`` runs ``fn(config, seed) -> metrics`` for each pair and commits each
finished run at once to a :class:`~bellkit.experiments.store.ResultStore`. Seeds come from
``SeedSequence(root_seed).spawn(n)``: seed ``i`` is the same for every configuration (common random
numbers, which sharpen comparisons) and recorded with the run.

A run function may return a mapping of scalar metrics, optionally with a ``"curves"`` entry mapping
names to sequences. A function object that also has ``run_seeds(config, seeds) -> list[mapping]``
(bellkit's built-in tasks do, for the compiled tabular learners and compiled DQN) is called once per
configuration with all its seeds instead of once per seed: see ``docs/sweeps.md`` for how the choice
is made.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
import platform
import shutil
import socket
import tempfile
import time
import traceback
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from bellkit import seeding
from bellkit._interrupt import keep
from bellkit._types import Seed
from bellkit.experiments.store import ResultStore, RunRecord
from bellkit.specs import check_number

RunFn = Callable[[dict[str, Any], int], Mapping[str, Any]]
Backend = Literal["local", "ray"]


def expand_grid(grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The configurations of a grid: the product of a ``{name: values}`` mapping, or a list as given.

    Raises:
        ValueError: For an empty grid or a value list that is empty or a bare string.
    """
    if isinstance(grid, Mapping):
        for name, values in grid.items():
            if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or len(values) == 0:
                raise ValueError(f"grid[{name!r}] must be a non-empty list of values, got {values!r}")
        names = list(grid)
        configs = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())]
    else:
        configs = [dict(c) for c in grid]
    if not configs:
        raise ValueError("the grid has no configurations")
    return configs


def spawn_seeds(n: int, root_seed: Seed = 0) -> list[int]:
    """``n`` run seeds: :func:`bellkit.seeding.spawn_seeds` of ``root_seed`` with 63 bits (for SQLite)."""
    return seeding.spawn_seeds(root_seed, n, bits=63)


def run_key(config: Mapping[str, Any], seed_index: int, seed: int) -> str:
    """A stable identity for a run: a hash of its config (canonical JSON), seed index and seed."""
    text = json.dumps([dict(config), int(seed_index), int(seed)], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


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


_HTML_METRICS = 6
"""The most metrics a SweepResult's notebook view has columns for."""


@dataclass(frozen=True)
class SweepResult:
    """The runs of a sweep as stored (including runs committed by earlier, resumed invocations).

    Attributes:
        name: The sweep's name in the store.
        store: Path of the results file.
        records: Every run of the sweep.
        ran: Runs executed by this call (the rest were already committed).
        seconds: Wall time of this call.
        configs: The grid's configurations, in order.
    """

    name: str
    store: Path
    records: tuple[RunRecord, ...]
    ran: int
    seconds: float
    configs: tuple[dict[str, Any], ...] = field(default=())

    @property
    def failed(self) -> list[RunRecord]:
        """Runs whose every attempt failed."""
        return [r for r in self.records if r.status != "ok"]

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("name", "store", "records", "ran", "seconds"))

    def _repr_html_(self) -> str:
        """The notebook view: the runs, and per configuration each metric's mean and 95% half-width."""
        from html import escape

        from bellkit._display import MAX_ROWS, card, mean_pm, num, table

        ok = [r for r in self.records if r.status == "ok"]
        metrics = sorted({m for r in ok for m in r.metrics})
        shown = metrics[:_HTML_METRICS]
        facts = [
            ("name", escape(self.name)),
            ("store", escape(str(self.store))),
            (
                "runs",
                f"{num(len(self.records))} ({num(self.ran)} run by this call, "
                f"{num(len(self.failed))} failed)",
            ),
            ("seconds", num(self.seconds)),
        ]
        if len(metrics) > len(shown):
            listed = ", ".join(metrics[:MAX_ROWS]) + (", ..." if len(metrics) > MAX_ROWS else "")
            facts.append(("metrics", f"{len(shown)} shown of {len(metrics):,}: {escape(listed)}"))
        runs: dict[str, list[RunRecord]] = {}  # one pass over the records, however many configs
        for r in ok:
            runs.setdefault(canonical_config(r.config), []).append(r)
        configs = self.configs or tuple({canonical_config(r.config): r.config for r in self.records}.values())
        rows = []
        for cfg in configs[:MAX_ROWS]:
            mine = runs.get(canonical_config(cfg), [])
            cells = []
            for m in shown:
                values = [r.metrics[m] for r in mine if m in r.metrics]
                cells.append(f"{mean_pm(values)} <small>(n={len(values)})</small>")
            rows.append([escape(config_label(cfg)), *cells])
        caption = "Per configuration: mean ± 95% half-width over seeds (Student t)"
        return card("SweepResult", facts, table(["configuration", *shown], rows, caption, total=len(configs)))

    def scores(self, metric: str) -> dict[str, np.ndarray]:
        """``{config label: metric over that config's successful seeds}``, in grid order."""
        out: dict[str, list[float]] = {}
        configs = self.configs or tuple({canonical_config(r.config): r.config for r in self.records}.values())
        for cfg in configs:
            key = canonical_config(cfg)
            out[config_label(cfg)] = [
                r.metrics[metric]
                for r in sorted(self.records, key=lambda r: r.seed_index)
                if canonical_config(r.config) == key and r.status == "ok" and metric in r.metrics
            ]
        return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}

    def curves(self, name: str) -> dict[str, np.ndarray]:
        """``{config label: (seeds, points) curve}`` for configs whose runs recorded curve ``name``."""
        out: dict[str, np.ndarray] = {}
        for cfg in self.configs:
            key = canonical_config(cfg)
            rows = [
                r.curves[name] for r in self.records if canonical_config(r.config) == key and name in r.curves
            ]
            if rows:
                width = min(len(x) for x in rows)
                out[config_label(cfg)] = np.asarray([x[:width] for x in rows], dtype=np.float64)
        return out


def canonical_config(config: Mapping[str, Any]) -> str:
    """A config as canonical JSON (tuples and lists alike), as the store keeps it."""
    return json.dumps(dict(config), sort_keys=True, default=str)


def config_label(config: Mapping[str, Any]) -> str:
    """A short readable label: ``alpha=0.1, epsilon=0.3``."""
    return ", ".join(f"{k}={v}" for k, v in config.items()) or "(default)"


def sweep(
    fn: RunFn | Any,
    grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]],
    seeds: int | Sequence[Seed] = 5,
    *,
    backend: Backend = "local",
    store: str | Path | ResultStore = "bellkit-results.sqlite",
    name: str | None = None,
    resume: bool = False,
    retry_failed: bool = False,
    workers: int | None = None,
    executor: Executor | None = None,
    address: str | None = None,
    max_retries: int = 1,
    root_seed: Seed = 0,
    vectorize: bool | None = None,
    progress: bool = False,
) -> SweepResult:
    """Run ``fn(config, seed)`` for every configuration of ``grid`` and every seed; store every run.

    Args:
        fn: The run function (module-level, so worker processes can import it), or a task object with
            ``__call__`` and optionally ``run_seeds`` (one call for many seeds).
        grid: ``{name: [values]}`` (the product is taken) or a list of configuration dicts.
        seeds: Number of seeds (spawned from ``root_seed``) or an explicit list of seeds (each any
            :data:`~bellkit._types.Seed` form; a non-integer one becomes one integer).
        backend: ``"local"`` (a process pool, or ``executor``) or ``"ray"`` (Ray core tasks).
        store: Results file (or an open :class:`ResultStore`); every finished run is committed at once.
        name: The sweep's name in the store (default: ``fn``'s name).
        resume: Skip the runs of this sweep already in the store (a killed sweep continues).
        retry_failed: With ``resume``, run again the runs stored as failed.
        workers: Processes for the local pool (default: the CPU count).
        executor: Any ``concurrent.futures.Executor`` to use instead of the default process pool.
        address: Ray only: ``None`` starts a local cluster, ``"auto"`` or ``"ray://host:10001"`` joins one.
        max_retries: Further attempts for a run that raised or whose worker died.
        root_seed: Root of the seed sequence (an int, a SeedSequence, a Generator or None).
        vectorize: Use ``fn.run_seeds`` (one call for all seeds of a configuration); default: when present.
        progress: Show a progress bar.

    Returns:
        A :class:`SweepResult` with every run of the sweep.

    Raises:
        ValueError: For a bad grid or seeds, an unknown backend, a configuration that ``fn.validate``
            rejects (every configuration is checked before the first run), or a sweep name already used
            in the store (or being run by another process) without ``resume``.

    Several processes may run the same sweep on one store with ``resume=True``: each run is claimed
    in the store before it starts, so they share the work and no run is executed twice.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    max_retries = check_number("max_retries", max_retries, low=0, integer=True)
    if workers is not None:
        workers = check_number("workers", workers, low=1, integer=True)
    configs = expand_grid(grid)
    validate = getattr(fn, "validate", None)
    if callable(validate):
        for cfg in configs:
            try:
                validate(dict(cfg))
            except ValueError as exc:
                raise ValueError(f"configuration {config_label(cfg)}: {exc}") from None
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, (int, np.integer, Sequence)):
        raise ValueError(f"seeds must be a positive integer or a list of seeds, got {seeds!r}")
    seed_list = (
        spawn_seeds(seeds, root_seed)
        if isinstance(seeds, (int, np.integer))
        else [seeding.int_seed(s, bits=63) for s in seeds]
    )
    if not seed_list:
        raise ValueError("seeds is empty")
    sweep_name = name or getattr(fn, "name", None) or getattr(fn, "__name__", None) or type(fn).__name__
    own_store = not isinstance(store, ResultStore)
    db = ResultStore(store) if not isinstance(store, ResultStore) else store
    start = time.perf_counter()
    owner = db.new_owner()
    try:
        use_vector = hasattr(fn, "run_seeds") if vectorize is None else bool(vectorize)
        if use_vector and not hasattr(fn, "run_seeds"):
            raise ValueError(f"vectorize=True needs fn.run_seeds; {sweep_name!r} has none")
        db.join(sweep_name, owner, resume)
        total = len(configs) * len(seed_list)
        try:
            statuses = ("ok",) if retry_failed else ("ok", "failed")
            claims = _Claims(db, sweep_name, owner, statuses, since=time.time())
            jobs = _jobs(configs, seed_list, db.done_keys(sweep_name, statuses), use_vector)
            if jobs:
                if backend == "ray":
                    _run_ray(fn, jobs, claims, max_retries, workers, address, progress)
                else:
                    _run_local(fn, jobs, claims, max_retries, workers, executor, progress)
        except KeyboardInterrupt:
            with contextlib.suppress(Exception):  # the note must never replace the interrupt
                committed = len(db.done_keys(sweep_name, ("ok", "failed")))
                keep("sweep", f"{committed} of {total} runs are committed to {db.path} (--resume goes on)")
            raise
        finally:
            db.leave(sweep_name, owner)
        ran = claims.ran
        records = tuple(db.records(sweep_name))
    finally:
        if own_store:
            db.close()
    return SweepResult(
        name=sweep_name,
        store=Path(db.path),
        records=records,
        ran=ran,
        seconds=time.perf_counter() - start,
        configs=tuple(configs),
    )


def _jobs(configs: list[dict[str, Any]], seeds: list[int], skip: set[str], vector: bool) -> list[Job]:
    jobs = []
    for cfg in configs:
        pending = [(i, s, run_key(cfg, i, s)) for i, s in enumerate(seeds)]
        pending = [p for p in pending if p[2] not in skip]
        if not pending:
            continue
        if vector:
            indices = tuple(p[0] for p in pending)
            seeds_ = tuple(p[1] for p in pending)
            keys = tuple(p[2] for p in pending)
            jobs.append(Job(cfg, seeds_, indices, keys, vector=True))
        else:
            jobs.extend(Job(cfg, (s,), (i,), (k,)) for i, s, k in pending)
    return jobs


class _Claims:
    """This process's share of a sweep: claims jobs in the store, renews the lease, commits results."""

    LEASE = 600.0

    def __init__(
        self, db: ResultStore, name: str, owner: str, statuses: tuple[str, ...], since: float
    ) -> None:
        self.db, self.name, self.owner, self.statuses, self.since = db, name, owner, statuses, since
        self.ran = 0
        self.versions = versions()
        self._renewed = time.monotonic()

    def take(self, job: Job) -> Job | None:
        """The part of ``job`` this process now owns (``None`` if another process has all of it)."""
        got = set(self.db.claim(self.name, self.owner, job.keys, self.statuses, self.since, self.LEASE))
        if not got:
            return None
        if len(got) == len(job.keys):
            return job
        keep = [i for i, k in enumerate(job.keys) if k in got]
        return Job(
            job.config,
            tuple(job.seeds[i] for i in keep),
            tuple(job.seed_indices[i] for i in keep),
            tuple(job.keys[i] for i in keep),
            job.vector,
            job.attempts,
        )

    def renew(self) -> None:
        """Extend the lease (at most every few seconds)."""
        if time.monotonic() - self._renewed > 5.0:
            self.db.renew(self.name, self.owner, self.LEASE)
            self._renewed = time.monotonic()

    def commit(self, job: Job, outcomes: list[dict[str, Any]]) -> None:
        """Store the job's runs and release their claims."""
        self.db.commit(
            [
                RunRecord(
                    sweep=self.name,
                    run_key=k,
                    config=job.config,
                    seed=s,
                    seed_index=i,
                    versions=self.versions,
                    **o,
                )
                for k, s, i, o in zip(job.keys, job.seeds, job.seed_indices, outcomes, strict=True)
            ],
            owner=self.owner,
        )
        self.ran += len(job.seeds)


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
