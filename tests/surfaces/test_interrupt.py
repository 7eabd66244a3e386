"""Ctrl-C means stop, now, in every compiled driver (issue 41, class 2).

Each driver runs in a real process started as a shell starts it (SIGINT at its default), gets a
real SIGINT while its compiled work runs (or compiles), and must exit 130 with one line and no
crash. The bound is a hang detector (the work itself would take minutes); how fast the exit is
on a quiet machine is benchmarks/responsiveness.py's figure.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from tests.surfaces.test_cli import AS_A_SHELL_STARTS_IT

HANG_S = 30.0

DRIVERS = {
    "explore": (
        ["explore", "riverswim", "--agents", "mbie,psrl,ucrl2", "--steps", "2000000", "--seeds", "64"],
        "explore",
    ),
    "learn": (["learn", "q_learning", "FrozenLake-v1", "--steps", "50000000", "--seeds", "16"], "learn"),
    "dqn": (["dqn", "train", "CartPole-v1", "--compiled", "--seeds", "4", "--steps", "200000"], "dqn train"),
    "solve": (["solve", "random:2000000x4x10", "--tol", "1e-12", "--seed", "0"], "solve"),
}


def _interrupt(args: list[str], after: float, tmp_path) -> tuple[subprocess.CompletedProcess, float]:
    proc = subprocess.Popen(
        [sys.executable, "-c", AS_A_SHELL_STARTS_IT, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env={"BELLKIT_XLA_CACHE": "off", **os.environ},
    )
    time.sleep(after)
    assert proc.poll() is None, f"{args[0]} finished before the signal: {proc.communicate()}"
    proc.send_signal(signal.SIGINT)
    start = time.monotonic()
    try:
        out, err = proc.communicate(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"bellkit {args[0]} was still running {HANG_S:.0f} s after Ctrl-C: {err[-2000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, out, err), time.monotonic() - start


@pytest.mark.slow
@pytest.mark.parametrize(
    ("driver", "after"),
    [("explore", 8.0), ("learn", 8.0), ("dqn", 4.0), ("dqn", 10.0), ("solve", 14.0)],
    ids=["explore-running", "learn-running", "dqn-importing-or-compiling", "dqn-running", "solve-sweeping"],
)
def test_ctrl_c_stops_a_compiled_driver_at_once(driver, after, tmp_path):
    if driver == "dqn":
        pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    args, name = DRIVERS[driver]
    out, _ = _interrupt(args, after, tmp_path)
    assert out.returncode == 130, (out.returncode, out.stderr[-2000:])  # not -11 (SIGSEGV) or -6
    lines = out.stderr.strip().splitlines()
    assert lines[-1] in (f"bellkit {name}: interrupted", "bellkit: interrupted"), out.stderr[-2000:]
    assert "Traceback" not in out.stderr and "FATAL" not in out.stderr, out.stderr[-2000:]


def test_a_swallowed_ctrl_c_is_still_honoured():
    """A library callback that eats KeyboardInterrupt (JAX's gc hook does) cannot lose the Ctrl-C."""
    code = (
        "import signal, threading, time\n"
        "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})\n"  # as a shell starts it: a
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"  # worker may ignore SIGINT
        "from bellkit import _interrupt\n"
        "_interrupt.install()\n"
        "try:\n"
        "    signal.raise_signal(signal.SIGINT)\n"
        "except KeyboardInterrupt:\n"
        "    pass  # swallowed, as a callback would\n"
        "try:\n"
        "    _interrupt.interruptible('wait', time.sleep, 60)\n"
        "except KeyboardInterrupt:\n"
        "    print('stopped', _interrupt.requested(), _interrupt.abandoned())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=HANG_S)
    assert out.stdout.strip() == "stopped True True", out.stderr


def _children(pid: int) -> set[int]:
    """The processes ``pid`` started (Linux's /proc lists them per thread)."""
    out: set[int] = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        with open(f"/proc/{pid}/task/{task}/children") as f:
            out |= {int(x) for x in f.read().split()}
    return out


def _running(pid: int) -> bool:
    """Whether ``pid`` is alive and not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.slow
def test_ctrl_c_stops_a_sweep_and_its_workers_and_says_what_is_kept(tmp_path):
    """A sweep on a process pool waited for every run in flight (minutes, here), since Python joins
    a pool's workers at exit; now its workers are stopped, the committed runs are named, and
    --resume goes on from them."""
    (tmp_path / "s.toml").write_text(
        'name = "s"\nalgorithm = "q_learning"\nenv = "FrozenLake-v1"\nseeds = 2\nmetric = "greedy_value"\n'
        '[fixed]\nsteps = 400000000\n[grid]\nalpha = ["0.1", "0.2"]\n'
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", AS_A_SHELL_STARTS_IT, "sweep", "s.toml", "--workers", "2", "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:  # the pool's workers are up
        time.sleep(0.2)
    workers = _children(proc.pid)
    time.sleep(8.0)  # into the runs (each would take minutes)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(
            f"the sweep was still running {HANG_S:.0f} s after Ctrl-C: {proc.communicate()[1][-2000:]}"
        )
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == (
        "bellkit sweep: interrupted; 0 of 4 runs are committed to s.sqlite (--resume goes on)"
    ), err[-2000:]
    time.sleep(1.0)
    alive = {pid for pid in workers if _running(pid)}
    assert not alive, f"workers {sorted(alive)} outlived the sweep"
