"""The results store: every finished run committed at once to one SQLite file (WAL mode).

One row per run: the sweep's name, the run's key (its config and seed), config, seed, status
(``ok`` or ``failed``), metrics, curves (JSON), the traceback of a failure, timings, attempts,
versions and host. Each run is its own transaction, so a sweep killed at any moment loses only the
runs still in flight; a restarted sweep asks :meth:`ResultStore.done_keys` and skips them. SQLite's
locking (with a generous busy timeout) lets several sweeps write to one file at once.

Concurrency: a process taking part in a sweep registers in ``participants`` (:meth:`join`), and
claims each run before it starts it (:meth:`claim`): a ``claims`` row with its owner (host, pid) and
a lease that the owner renews while it works. Claiming is one ``BEGIN IMMEDIATE`` transaction, so two
processes never claim the same run; a claim whose owner died (same host, no such process) or whose
lease expired is stale and taken over. A committed ``ok`` row is never replaced.
"""

from __future__ import annotations

import csv
import json
import math
import os
import socket
import sqlite3
import time
import uuid
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bellkit._extras import import_extra
from bellkit._files import atomic_output, check_input

SCHEMA_VERSION = 1

_COLUMNS = (
    "sweep", "run_key", "config", "seed", "seed_index", "status", "metrics", "curves", "error",
    "started", "finished", "duration_s", "attempts", "worker", "versions",
)  # fmt: skip


@dataclass(frozen=True)
class RunRecord:
    """One run as stored.

    Attributes:
        sweep: Name of the sweep the run belongs to.
        run_key: Identity of the run within its sweep (a hash of the config and seed).
        config: The configuration, as passed to the run function.
        seed: The integer seed the run was given.
        seed_index: Which of the sweep's seeds it is (0-based).
        status: ``"ok"`` or ``"failed"``.
        metrics: Scalar results (empty for a failed run).
        curves: Named sequences (learning curves), possibly empty.
        error: The traceback of the last failed attempt ("" when ok).
        started: Unix time the last attempt started.
        finished: Unix time it ended.
        duration_s: Its duration in seconds.
        attempts: How many times the run was tried.
        worker: Where it ran (host and process id).
        versions: Package versions (python, numpy, bellkit, ...).
    """

    sweep: str
    run_key: str
    config: dict[str, Any]
    seed: int
    seed_index: int
    status: str
    metrics: dict[str, float] = field(default_factory=dict)
    curves: dict[str, list[float]] = field(default_factory=dict)
    error: str = ""
    started: float = 0.0
    finished: float = 0.0
    duration_s: float = 0.0
    attempts: int = 1
    worker: str = ""
    versions: dict[str, str] = field(default_factory=dict)


def _json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, allow_nan=True)


