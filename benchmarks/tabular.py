"""Tabular benchmark: steps per second of Q-learning, bellkit vs the loop people write with Gymnasium.

Run with ``make bench-tabular``. On FrozenLake 4x4, FrozenLake 8x8 and Taxi, in one run:

(a) the typical hand-written loop: ``env.step`` + a numpy Q-table + epsilon-greedy;
(b) bellkit's generic path (``backend="python"``) on the same Gymnasium env;
(c) the bare ``env.step`` loop with random actions (``env.action_space.sample()``), and, to show
    what the agent itself costs, ``env.step`` alone with the random actions drawn beforehand;
(d) bellkit's compiled path on the same MDP (``FiniteMDP.from_gymnasium``), 1 seed and 64 seeds.

Each is timed 3 times and the median reported. Compilation is measured separately in fresh
processes: once with an empty numba cache, once with the cache the first process left.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

ENVS = [("FrozenLake-v1", {}), ("FrozenLake-v1", {"map_name": "8x8"}), ("Taxi-v4", {})]
ALPHA, EPS, GAMMA = 0.1, 0.1, 0.99


def hand_written(env_id: str, kwargs: dict, steps: int) -> float:
    env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(0)
    Q = np.zeros((env.observation_space.n, env.action_space.n))
    s, _ = env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        a = env.action_space.sample() if rng.random() < EPS else int(np.argmax(Q[s]))
        s2, r, terminated, truncated, _ = env.step(a)
        target = r if terminated else r + GAMMA * np.max(Q[s2])
        Q[s, a] += ALPHA * (target - Q[s, a])
        s = env.reset()[0] if terminated or truncated else s2
    return steps / (time.perf_counter() - start)


def bare(env_id: str, kwargs: dict, steps: int) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def bare_precomputed(env_id: str, kwargs: dict, steps: int) -> float:
    """``env.step`` alone: the random actions are drawn before the clock starts."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.action_space.n, steps).tolist()
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def generic(env_id: str, kwargs: dict, steps: int) -> float:
    import bellkit as bk

    env = gym.make(env_id, **kwargs)
    res = bk.q_learning(
        env, steps=steps, alpha=ALPHA, epsilon=EPS, gamma=GAMMA, seed=0, backend="python", n_checkpoints=1
    )
    return steps / res.seconds


def compiled(env_id: str, kwargs: dict, steps: int, n_seeds: int) -> float:
    import bellkit as bk

    mdp = bk.FiniteMDP.from_gymnasium(gym.make(env_id, **kwargs), GAMMA)
    limit = gym.spec(env_id).max_episode_steps
    res = bk.q_learning(
        mdp,
        steps=steps,
        alpha=ALPHA,
        epsilon=EPS,
        seed=0,
        seeds=n_seeds,
        evaluate=False,
        max_episode_steps=limit,
        n_checkpoints=1,
    )
    return res.steps_per_second


def median_rate(fn, *args) -> float:
    return float(np.median([fn(*args) for _ in range(3)]))


def compile_seconds(cache_dir: str) -> float:
    """First-call overhead (compile or cache load) in a fresh process with this numba cache dir."""
    code = (
        "import time, bellkit as bk\n"
        "m = bk.examples.robot_line()\n"
        "t = time.perf_counter(); r = bk.q_learning(m, steps=1000, seed=0, evaluate=False)\n"
        "print(time.perf_counter() - t)\n"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000, help="steps for the Python loops")
    parser.add_argument("--fast-steps", type=int, default=1_000_000, help="steps per seed, compiled path")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    from rich.console import Console
    from rich.table import Table

    import bellkit as bk

    console = Console(width=200)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    console.print(f"[bold]tabular benchmark[/bold] on {machine}")
    bk.q_learning(bk.examples.robot_line(), steps=100, seed=0, seeds=2, evaluate=False)  # warm the kernel
    with tempfile.TemporaryDirectory() as cache:
        cold = compile_seconds(cache)
        warm = compile_seconds(cache)
    rows = []
    for env_id, kwargs in ENVS:
        name = env_id + ("-8x8" if kwargs.get("map_name") == "8x8" else "")
        row = {
            "env": name,
            "a_hand_written": median_rate(hand_written, env_id, kwargs, args.steps),
            "b_generic": median_rate(generic, env_id, kwargs, args.steps),
            "c_bare_step": median_rate(bare, env_id, kwargs, args.steps),
            "c_env_step_only": median_rate(bare_precomputed, env_id, kwargs, args.steps),
            "d_fast_1": median_rate(compiled, env_id, kwargs, args.fast_steps, 1),
            "d_fast_64": median_rate(compiled, env_id, kwargs, args.fast_steps, 64),
        }
        rows.append(row)
        console.print(f"{name} done")
    table = Table(title="Q-learning, steps per second (median of 3)")
    for col in (
        "env",
        "(a) hand-written",
        "(b) bellkit generic",
        "(c) bare env.step",
        "(b)/(c) cost per step",
        "env.step alone",
        "(b)/(env.step alone)",
        "(d) fast, 1 seed",
        "(d) fast, 64 seeds",
        "(d64)/(a)",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            r["env"],
            f"{r['a_hand_written']:,.0f}",
            f"{r['b_generic']:,.0f}",
            f"{r['c_bare_step']:,.0f}",
            f"{r['c_bare_step'] / r['b_generic']:.2f}x",
            f"{r['c_env_step_only']:,.0f}",
            f"{r['c_env_step_only'] / r['b_generic']:.2f}x",
            f"{r['d_fast_1'] / 1e6:.1f} M",
            f"{r['d_fast_64'] / 1e6:.1f} M",
            f"{r['d_fast_64'] / r['a_hand_written']:,.0f}x",
        )
    console.print(table)
    console.print(
        f"compile: {cold:.2f} s with an empty numba cache, {warm:.2f} s in a new process with the cache"
    )
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"machine": machine, "compile_cold_s": cold, "compile_warm_s": warm, "rows": rows}, indent=1
            )
        )


if __name__ == "__main__":
    main()
