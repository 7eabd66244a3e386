"""DQN benchmark: bellkit vs Stable-Baselines3 with RL-Zoo's tuned hyperparameters, in one run.

Run with ``make bench-dqn`` (it installs SB3 and torch 2.13 CPU into ``.bench-deep-venv``).

1. CartPole-v1, RL-Zoo's DQN settings (50k steps, lr 2.3e-3, batch 64, buffer 100k, learning_starts
   1000, gamma 0.99, target_update_interval 10, train_freq 256, gradient_steps 128, exploration
   fraction 0.16, final epsilon 0.04, net 256-256), for each seed: bellkit's Gymnasium agent and SB3's
   DQN, each in its own fresh process pinned to one core with ``taskset -c 0`` (imports and
   compilation included), measuring the process's CPU seconds and wall seconds, then the mean greedy
   return over 20 evaluation episodes. Seed 0 is also run unpinned (XLA and torch then use both
   cores), for reference.
2. bellkit's compiled path: 16 seeds of the same configuration in one call on the JAX CartPole,
   wall seconds, compared with the median wall time of one SB3 run.
3. Acrobot-v1 and MountainCar-v0 with RL-Zoo's settings for them, bellkit only, 3 seeds, against
   RL-Zoo's published DQN scores (benchmark.md: mean +- std over evaluation episodes).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# RL-Zoo benchmark.md (rl-baselines3-zoo), DQN rows: mean and std of the evaluation return.
PUBLISHED = {
    "CartPole-v1": (500.0, 0.0),
    "Acrobot-v1": (-76.639, 11.752),
    "MountainCar-v0": (-100.849, 9.925),
}

CHILD_BELLKIT = """
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from bellkit.deep import DQN, RL_ZOO
env_id, seed = sys.argv[1], int(sys.argv[2])
config, steps = RL_ZOO[env_id]
agent = DQN(env_id, config, seed=seed).learn(steps)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
returns = agent.evaluate(episodes=20, seed=10_000)
row = {"wall_s": wall, "cpu_s": cpu, "eval_mean": float(returns.mean()), "eval_std": float(returns.std())}
print(json.dumps(row))
"""

CHILD_SB3 = """
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN
seed = int(sys.argv[2])
model = DQN("MlpPolicy", sys.argv[1], learning_rate=2.3e-3, batch_size=64, buffer_size=100_000,
            learning_starts=1000, gamma=0.99, target_update_interval=10, train_freq=256, gradient_steps=128,
            exploration_fraction=0.16, exploration_final_eps=0.04, policy_kwargs=dict(net_arch=[256, 256]),
            seed=seed, device="cpu")
model.learn(50_000)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
env = gym.make(sys.argv[1])
returns = []
for ep in range(20):
    obs, _ = env.reset(seed=10_000 + ep)
    done, total = False, 0.0
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, r, term, trunc, _ = env.step(int(action))
        total += r
        done = term or trunc
    returns.append(total)
