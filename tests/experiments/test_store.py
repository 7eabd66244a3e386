"""The SQLite results store: round trips, exports, bad files."""

import csv

import pyarrow.parquet as pq
import pytest

from bellkit.experiments import ResultStore, RunRecord


def rec(key, status="ok", **kw):
    return RunRecord(
        sweep="s",
        run_key=key,
        config={"alpha": 0.1, "name": "a"},
        seed=7,
        seed_index=0,
        status=status,
        metrics={"loss": 1.5} if status == "ok" else {},
        **kw,
    )


def test_round_trip_and_replace(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.commit(
            [
                rec("k1", curves={"c": [1.0, 2.0]}),
                rec("k2", status="failed", error="Traceback...\nValueError: x"),
            ]
        )
        assert (
            len(store) == 2
            and store.done_keys("s") == {"k1", "k2"}
            and store.done_keys("s", ["ok"]) == {"k1"}
        )
        store.commit([rec("k2")])  # a retried run replaces its failed row
        assert len(store) == 2 and store.done_keys("s", ["ok"]) == {"k1", "k2"}
        got = store.records("s")[0]
        assert got.config == {"alpha": 0.1, "name": "a"} and got.curves == {"c": [1.0, 2.0]}
        assert got.metrics == {"loss": 1.5}


def test_exports(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.commit([rec("k1"), rec("k2", status="failed", error="Traceback\nValueError: boom")])
        rows = list(csv.DictReader(store.export(tmp_path / "r.csv").open()))
        assert rows[0]["config.alpha"] == "0.1" and rows[0]["metric.loss"] == "1.5"
        assert rows[1]["error"] == "ValueError: boom"
        table = pq.read_table(store.export(tmp_path / "r.parquet"))
        assert table.num_rows == 2 and "metric.loss" in table.column_names
        df = store.to_pandas()
        assert list(df["status"]) == ["ok", "failed"]
        with pytest.raises(ValueError, match=r"writes .csv or .parquet"):
            store.export(tmp_path / "r.xlsx")


def test_not_a_database(tmp_path):
    bad = tmp_path / "bad.sqlite"
    bad.write_bytes(b"this is not sqlite at all" * 100)
    with pytest.raises(ValueError, match="not a bellkit results database"):
        ResultStore(bad)
    with pytest.raises(ValueError, match="is a directory"):
        ResultStore(tmp_path)
