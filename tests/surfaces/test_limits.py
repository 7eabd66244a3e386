"""Sizes estimated against the limit that will actually stop them, and values inside their grammar.

Issue 41's classes 3 and 6: every allocation that grows with the user's input is estimated before
it is made, against the smallest of MemAvailable, the cgroup limits and RLIMIT_AS, and refused in
one line naming the size and the limit; every spec and config field is checked before work
(infinities refused where a finite number is meant).
"""

import os
import resource
import subprocess
import sys

import numpy as np
import pytest

import bellkit as bk
from bellkit._memory import memory_limit


def _bellkit(*args: str, limit_as: int | None = None, tmp_path=None) -> subprocess.CompletedProcess[str]:
    def preexec() -> None:
        if limit_as is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_as, resource.RLIM_INFINITY))

    return subprocess.run(
        [sys.executable, "-m", "bellkit", *args],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=preexec,
        cwd=tmp_path,
        env={**os.environ, "BELLKIT_XLA_CACHE": "off"},
    )


def _one_line_refusal(out: subprocess.CompletedProcess[str], *fragments: str) -> str:
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    assert "Traceback" not in out.stderr and "MemoryError" not in out.stderr, out.stderr[-2000:]
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def test_an_address_space_limit_is_the_limit_that_counts(tmp_path):
    """prlimit --as=1.5 GB: the estimate must be against RLIMIT_AS, not the machine's free memory."""
    out = _bellkit("solve", "random:2000000x4x10", limit_as=1_500_000_000, tmp_path=tmp_path)
    _one_line_refusal(out, "needs about", "address-space limit (ulimit -v) of 1.5 GB")


def test_the_smallest_room_is_reported_with_its_source():
    avail, source = memory_limit()
    assert avail > 0 and source
    code = (
        "import resource; resource.setrlimit(resource.RLIMIT_AS, (3_000_000_000, resource.RLIM_INFINITY));"
        "from bellkit._memory import memory_limit; print(memory_limit())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "address-space limit" in out.stdout, out.stdout + out.stderr
    room = int(out.stdout.split(",")[0].strip("( "))
    assert 0 < room < 3_000_000_000


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["dqn", "train", "CartPole-v1", "--config", "hidden_sizes=50000x50000", "--steps", "100"], "DQN"),
        (["dqn", "train", "CartPole-v1", "--config", "buffer_size=1000000000", "--steps", "100"], "DQN"),
        (["bandit", "testbed", "--runs", "100000", "--steps", "10000"], "100,000 runs x 10,000 steps"),
    ],
    ids=["dqn-network", "dqn-buffer", "bandit-runs-steps"],
)
def test_allocations_that_grow_with_the_input_are_estimated_first(args, fragment, tmp_path):
    if args[0] == "dqn":
        pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    out = _bellkit(*args, tmp_path=tmp_path)
    _one_line_refusal(out, fragment, "needs about", "is available")


def test_dqn_under_an_address_space_limit_is_refused_not_hung(tmp_path):
    pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    args = ["dqn", "train", "CartPole-v1", "--config", "hidden_sizes=100000x100000", "--steps", "100"]
    out = _bellkit(*args, limit_as=8_000_000_000, tmp_path=tmp_path)
    _one_line_refusal(out, "needs about", "address-space limit")


def test_backward_induction_refuses_a_horizon_whose_history_cannot_fit():
    with pytest.raises(ValueError, match=r"horizon 1,000,000,000 .* needs about .* GB of memory"):
        bk.backward_induction(bk.examples.robot_line(), horizon=10**9)


# ------------------------------------------------------------------ values outside their grammar


def test_an_infinite_spec_parameter_is_refused_before_work():
    with pytest.raises(ValueError, match=r"mbie-eb:inf.*must be a finite number, got inf"):
        bk.exploration.run(bk.examples.riverswim(), "mbie-eb:inf", 100, seeds=1)
    out = _bellkit("explore", "riverswim", "--agents", "mbie-eb:inf", "--steps", "100", "--seeds", "1")
    _one_line_refusal(out, "mbie-eb:inf", "finite")


def test_infinite_and_degenerate_dqn_settings_are_refused_at_the_config():
    pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    from bellkit.deep import DQNConfig

    with pytest.raises(ValueError, match="QR-DQN needs n_atoms >= 2"):
        DQNConfig(distributional="qr", n_atoms=1)
    with pytest.raises(ValueError, match="DQNConfig.learning_rate must be a finite number"):
        DQNConfig(learning_rate=float("inf"))


@pytest.mark.parametrize("bad", [5.0, -1.0, float("nan")])
def test_the_bandit_estimators_refuse_target_probabilities_outside_0_1(bad):
    log = bk.ope.BanditLog(np.array([0, 1, 0]), np.array([1.0, 0.0, 1.0]), np.array([0.5, 0.5, 0.5]))
    rows = np.array([[0.5, 0.5], [bad, 1.0 - bad], [1.0, 0.0]])
    for spec in ("ipw", "snipw", "dr"):
        with pytest.raises(ValueError, match="action_dist row 1 is not a probability distribution"):
            bk.ope.evaluate(log, rows, [spec], reward_model=np.zeros((3, 2)))


def test_a_transition_index_out_of_range_raises_index_error():
    data = bk.collect(bk.examples.robot_line(), "random", steps=3, seed=0)
    assert len(data[2]) == 1 and len(data[-3]) == 1
    assert int(data[-1].s[0]) == int(data.s[2])
    for i in (3, 5, -4):
        with pytest.raises(IndexError, match=f"transition {i} is out of range for 3 transitions"):
            data[i]


def test_a_sweep_file_with_a_bad_seed_count_is_one_line(tmp_path):
    sweep = tmp_path / "bad.toml"
    sweep.write_text(
        'name = "bad"\nalgorithm = "q_learning"\nenv = "robot-line"\nseeds = "two"\n[grid]\nsteps = [100]\n'
    )
    _one_line_refusal(_bellkit("sweep", str(sweep), tmp_path=tmp_path), "seeds must be", "'two'")
    sweep.write_text(
        'name = "bad"\nalgorithm = "q_learning"\nenv = "robot-line"\nseeds = [1, "x"]\n[grid]\nsteps = [100]\n'
    )
    _one_line_refusal(_bellkit("sweep", str(sweep), tmp_path=tmp_path), "seed must be", "'x'")
