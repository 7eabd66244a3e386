"""The results store: every finished run committed at once to one SQLite file (WAL mode).

One row per run: the sweep's name, the run's key (its config and seed), config, seed, status
(``ok`` or ``failed``), metrics, curves (JSON), the traceback of a failure, timings, attempts,
versions and host. Each run is its own transaction, so a sweep killed at any moment loses only the
runs still in flight; a restarted sweep asks :meth:`ResultStore.done_keys` and skips them. SQLite's
locking (with a generous busy timeout) lets several sweeps write to one file at once.
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
        if self.path.exists() and self.path.is_dir():
            raise ValueError(f"{self.path} is a directory, not a results file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None)
        try:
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
                "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),)
            )
            (version,) = self._conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        except sqlite3.DatabaseError as exc:
            self._conn.close()
            raise ValueError(f"{self.path}: not a bellkit results database ({exc})") from exc
        if int(version) != SCHEMA_VERSION:
            self._conn.close()
            raise ValueError(f"{self.path}: schema version {version}, this bellkit reads {SCHEMA_VERSION}")

    # -- writing --------------------------------------------------------------------------------
    def commit(self, records: Sequence[RunRecord]) -> None:
        """Write runs in one transaction (replacing earlier rows of the same runs, e.g. failed ones)."""
        rows = [
            (
                r.sweep, r.run_key, _json(r.config), int(r.seed), int(r.seed_index), r.status,
                _json(r.metrics), _json(r.curves), r.error, r.started, r.finished, r.duration_s,
                int(r.attempts), r.worker, _json(r.versions),
            )
            for r in records
        ]  # fmt: skip
        placeholders = ",".join("?" * len(_COLUMNS))
        with self._transaction():
            self._conn.executemany(f"INSERT OR REPLACE INTO runs VALUES ({placeholders})", rows)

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
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - pandas is in the dev and parquet extras
            raise ImportError("to_pandas needs pandas: pip install 'bellkit[parquet]'") from exc
        return pd.DataFrame(self.flat_rows(sweep))

    def export(self, path: str | Path, sweep: str | None = None) -> Path:
        """Write the runs to ``.csv`` (stdlib) or ``.parquet`` (pyarrow), chosen by the extension."""
        out = Path(path)
        rows = self.flat_rows(sweep)
        columns: list[str] = []
        for row in rows:
            columns.extend(k for k in row if k not in columns)
        if out.suffix == ".csv":
            with out.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=columns)
                writer.writeheader()
                writer.writerows(rows)
        elif out.suffix == ".parquet":
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError as exc:  # pragma: no cover
                raise ImportError("Parquet export needs pyarrow: pip install 'bellkit[parquet]'") from exc
            table = pa.table({c: [row.get(c) for row in rows] for c in columns})
            pq.write_table(table, out)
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