class ResultStore:
    """A SQLite results file (created if missing).

    Args:
        path: The database file.
        timeout: Seconds to wait for another writer's lock before failing.
    """

    def __init__(self, path: str | Path, timeout: float = 60.0) -> None:
        self.path = Path(path)
        if self.path.exists():  # read and written in place: a regular file, never a FIFO or device
            check_input(self.path, "results file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        folder = self.path.parent
        if not os.access(folder, os.W_OK) or (self.path.exists() and not os.access(self.path, os.W_OK)):
            where = f"folder {str(folder)!r}" if not os.access(folder, os.W_OK) else "the file"
            raise ValueError(
                f"{self.path}: {where} is not writable; a results file needs its folder writable "
                "(SQLite keeps its journal beside it)"
            )
        try:
            self._conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
        except sqlite3.Error as exc:
            raise ValueError(f"{self.path}: cannot open the results file ({exc})") from None
        deadline = time.monotonic() + timeout
        while True:
            try:
                version = self._create_schema()
                break
            except sqlite3.OperationalError as exc:
                # Another process creating the same store (or switching it to WAL) holds the lock;
                # that switch does not wait on the busy timeout, so wait here.
                if ("locked" in str(exc) or "busy" in str(exc)) and time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                self._conn.close()
                if "locked" in str(exc) or "busy" in str(exc):
                    raise ValueError(f"{self.path}: locked by another process for {timeout:g} s") from exc
                if "readonly" in str(exc) or "unable to open" in str(exc):
                    raise ValueError(f"{self.path}: cannot write the results file ({exc})") from exc
                raise ValueError(f"{self.path}: not a bellkit results database ({exc})") from exc
            except sqlite3.DatabaseError as exc:
                self._conn.close()
                raise ValueError(f"{self.path}: not a bellkit results database ({exc})") from exc
        if int(version) != SCHEMA_VERSION:
            self._conn.close()
            raise ValueError(f"{self.path}: schema version {version}, this bellkit reads {SCHEMA_VERSION}")

    def _create_schema(self) -> str:
        """WAL mode, the tables (if new) and the schema version; returns the stored version."""
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.execute(
            """CREATE TABLE IF NOT EXISTS runs (
                sweep TEXT NOT NULL, run_key TEXT NOT NULL, config TEXT NOT NULL,
                seed INTEGER NOT NULL, seed_index INTEGER NOT NULL, status TEXT NOT NULL,
                metrics TEXT NOT NULL, curves TEXT NOT NULL, error TEXT NOT NULL,
                started REAL NOT NULL, finished REAL NOT NULL, duration_s REAL NOT NULL,
                attempts INTEGER NOT NULL, worker TEXT NOT NULL, versions TEXT NOT NULL,
                PRIMARY KEY (sweep, run_key))"""
        )
        self._conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        self._conn.execute(
            """CREATE TABLE IF NOT EXISTS claims (
                sweep TEXT NOT NULL, run_key TEXT NOT NULL, owner TEXT NOT NULL, host TEXT NOT NULL,
                pid INTEGER NOT NULL, lease_until REAL NOT NULL, PRIMARY KEY (sweep, run_key))"""
        )
        self._conn.execute(
            """CREATE TABLE IF NOT EXISTS participants (
                sweep TEXT NOT NULL, owner TEXT NOT NULL, host TEXT NOT NULL, pid INTEGER NOT NULL,
                started REAL NOT NULL, lease_until REAL NOT NULL, PRIMARY KEY (sweep, owner))"""
        )
        self._conn.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        (version,) = self._conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        return str(version)

    # -- concurrency ----------------------------------------------------------------------------
    @staticmethod
    def new_owner() -> str:
        """A unique owner id for this process: ``host:pid:token``."""
        return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"

    @staticmethod
    def _alive(host: str, pid: int, lease_until: float, now: float) -> bool:
        if lease_until < now:
            return False
        if host != socket.gethostname():
            return True  # another machine: trust the lease
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # pragma: no cover - someone else's live process
            return True
        return True

    def _purge_stale(self, sweep: str, now: float) -> None:
        for table in ("claims", "participants"):
            rows = self._conn.execute(
                f"SELECT rowid, host, pid, lease_until FROM {table} WHERE sweep = ?", (sweep,)
            ).fetchall()
            stale = [(rowid,) for rowid, host, pid, lease in rows if not self._alive(host, pid, lease, now)]
            self._conn.executemany(f"DELETE FROM {table} WHERE rowid = ?", stale)

    def join(self, sweep: str, owner: str, resume: bool, lease: float = 600.0) -> None:
        """Register ``owner`` as working on ``sweep``; one transaction with the check below.

        Raises:
            ValueError: Without ``resume``, if the sweep already has committed runs or another live
                participant (the message names it); nothing is written then.
        """
        host, pid = socket.gethostname(), os.getpid()
        now = time.time()
        with self._transaction():
            self._purge_stale(sweep, now)
            if not resume:
                (n_runs,) = self._conn.execute(
                    "SELECT COUNT(*) FROM runs WHERE sweep = ?", (sweep,)
                ).fetchone()
                other = self._conn.execute(
                    "SELECT host, pid FROM participants WHERE sweep = ? AND owner != ?", (sweep, owner)
                ).fetchone()
                if other is not None:
                    raise ValueError(
                        f"sweep {sweep!r} in {self.path} is being run by {other[0]} (pid {other[1]}); "
                        "pass resume=True (--resume) to share its work, or use another name"
                    )
                if n_runs:
                    raise ValueError(
                        f"sweep {sweep!r} already has {n_runs} runs in {self.path}; pass resume=True "
                        "(--resume) to continue it, or another name"
                    )
            self._conn.execute(
                "INSERT OR REPLACE INTO participants VALUES (?, ?, ?, ?, ?, ?)",
                (sweep, owner, host, pid, now, now + lease),
            )

    def leave(self, sweep: str, owner: str) -> None:
        """``owner`` stops working on ``sweep``: its participation and remaining claims are removed."""
        with self._transaction():
            self._conn.execute("DELETE FROM claims WHERE sweep = ? AND owner = ?", (sweep, owner))
            self._conn.execute("DELETE FROM participants WHERE sweep = ? AND owner = ?", (sweep, owner))

    def claim(
        self,
        sweep: str,
        owner: str,
        keys: Sequence[str],
        skip_statuses: Iterable[str] = ("ok", "failed"),
        since: float = math.inf,
        lease: float = 600.0,
    ) -> list[str]:
        """Claim the runs ``keys`` of ``sweep`` for ``owner``, in one transaction; returns those claimed.

        A key is not claimed when a committed row has a status in ``skip_statuses`` or was committed
        at or after ``since`` (by anyone: it ran during this sweep), or when another live owner
        holds it. Stale claims (dead owner, expired lease) are taken over.
        """
        skip = tuple(skip_statuses)
        host, pid = socket.gethostname(), os.getpid()
        now = time.time()
        got: list[str] = []
        with self._transaction():
            self._purge_stale(sweep, now)
            for key in keys:
                row = self._conn.execute(
                    "SELECT status, finished FROM runs WHERE sweep = ? AND run_key = ?", (sweep, key)
                ).fetchone()
                if row is not None and (row[0] in skip or row[1] >= since):
                    continue
                held = self._conn.execute(
                    "SELECT owner FROM claims WHERE sweep = ? AND run_key = ?", (sweep, key)
                ).fetchone()
                if held is not None and held[0] != owner:
                    continue
                self._conn.execute(
                    "INSERT OR REPLACE INTO claims VALUES (?, ?, ?, ?, ?, ?)",
                    (sweep, key, owner, host, pid, now + lease),
                )
                got.append(key)
        return got

    def renew(self, sweep: str, owner: str, lease: float = 600.0) -> None:
        """Extend ``owner``'s lease on its claims and participation."""
        until = time.time() + lease
        with self._transaction():
            for table in ("claims", "participants"):
                self._conn.execute(
                    f"UPDATE {table} SET lease_until = ? WHERE sweep = ? AND owner = ?", (until, sweep, owner)
                )

    def claims(self, sweep: str) -> list[dict[str, Any]]:
        """The current claims of ``sweep`` (runs in progress): key, owner, host, pid, lease."""
        cur = self._conn.execute(
            "SELECT run_key, owner, host, pid, lease_until FROM claims WHERE sweep = ? ORDER BY run_key",
            (sweep,),
        )
        return [
            dict(zip(("run_key", "owner", "host", "pid", "lease_until"), row, strict=True)) for row in cur
        ]

    # -- writing --------------------------------------------------------------------------------
    def commit(self, records: Sequence[RunRecord], owner: str | None = None) -> None:
        """Write runs in one transaction, releasing ``owner``'s claims on them.

        A failed row may be replaced by a later attempt; an ``ok`` row is never replaced.
        """
        rows = [
            (
                r.sweep, r.run_key, _json(r.config), int(r.seed), int(r.seed_index), r.status,
                _json(r.metrics), _json(r.curves), r.error, r.started, r.finished, r.duration_s,
                int(r.attempts), r.worker, _json(r.versions),
            )
            for r in records
        ]  # fmt: skip
        placeholders = ",".join("?" * len(_COLUMNS))
        updates = ", ".join(f"{c} = excluded.{c}" for c in _COLUMNS[2:])
        with self._transaction():
            self._conn.executemany(
                f"INSERT INTO runs VALUES ({placeholders}) ON CONFLICT (sweep, run_key) "
                f"DO UPDATE SET {updates} WHERE runs.status != 'ok'",
                rows,
            )
            if owner is not None:
                self._conn.executemany(
                    "DELETE FROM claims WHERE sweep = ? AND run_key = ? AND owner = ?",
                    [(r.sweep, r.run_key, owner) for r in records],
                )

    def _transaction(self) -> Any:
        conn = self._conn

        class _Tx:
            def __enter__(self) -> None:
                conn.execute("BEGIN IMMEDIATE")

            def __exit__(self, exc_type: Any, *_: Any) -> None:
                conn.execute("ROLLBACK" if exc_type else "COMMIT")

        return _Tx()

    # -- reading --------------------------------------------------------------------------------
    def done_keys(self, sweep: str, statuses: Iterable[str] = ("ok", "failed")) -> set[str]:
        """Keys of the runs of ``sweep`` already committed with one of ``statuses``."""
        wanted = tuple(statuses)
        marks = ",".join("?" * len(wanted))
        cur = self._conn.execute(
            f"SELECT run_key FROM runs WHERE sweep = ? AND status IN ({marks})", (sweep, *wanted)
        )
        return {k for (k,) in cur}

    def sweeps(self) -> list[str]:
        """Names of the sweeps in the file."""
        return [s for (s,) in self._conn.execute("SELECT DISTINCT sweep FROM runs ORDER BY sweep")]

    def records(self, sweep: str | None = None) -> list[RunRecord]:
        """The stored runs (of one sweep, or all), in sweep, config and seed order."""
        query = f"SELECT {','.join(_COLUMNS)} FROM runs"
        args: tuple[Any, ...] = ()
        if sweep is not None:
            query += " WHERE sweep = ?"
            args = (sweep,)
        query += " ORDER BY sweep, config, seed_index"
        return [self._record(row) for row in self._conn.execute(query, args)]

    def __iter__(self) -> Iterator[RunRecord]:
        """Iterate over every stored run."""
        return iter(self.records())

    def __len__(self) -> int:
        """Number of stored runs."""
        (n,) = self._conn.execute("SELECT COUNT(*) FROM runs").fetchone()
        return int(n)

    @staticmethod
    def _record(row: tuple[Any, ...]) -> RunRecord:
        d = dict(zip(_COLUMNS, row, strict=True))
        for key in ("config", "metrics", "curves", "versions"):
            d[key] = json.loads(d[key])
        return RunRecord(**d)

    # -- export ---------------------------------------------------------------------------------
    def flat_rows(self, sweep: str | None = None) -> list[dict[str, Any]]:
        """One flat dict per run: ``config.*`` and ``metric.*`` columns beside the bookkeeping."""
        rows = []
        for r in self.records(sweep):
            row: dict[str, Any] = {
                "sweep": r.sweep, "run_key": r.run_key, "seed": r.seed, "seed_index": r.seed_index,
                "status": r.status, "duration_s": r.duration_s, "attempts": r.attempts, "worker": r.worker,
            }  # fmt: skip
            row.update({f"config.{k}": _scalar(v) for k, v in r.config.items()})
            row.update({f"metric.{k}": v for k, v in r.metrics.items()})
            row["error"] = r.error.strip().splitlines()[-1] if r.error else ""
            rows.append(row)
        return rows

    def to_pandas(self, sweep: str | None = None) -> Any:
        """The runs as a pandas DataFrame (needs pandas: ``pip install 'bellkit[parquet]'``)."""
        pd = import_extra("pandas", "to_pandas")
        return pd.DataFrame(self.flat_rows(sweep))

    def export(self, path: str | Path, sweep: str | None = None) -> Path:
        """Write the runs to ``.csv`` (stdlib) or ``.parquet`` (pyarrow), chosen by the extension."""
        out = Path(path)
        rows = self.flat_rows(sweep)
        columns: list[str] = []
        for row in rows:
            columns.extend(k for k in row if k not in columns)
        if out.suffix == ".csv":
            with atomic_output(out) as tmp, tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=columns)
                writer.writeheader()
                writer.writerows(rows)
        elif out.suffix == ".parquet":
            pa = import_extra("pyarrow", "Parquet export")
            pq = import_extra("pyarrow.parquet", "Parquet export")
            table = pa.table({c: [row.get(c) for row in rows] for c in columns})
            with atomic_output(out) as tmp:
                pq.write_table(table, tmp)
        else:
            raise ValueError(
                f"export writes .csv or .parquet, not {out.suffix or 'a file without extension'!r}"
            )
        return out

    def close(self) -> None:
        """Close the connection."""
        self._conn.close()

    def __enter__(self) -> ResultStore:
        """Use as a context manager."""
        return self

    def __exit__(self, *_: Any) -> None:
        """Close the connection."""
        self.close()


def _scalar(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return v
