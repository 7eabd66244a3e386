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
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, Literal

from bellkit import seeding
from bellkit._interrupt import keep
from bellkit._types import Seed
from bellkit.experiments.execution import Job, _run_local, _run_ray, versions
from bellkit.experiments.grid import config_label, expand_grid, run_key
from bellkit.experiments.result import SweepResult
from bellkit.experiments.store import ResultStore, RunRecord
from bellkit.specs import check_number

RunFn = Callable[[dict[str, Any], int], Mapping[str, Any]]
Backend = Literal["local", "ray"]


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
    seed: Seed = 0,
    vectorize: bool | None = None,
    progress: bool = False,
    root_seed: Seed | None = None,
) -> SweepResult:
    """Run ``fn(config, seed)`` for every configuration of ``grid`` and every seed; store every run.

    Args:
        fn: The run function (module-level, so worker processes can import it), or a task object with
            ``__call__`` and optionally ``run_seeds`` (one call for many seeds).
        grid: ``{name: [values]}`` (the product is taken) or a list of configuration dicts.
        seeds: Number of seeds (spawned from ``seed``) or an explicit list of seeds (each any
            :data:`~bellkit._types.Seed` form; a non-integer one becomes one integer): the meaning
            :func:`bellkit.seeding.seed_list` gives ``seeds`` everywhere.
        backend: ``"local"`` (a process pool, or ``executor``) or ``"ray"`` (Ray core tasks).
        store: Results file (or an open :class:`ResultStore`); every finished run is committed at once.
        name: The sweep's name in the store (default: ``fn``'s name).
        resume: Skip the runs of this sweep already in the store (a killed sweep continues).
        retry_failed: With ``resume``, run again the runs stored as failed.
        workers: Processes for the local pool (default: the CPU count).
        executor: Any ``concurrent.futures.Executor`` to use instead of the default process pool.
        address: Ray only: ``None`` starts a local cluster, ``"auto"`` or ``"ray://host:10001"`` joins one.
        max_retries: Further attempts for a run that raised or whose worker died.
        seed: Root of the seed sequence (an int, a SeedSequence, a Generator or None).
        vectorize: Use ``fn.run_seeds`` (one call for all seeds of a configuration); default: when present.
        progress: Show a progress bar.
        root_seed: The old name of ``seed`` (until 0.3.0, with a ``DeprecationWarning``).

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
    if root_seed is not None:
        import warnings

        warnings.warn(
            "sweep(root_seed=...) is now sweep(seed=...); the old name goes in bellkit 0.3.0",
            DeprecationWarning,
            stacklevel=2,
        )
        seed = root_seed
    seed_list = seeding.seed_list(seeds, seed, bits=63)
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
