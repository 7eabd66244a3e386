"""Sweeps: local pool end to end, executors, failures and retries, resume after SIGKILL, concurrency."""

import multiprocessing
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from bellkit.experiments import ResultStore, expand_grid, spawn_seeds, sweep
from bellkit.experiments.grid import run_key
from tests.experiments import runfns

ROOT = Path(__file__).resolve().parents[2]


def test_grid_and_seeds():
    assert expand_grid({"a": [1, 2], "b": ["x"]}) == [{"a": 1, "b": "x"}, {"a": 2, "b": "x"}]
    assert expand_grid([{"a": 1}]) == [{"a": 1}]
    with pytest.raises(ValueError, match=r"grid\['a'\] must be a non-empty list"):
        expand_grid({"a": []})
    with pytest.raises(ValueError, match="must be a non-empty list"):
        expand_grid({"a": "abc"})
    seeds = spawn_seeds(4, root_seed=3)
    assert seeds == spawn_seeds(4, root_seed=3) and len(set(seeds)) == 4
    assert all(0 <= s < 2**63 for s in seeds)
    assert spawn_seeds(2, 3) == seeds[:2]  # spawn(n)[i] does not depend on n
    assert (
        run_key({"a": 1, "b": 2}, 0, 5) == run_key({"b": 2, "a": 1}, 0, 5) != run_key({"a": 1, "b": 2}, 1, 5)
    )


def test_local_pool_end_to_end(tmp_path):
    db = tmp_path / "r.sqlite"
    res = sweep(runfns.quadratic, {"x": [0.0, 1.0, 3.0]}, seeds=4, store=db, workers=2)
    assert res.ran == 12 and len(res.records) == 12 and not res.failed
    scores = res.scores("loss")
    assert list(scores) == ["x=0.0", "x=1.0", "x=3.0"]
    seeds = spawn_seeds(4)
    np.testing.assert_allclose(scores["x=1.0"], [(s % 7) / 100 for s in seeds])
    assert {r.seed for r in res.records} == set(seeds)
    assert res.curves("trace")["x=3.0"].shape == (4, 3)
    rec = res.records[0]
    assert rec.versions["bellkit"] and rec.worker and rec.duration_s >= 0 and rec.attempts == 1
    assert multiprocessing.active_children() == []  # the pool is shut down


def test_any_executor_and_name_clash(tmp_path):
    db = tmp_path / "r.sqlite"
    with ThreadPoolExecutor(2) as pool:
        res = sweep(runfns.quadratic, {"x": [2.0]}, seeds=3, store=db, executor=pool, name="threads")
    assert len(res.records) == 3
    with pytest.raises(ValueError, match="already has 3 runs"):
        sweep(
            runfns.quadratic, {"x": [2.0]}, seeds=3, store=db, executor=ThreadPoolExecutor(1), name="threads"
        )
    again = sweep(
        runfns.quadratic,
        {"x": [2.0]},
        seeds=3,
        store=db,
        executor=ThreadPoolExecutor(1),
        name="threads",
        resume=True,
    )
    assert again.ran == 0 and len(again.records) == 3


def test_failures_are_recorded_with_traceback_and_retried(tmp_path):
    db = tmp_path / "r.sqlite"
    res = sweep(runfns.always_fails, {"x": [1]}, seeds=2, store=db, workers=1, max_retries=2)
    assert len(res.failed) == 2
    assert all("ValueError: bad config x=1" in r.error and r.attempts == 3 for r in res.failed)
    ok = sweep(
        runfns.flaky, {"x": [1, 2], "dir": [str(tmp_path)]}, seeds=2, store=db, workers=2, max_retries=1
    )
    assert not ok.failed and all(r.attempts == 2 for r in ok.records)
    none = sweep(
        runfns.flaky,
        {"x": [9], "dir": [str(tmp_path)]},
        seeds=1,
        store=db,
        workers=1,
        max_retries=0,
        name="no-retry",
    )
    assert len(none.failed) == 1 and "fails on purpose" in none.failed[0].error
    # a resumed sweep leaves failed runs alone unless asked to retry them
    kept = sweep(
        runfns.flaky,
        {"x": [9], "dir": [str(tmp_path)]},
        seeds=1,
        store=db,
        workers=1,
        name="no-retry",
        resume=True,
    )
    assert kept.ran == 0 and len(kept.failed) == 1
    fixed = sweep(
        runfns.flaky,
        {"x": [9], "dir": [str(tmp_path)]},
        seeds=1,
        store=db,
        workers=1,
        name="no-retry",
        resume=True,
        retry_failed=True,
    )
    assert fixed.ran == 1 and not fixed.failed and len(fixed.records) == 1


def test_a_killed_worker_is_retried_and_recorded_once(tmp_path):
    db = tmp_path / "r.sqlite"
    res = sweep(
        runfns.dies_once, {"x": [1, 2], "dir": [str(tmp_path)]}, seeds=2, store=db, workers=2, max_retries=2
    )
    assert len(res.records) == 4 and not res.failed
    assert all(r.metrics == {"value": 2.0} for r in res.records)
    assert max(r.attempts for r in res.records) >= 2
    with ResultStore(db) as store:
        assert len(store) == 4


