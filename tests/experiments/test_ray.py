"""Ray backend smoke test on a local cluster (about 10-20 s: Ray's start-up)."""

import subprocess
import time

import pytest

ray = pytest.importorskip("ray", reason="the Ray backend needs Ray: pip install 'bellkit[ray]'")

from bellkit.experiments import ResultStore, sweep  # noqa: E402
from tests.experiments import runfns  # noqa: E402

pytestmark = [
    pytest.mark.ray,
    pytest.mark.xdist_group(
        "ray"
    ),  # with the other Ray tests: one cluster at a time (make test: --dist loadgroup)
    pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning"),  # pgrep
]


def ray_processes():
    out = subprocess.run(["pgrep", "-f", "ray/core/src/ray/(raylet|gcs)"], capture_output=True, text=True)
    return [line for line in out.stdout.split() if line]


def test_ray_sweep_retries_a_killed_worker_and_leaves_nothing_behind(tmp_path):
    assert not ray.is_initialized()
    before = ray_processes()
    db = tmp_path / "ray.sqlite"
    grid = {"x": [1, 2], "dir": [str(tmp_path)]}
    res = sweep(runfns.dies_once, grid, seeds=2, store=db, backend="ray", workers=2, max_retries=2)
    assert len(res.records) == 4 and not res.failed
    assert all(r.metrics == {"value": 2.0} for r in res.records)
    assert len(list(tmp_path.glob("died-*"))) == 4  # every run's worker was killed once, then retried
    with ResultStore(db) as store:
        assert len(store) == 4  # recorded once each
    plain = sweep(runfns.quadratic, {"x": [0.0, 3.0]}, seeds=3, store=db, backend="ray", workers=2)
    local = sweep(runfns.quadratic, {"x": [0.0, 3.0]}, seeds=3, store=tmp_path / "local.sqlite", workers=2)
    assert [r.metrics for r in plain.records] == [r.metrics for r in local.records]
    failing = sweep(
        runfns.always_fails, {"x": [5]}, seeds=1, store=db, backend="ray", workers=1, max_retries=1
    )
    assert failing.failed and "ValueError: bad config x=5" in failing.failed[0].error
    assert failing.failed[0].attempts == 2
    assert not ray.is_initialized()
    # Ours are gone; Ray processes that were already running (another user's) may end meanwhile.
    deadline = time.time() + 20
    while set(ray_processes()) - set(before) and time.time() < deadline:
        time.sleep(0.5)
    assert set(ray_processes()) <= set(before)
