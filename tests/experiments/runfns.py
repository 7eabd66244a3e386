"""Module-level run functions for the sweep tests (worker processes import them by name)."""

import os
import signal
import time
from pathlib import Path


def quadratic(config, seed):
    """A deterministic metric of config and seed."""
    x = float(config["x"])
    return {"loss": (x - 1.0) ** 2 + (seed % 7) / 100, "x": x, "curves": {"trace": [x, x * 2, x * 3]}}


def logged_sleep(config, seed):
    """Sleep, then log the execution (to count repeats) and return."""
    time.sleep(float(config.get("sleep", 0.2)))
    with open(config["log"], "a") as f:
        f.write(f"{config['x']} {seed}\n")
    return {"value": float(config["x"]) + seed % 3}


def flaky(config, seed):
    """Raise on the first attempt of each run, succeed on the second."""
    marker = Path(config["dir"]) / f"{config['x']}-{seed}"
    if not marker.exists():
        marker.write_text("tried")
        raise RuntimeError(f"first attempt of x={config['x']} fails on purpose")
    return {"value": 1.0}


def always_fails(config, seed):
    raise ValueError(f"bad config x={config['x']}")


def dies_once(config, seed):
    """SIGKILL its own worker process on the first attempt (the marker says it was tried)."""
    marker = Path(config["dir"]) / f"died-{config['x']}-{seed}"
    if not marker.exists():
        marker.write_text("killed")
        os.kill(os.getpid(), signal.SIGKILL)
    return {"value": 2.0}


class Vectorized:
    """A task with run_seeds: counts its calls in a file so tests can see which path ran."""

    name = "vectorized"

    def __init__(self, log):
        self.log = log

    def __call__(self, config, seed):
        with open(self.log, "a") as f:
            f.write("single\n")
        return {"value": config["x"] * 10 + seed % 5}

    def run_seeds(self, config, seeds):
        with open(self.log, "a") as f:
            f.write(f"many {len(seeds)}\n")
        return [{"value": config["x"] * 10 + s % 5} for s in seeds]
