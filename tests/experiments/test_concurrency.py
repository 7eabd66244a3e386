"""Sweeps under concurrency: claims in the store, refusals, stale claims, orphaned workers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bellkit.experiments import ResultStore, sweep
from bellkit.experiments.store import RunRecord
from tests.experiments import runfns
from tests.experiments.test_sweep import _count, _start


def _wait_for_commits(db, n, timeout=60.0):
    deadline = time.time() + timeout
    while _count(db) < n and time.time() < deadline:
        time.sleep(0.05)
    assert _count(db) >= n, f"fewer than {n} runs committed in {timeout} s"


def _record(key: str, status: str, value: float) -> RunRecord:
    return RunRecord(sweep="s", run_key=key, config={"x": 1}, seed=1, seed_index=0, status=status,
                     metrics={"v": value}, finished=time.time())  # fmt: skip


def test_claims_are_exclusive_and_stale_ones_are_taken_over(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        a, b = store.new_owner(), store.new_owner()
        assert store.claim("s", a, ["k1", "k2"]) == ["k1", "k2"]
        assert store.claim("s", b, ["k1", "k2", "k3"]) == ["k3"]  # a holds k1, k2 and is alive
        # A claim by a process that no longer exists is stale.
        dead = subprocess.run(
            [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
        )
        pid = int(dead.stdout)
        store._conn.execute("UPDATE claims SET pid = ? WHERE owner = ?", (pid, a))
        assert store.claim("s", b, ["k1"]) == ["k1"]
        # An expired lease is stale too, whatever the owner.
        store._conn.execute("UPDATE claims SET lease_until = 0 WHERE run_key = 'k2'")
        assert store.claim("s", b, ["k2"]) == ["k2"]


def test_a_committed_ok_row_is_never_replaced(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.commit([_record("k", "failed", 0.0)])
        store.commit([_record("k", "ok", 1.0)])  # a retry replaces a failure
        store.commit([_record("k", "ok", 2.0)])  # but nothing replaces a success
        store.commit([_record("k", "failed", 3.0)])
        (rec,) = store.records("s")
        assert rec.status == "ok" and rec.metrics == {"v": 1.0}


@pytest.mark.slow
def test_two_resuming_sweeps_on_one_store_share_the_work(tmp_path):
    db, log = tmp_path / "shared.sqlite", tmp_path / "executions.log"
    a = _start(tmp_path, db, log, "together", "resume")
    b = _start(tmp_path, db, log, "together", "resume")
    assert a.wait(timeout=240) == 0 and b.wait(timeout=240) == 0
    executions = log.read_text().splitlines()
    assert len(executions) == 24 and len(set(executions)) == 24  # every run once, none twice
    with ResultStore(db) as store:
        records = store.records("together")
        assert len(records) == 24 and not store.claims("together")
        workers = {r.worker.split(":")[1] for r in records}
    assert len(workers) >= 2  # both sweeps' workers did some of it


@pytest.mark.slow
def test_a_second_sweep_without_resume_refuses_at_once(tmp_path):
    db, log = tmp_path / "busy.sqlite", tmp_path / "executions.log"
    first = _start(tmp_path, db, log, "busy")
    _wait_for_commits(db, 1)
    with pytest.raises(ValueError, match="is being run by .* pass resume=True"):
        sweep(runfns.logged_sleep, {"x": [0], "log": [str(log)]}, seeds=1, store=db, name="busy")
    # At once: the refusal came while the first sweep was still working, not after it finished.
    assert first.poll() is None and _count(db) < 24
    assert first.wait(timeout=240) == 0
    with ResultStore(db) as store:
        assert len(store.records("busy")) == 24
    assert len(log.read_text().splitlines()) == 24


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to list the pool's worker processes")
def test_pool_workers_exit_when_the_sweep_is_killed(tmp_path):
    db, log = tmp_path / "orphans.sqlite", tmp_path / "executions.log"
    parent = _start(tmp_path, db, log, "orphans")
    _wait_for_commits(db, 2)
    workers = [p for p in _children(parent.pid) if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text()]
    assert workers, "no pool workers found"
    os.kill(parent.pid, signal.SIGKILL)  # the sweep only, not its process group
    parent.wait(timeout=30)
    deadline = time.time() + 10
    while any(_alive(p) for p in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in workers), "pool workers outlived the sweep by 10 s"
    # The dead sweep's claims are stale: a resumed sweep takes them over and finishes the grid.
    res = sweep(runfns.logged_sleep, {"x": list(range(6)), "log": [str(log)], "sleep": [0.25]}, seeds=4,
                store=db, workers=2, name="orphans", resume=True)  # fmt: skip
    assert len(res.records) == 24 and not res.failed


def test_processes_opening_a_new_store_at_once_all_succeed(tmp_path):
    """Processes creating one store at the same moment all open it.

    Creating a store switches a new file to WAL; while it is still in rollback mode, a process that
    holds a read lock and wants to write gets "database is locked" at once, without SQLite's busy
    timeout (once seen in CI as "not a bellkit results database"). The race depends on timing, so
    this starts many processes on fresh files, several times.
    """
    code = (
        "import sys, time\n"
        "from bellkit.experiments import ResultStore\n"
        "t0 = float(sys.argv[2])\n"
        "while time.time() < t0: pass\n"
        "ResultStore(sys.argv[1]).close()\n"
    )
    for attempt in range(3):
        path = tmp_path / f"fresh{attempt}.sqlite"
        start = time.time() + 2.5
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", code, str(path), str(start)], stderr=subprocess.PIPE, text=True
            )
            for _ in range(10)
        ]
        errors = [p.communicate(timeout=120)[1] for p in procs]
        assert [p.returncode for p in procs] == [0] * 10, [e for e in errors if e]