def test_vectorized_path_is_used_and_equals_per_seed(tmp_path):
    log = tmp_path / "calls.log"
    task = runfns.Vectorized(str(log))
    many = sweep(task, {"x": [1, 2]}, seeds=6, store=tmp_path / "a.sqlite", workers=1)
    assert log.read_text().split("\n")[:2] == ["many 6", "many 6"]
    log.unlink()
    single = sweep(task, {"x": [1, 2]}, seeds=6, store=tmp_path / "b.sqlite", workers=1, vectorize=False)
    assert log.read_text().count("single") == 12
    assert [r.metrics for r in many.records] == [r.metrics for r in single.records]
    assert [r.run_key for r in many.records] == [r.run_key for r in single.records]


def test_tabular_task_vectorized_equals_one_process_per_seed(tmp_path):
    from bellkit.experiments.tasks import TabularTask

    task = TabularTask("q_learning", "robot-line")
    grid = {"steps": [3000], "alpha": [0.5]}
    a = sweep(task, grid, seeds=3, store=tmp_path / "a.sqlite", executor=ThreadPoolExecutor(1))
    b = sweep(
        task, grid, seeds=3, store=tmp_path / "b.sqlite", executor=ThreadPoolExecutor(1), vectorize=False
    )
    assert [r.metrics for r in a.records] == [r.metrics for r in b.records]
    assert all("greedy_value" in r.metrics and "q_error" in r.metrics for r in a.records)


SWEEP_SCRIPT = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, {root!r})
    from bellkit.experiments import sweep
    from tests.experiments import runfns
    if __name__ == "__main__":  # worker processes are spawned: they import this file
        sweep(runfns.logged_sleep, {{"x": list(range(6)), "log": [sys.argv[2]], "sleep": [0.25]}}, seeds=4,
              store=sys.argv[1], workers=2, name=sys.argv[3], resume=len(sys.argv) > 4)
    """
)


def _start(tmp_path, db, log, name, *extra):
    script = tmp_path / "sweep_child.py"
    script.write_text(SWEEP_SCRIPT.format(root=str(ROOT)))
    return subprocess.Popen(
        [sys.executable, str(script), str(db), str(log), name, *extra], start_new_session=True, cwd=ROOT
    )


def _count(db):
    if not Path(db).exists():
        return 0
    with sqlite3.connect(db, timeout=30) as conn:
        try:
            return conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        except sqlite3.OperationalError:
            return 0


def test_sigkill_mid_sweep_then_resume_loses_nothing_and_repeats_nothing(tmp_path):
    db, log = tmp_path / "kill.sqlite", tmp_path / "executions.log"
    child = _start(tmp_path, db, log, "killme")
    deadline = time.time() + 60
    while _count(db) < 6 and time.time() < deadline:
        time.sleep(0.05)
    assert _count(db) >= 6, "the sweep committed fewer than 6 runs in 60 s"
    os.killpg(child.pid, signal.SIGKILL)  # the sweep and its workers, mid-run
    child.wait(timeout=30)
    with ResultStore(db) as store:
        before = {(r.config["x"], r.seed) for r in store.records("killme")}
    assert 6 <= len(before) < 24
    res = sweep(
        runfns.logged_sleep,
        {"x": list(range(6)), "log": [str(log)], "sleep": [0.25]},
        seeds=4,
        store=db,
        workers=2,
        name="killme",
        resume=True,
    )
    assert len(res.records) == 24 and not res.failed
    assert len({r.run_key for r in res.records}) == 24
    executions = [tuple(line.split()) for line in log.read_text().splitlines()]
    for x, seed in before:  # committed before the kill: never run again
        assert executions.count((str(x), str(seed))) == 1
    assert res.ran == 24 - len(before)


def test_two_sweeps_writing_to_one_file(tmp_path):
    db = tmp_path / "shared.sqlite"
    a = _start(tmp_path, db, tmp_path / "a.log", "first")
    b = _start(tmp_path, db, tmp_path / "b.log", "second")
    assert a.wait(timeout=180) == 0 and b.wait(timeout=180) == 0
    with ResultStore(db) as store:
        assert store.sweeps() == ["first", "second"]
        assert len(store.records("first")) == 24 and len(store.records("second")) == 24
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_bad_arguments(tmp_path):
    db = tmp_path / "r.sqlite"
    with pytest.raises(ValueError, match="backend must be 'local' or 'ray'"):
        sweep(runfns.quadratic, {"x": [1]}, store=db, backend="slurm")
    with pytest.raises(ValueError, match="seeds must be a positive integer"):
        sweep(runfns.quadratic, {"x": [1]}, seeds=0, store=db)
    with pytest.raises(ValueError, match="vectorize=True needs fn.run_seeds"):
        sweep(runfns.quadratic, {"x": [1]}, store=db, vectorize=True)
    with pytest.raises(ValueError, match="max_retries must be >= 0"):
        sweep(runfns.quadratic, {"x": [1]}, store=db, max_retries=-1)


def test_tuple_values_in_a_grid_survive_the_store(tmp_path):
    res = sweep(
        runfns.quadratic, [{"x": 1.0, "shape": (2, 3)}], seeds=2, store=tmp_path / "r.sqlite", workers=1
    )
    assert res.records[0].config["shape"] == [2, 3]  # JSON keeps lists
    assert len(res.scores("loss")["x=1.0, shape=(2, 3)"]) == 2