import torch
row = {"wall_s": wall, "cpu_s": cpu, "eval_mean": float(np.mean(returns)), "eval_std": float(np.std(returns))}
print(json.dumps({**row, "torch": torch.__version__, "torch_threads": torch.get_num_threads()}))
"""


def child(code: str, env_id: str, seed: int, pin: bool = True) -> dict:
    """Run one training in a fresh process, pinned to one core unless ``pin`` is False."""
    cmd = [sys.executable, "-c", code, env_id, str(seed)]
    if pin:
        cmd = ["taskset", "-c", "0", *cmd]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def compiled(seeds: int) -> dict:
    from bellkit.deep import RL_ZOO, train_many

    config, steps = RL_ZOO["CartPole-v1"]
    t0 = time.perf_counter()
    res = train_many(config, "CartPole-v1", range(seeds), steps, eval_episodes=20)
    wall = time.perf_counter() - t0
    means = res.eval_returns.mean(axis=1)
    return {
        "seeds": seeds,
        "wall_s": wall,
        "eval_means": means.tolist(),
        "solved_475": int((means >= 475).sum()),
    }


def dispatch(steps: int = 20_000) -> dict:
    """Per-step cost of the agent outside the env: DQN.learn with no training vs the bare vector env."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode

    from bellkit.deep import DQN, DQNConfig

    out = {}
    for n_envs in (1, 8):
        cfg = DQNConfig(learning_starts=10**9, num_envs=n_envs, buffer_size=100_000)
        agent = DQN("CartPole-v1", cfg, seed=0)
        agent.learn(2 * n_envs)  # compile
        times = []
        for rep in range(3):
            agent = DQN("CartPole-v1", cfg, seed=rep)
            agent.learn(2 * n_envs)
            agent.total_steps = None
            t0 = time.perf_counter()
            agent.learn(steps)
            times.append(time.perf_counter() - t0)
        vec = gym.make_vec(
            "CartPole-v1",
            num_envs=n_envs,
            vectorization_mode="sync",
            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        )
        vec.reset(seed=0)
        rng = np.random.default_rng(0)
        actions = rng.integers(2, size=(steps // n_envs, n_envs))
        bare = []
        for _ in range(3):
            t0 = time.perf_counter()
            for a in actions:
                vec.step(a)
            bare.append(time.perf_counter() - t0)
        calls = steps // n_envs
        agent_us = float(np.median(times)) / calls * 1e6
        bare_us = float(np.median(bare)) / calls * 1e6
        out[n_envs] = {
            "agent_us_per_call": agent_us,
            "env_us_per_call": bare_us,
            "overhead_us": agent_us - bare_us,
        }
        print(
            f"dispatch, {n_envs} env(s): {agent_us:.1f} us per env.step call with the agent, "
            f"{bare_us:.1f} us bare: {agent_us - bare_us:.1f} us of agent per call "
            f"({(agent_us - bare_us) / n_envs:.1f} per env step)",
            flush=True,
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--compiled-seeds", type=int, default=16)
    parser.add_argument("--other-seeds", type=int, default=3)
    parser.add_argument(
        "--skip", default="", help="comma-separated sections to skip: cartpole,compiled,others"
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    import jax

    report: dict = {
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "jax": jax.__version__,
        }
    }
    if "dispatch" not in skip:
        report["dispatch"] = dispatch()
    if "cartpole" not in skip:
        rows = []
        for seed in range(args.seeds):
            ours = child(CHILD_BELLKIT, "CartPole-v1", seed)
            theirs = child(CHILD_SB3, "CartPole-v1", seed)
            rows.append({"seed": seed, "bellkit": ours, "sb3": theirs})
            print(
                f"CartPole seed {seed}: bellkit {ours['eval_mean']:6.1f} in {ours['cpu_s']:6.1f} CPU s "
                f"({ours['wall_s']:5.1f} wall) | SB3 {theirs['eval_mean']:6.1f} in "
                f"{theirs['cpu_s']:6.1f} CPU s ({theirs['wall_s']:5.1f} wall)",
                flush=True,
            )
        unpinned = {
            "bellkit": child(CHILD_BELLKIT, "CartPole-v1", 0, pin=False),
            "sb3": child(CHILD_SB3, "CartPole-v1", 0, pin=False),
        }
        print(
            f"CartPole seed 0 unpinned: bellkit {unpinned['bellkit']['cpu_s']:.1f} CPU s "
            f"({unpinned['bellkit']['wall_s']:.1f} wall), SB3 {unpinned['sb3']['cpu_s']:.1f} CPU s "
            f"({unpinned['sb3']['wall_s']:.1f} wall)",
            flush=True,
        )
        cpu_ratio = np.median([r["sb3"]["cpu_s"] for r in rows]) / np.median(
            [r["bellkit"]["cpu_s"] for r in rows]
        )
        wall_ratio = np.median([r["sb3"]["wall_s"] for r in rows]) / np.median(
            [r["bellkit"]["wall_s"] for r in rows]
        )
        solved = sum(r["bellkit"]["eval_mean"] >= 475 for r in rows)
        solved_sb3 = sum(r["sb3"]["eval_mean"] >= 475 for r in rows)
        report["cartpole"] = {
            "runs": rows,
            "unpinned_seed0": unpinned,
            "cpu_ratio_sb3_over_bellkit": cpu_ratio,
            "wall_ratio_sb3_over_bellkit": wall_ratio,
            "bellkit_solved_475": solved,
            "sb3_solved_475": solved_sb3,
        }
        print(
            f"CartPole: median CPU SB3/bellkit = {cpu_ratio:.2f}x, wall {wall_ratio:.2f}x; "
            f">= 475 on {solved}/{len(rows)} seeds (SB3 {solved_sb3}/{len(rows)})",
            flush=True,
        )
    if "compiled" not in skip:
        comp = compiled(args.compiled_seeds)
        report["compiled"] = comp
        line = (
            f"compiled: {comp['seeds']} seeds in {comp['wall_s']:.1f} s wall, >= 475 on {comp['solved_475']}"
        )
        if "cartpole" in report:
            sb3_wall = float(np.median([r["sb3"]["wall_s"] for r in report["cartpole"]["runs"]]))
            comp["sb3_one_run_wall_s"] = sb3_wall
            line += f"; one SB3 run: {sb3_wall:.1f} s (ratio {comp['wall_s'] / sb3_wall:.2f})"
        print(line, flush=True)
    if "others" not in skip:
        for env_id in ("Acrobot-v1", "MountainCar-v0"):
            runs = [child(CHILD_BELLKIT, env_id, seed) for seed in range(args.other_seeds)]
            mean, std = PUBLISHED[env_id]
            inside = sum(mean - std <= r["eval_mean"] <= mean + std or r["eval_mean"] > mean for r in runs)
            report[env_id] = {"runs": runs, "published": [mean, std], "within_or_above": inside}
            print(
                f"{env_id}: bellkit "
                + ", ".join(f"{r['eval_mean']:.1f}" for r in runs)
                + f" (published {mean} +- {std}); within the interval or above on {inside}/{len(runs)}; "
                + "CPU s "
                + ", ".join(f"{r['cpu_s']:.0f}" for r in runs),
                flush=True,
            )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
