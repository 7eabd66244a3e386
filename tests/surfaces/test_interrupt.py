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
