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

# CleanRL dqn_jax.py, CartPole-v1, 100k steps, one pinned core: the figure measured for issue 14.
ISSUE_CLEANRL_CPU_S = 31.5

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

# The trained SB3 model's greedy returns over 20 seeded episodes (both SB3 children).
SB3_GREEDY_EVAL = """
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
"""

CHILD_SB3 = (
    """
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
"""
    + SB3_GREEDY_EVAL
    + """import torch
row = {"wall_s": wall, "cpu_s": cpu, "eval_mean": float(np.mean(returns)), "eval_std": float(np.std(returns))}
print(json.dumps({**row, "torch": torch.__version__, "torch_threads": torch.get_num_threads()}))
"""
)


# CleanRL's dqn_jax.py CartPole defaults (its Args dataclass); 100k steps.
CLEANRL_SETTINGS = dict(
    learning_rate=2.5e-4, buffer_size=10_000, learning_starts=10_000, batch_size=128, train_freq=10,
    gradient_steps=1, target_update_interval=500, tau=1.0, exploration_fraction=0.5,
    exploration_final_eps=0.05, gamma=0.99,
)  # fmt: skip
CLEANRL_STEPS = 100_000

CHILD_BELLKIT_CLEANRL = """
import json, os, resource, sys, time
t0 = time.perf_counter()
from bellkit.deep import DQN, DQNConfig
settings = json.loads(sys.argv[3])
num_envs = int(os.environ.get("BENCH_NUM_ENVS", "1"))
config = DQNConfig(**settings, hidden_sizes=(120, 84), loss="squared", max_grad_norm=float("inf"),
                   num_envs=num_envs)
agent = DQN(sys.argv[1], config, seed=int(sys.argv[2])).learn(int(sys.argv[4]))
ru = resource.getrusage(resource.RUSAGE_SELF)
wall, cpu = time.perf_counter() - t0, ru.ru_utime + ru.ru_stime
returns = agent.evaluate(episodes=20, seed=10_000)
last20 = sum(agent.episode_returns[-20:]) / len(agent.episode_returns[-20:])
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "last20": last20, "eval_mean": float(returns.mean())}))
"""

CHILD_SB3_CLEANRL = (
    """
import json, resource, sys, time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
torch.set_num_threads(1)
s = json.loads(sys.argv[3])
model = DQN("MlpPolicy", sys.argv[1], learning_rate=s["learning_rate"], buffer_size=s["buffer_size"],
            learning_starts=s["learning_starts"], batch_size=s["batch_size"], train_freq=s["train_freq"],
            gradient_steps=s["gradient_steps"], target_update_interval=s["target_update_interval"],
            tau=s["tau"], exploration_fraction=s["exploration_fraction"],
            exploration_final_eps=s["exploration_final_eps"], gamma=s["gamma"], max_grad_norm=1e10,
            policy_kwargs=dict(net_arch=[120, 84]), seed=int(sys.argv[2]), device="cpu")
model.learn(int(sys.argv[4]))
ru = resource.getrusage(resource.RUSAGE_SELF)
wall, cpu = time.perf_counter() - t0, ru.ru_utime + ru.ru_stime
episodes = [ep["r"] for ep in model.ep_info_buffer][-20:]
"""
    + SB3_GREEDY_EVAL
    + """row = {"wall_s": wall, "cpu_s": cpu, "last20": float(np.mean(episodes))}
print(json.dumps({**row, "eval_mean": float(np.mean(returns))}))
"""
)

# CleanRL's script targets gymnasium 0.29; these edits let it run on gymnasium 1.x unchanged otherwise
# (the vector env resets in the same step and names the final observation "final_obs"; the per-episode
# print, which reads 0.29's info layout, is skipped).
CLEANRL_PATCHES = (
    (
        "for i in range(args.num_envs)]\n    )",
        "for i in range(args.num_envs)],\n        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,\n    )",
    ),
    ('infos["final_observation"]', 'infos["final_obs"]'),
    ('        if "final_info" in infos:\n', "        if False:\n"),
)


def cleanrl_run(
    repo: Path, seed: int, script: str = "dqn_jax.py", steps: int = CLEANRL_STEPS, extra: tuple = ()
) -> dict:
    """A CleanRL script (gymnasium-1.x edits only) in a fresh process on one core; whole-process CPU.

    ``extra``: more ``(old, new)`` edits the script needs (c51_jax.py: jax's renamed ``clip`` keywords).
    """
    import resource
    import shutil
    import tempfile

    source = (repo / "cleanrl" / script).read_text()
    for old, new in (*CLEANRL_PATCHES, *extra):
        if old not in source:
            raise RuntimeError(f"CleanRL's {script} has changed; cannot apply the edit for {old!r}")
        source = source.replace(old, new)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        shutil.copytree(repo / "cleanrl_utils", work / "cleanrl_utils")
        (work / "cleanrl_gym1.py").write_text(source)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        out = subprocess.run(
            ["taskset", "-c", "0", sys.executable, "cleanrl_gym1.py", "--total-timesteps",
             str(steps), "--seed", str(seed)],
            cwd=work, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(work)},
        )  # fmt: skip
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def child_args(code: str, args: list[str], pin: bool = True, env: dict | None = None) -> dict:
    cmd = [sys.executable, "-c", code, *args]
    if pin:
        cmd = ["taskset", "-c", "0", *cmd]
    out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})})
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-2000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def cleanrl_settings(seeds: int, cleanrl_repo: Path | None, cleanrl_seeds: int, cache: Path) -> dict:
    """bellkit's agent vs SB3 (and CleanRL when its clone is given) at CleanRL's CartPole settings."""
    settings = json.dumps(CLEANRL_SETTINGS)
    steps = str(CLEANRL_STEPS)
    warm = {"BELLKIT_XLA_CACHE": str(cache)}
    child_args(CHILD_BELLKIT_CLEANRL, ["CartPole-v1", "0", settings, "20000"], env=warm)  # fill the cache
    rows = []
    for seed in range(seeds):
        ours = child_args(CHILD_BELLKIT_CLEANRL, ["CartPole-v1", str(seed), settings, steps], env=warm)
        theirs = child_args(CHILD_SB3_CLEANRL, ["CartPole-v1", str(seed), settings, steps])
        rows.append({"seed": seed, "bellkit": ours, "sb3": theirs})
        print(
            f"CleanRL settings seed {seed}: bellkit {ours['cpu_s']:5.1f} CPU s "
            f"(last 20 {ours['last20']:5.1f}, greedy {ours['eval_mean']:5.1f}) | "
            f"SB3 {theirs['cpu_s']:5.1f} CPU s (last 20 {theirs['last20']:5.1f}, "
            f"greedy {theirs['eval_mean']:5.1f})",
            flush=True,
        )
    cold = child_args(
        CHILD_BELLKIT_CLEANRL, ["CartPole-v1", "0", settings, steps], env={"BELLKIT_XLA_CACHE": "off"}
    )
    print(f"CleanRL settings, bellkit without the compilation cache: {cold['cpu_s']:.1f} CPU s", flush=True)
    out: dict = {"runs": rows, "bellkit_cold_cache": cold}
    med = {k: float(np.median([r[k]["cpu_s"] for r in rows])) for k in ("bellkit", "sb3")}
    out["median_cpu_s"] = med
    out["sb3_over_bellkit"] = med["sb3"] / med["bellkit"]
    out["returns_last20"] = {k: float(np.mean([r[k]["last20"] for r in rows])) for k in ("bellkit", "sb3")}
    out["returns_greedy"] = {k: float(np.mean([r[k]["eval_mean"] for r in rows])) for k in ("bellkit", "sb3")}
    if cleanrl_repo is not None:
        peer = [cleanrl_run(cleanrl_repo, seed) for seed in range(1, cleanrl_seeds + 1)]
        out["cleanrl_runs"] = peer
        out["median_cpu_s"]["cleanrl"] = float(np.median([p["cpu_s"] for p in peer]))
        out["cleanrl_over_bellkit"] = out["median_cpu_s"]["cleanrl"] / med["bellkit"]
        print("CleanRL dqn_jax.py: " + ", ".join(f"{p['cpu_s']:.1f}" for p in peer) + " CPU s", flush=True)
    else:
        out["cleanrl_over_bellkit_issue_figure"] = ISSUE_CLEANRL_CPU_S / med["bellkit"]
    print(
        f"CleanRL settings: median CPU bellkit {med['bellkit']:.1f} s, SB3 {med['sb3']:.1f} s "
        f"(SB3/bellkit {out['sb3_over_bellkit']:.2f}x)"
        + (
            f", CleanRL {out['median_cpu_s']['cleanrl']:.1f} s "
            f"(CleanRL/bellkit {out['cleanrl_over_bellkit']:.2f}x)"
            if "cleanrl" in out["median_cpu_s"]
            else ""
        )
        + f"; mean return of the last 20 episodes bellkit {out['returns_last20']['bellkit']:.1f}, "
        f"SB3 {out['returns_last20']['sb3']:.1f}",
        flush=True,
    )
    return out


CHILD_BREAKDOWN = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
import jax
from bellkit.deep import DQN, DQNConfig
from bellkit.deep.networks import mlp_q
imports = time.perf_counter() - t0
settings = json.loads(sys.argv[1])
config = DQNConfig(**settings, hidden_sizes=(120, 84), loss="squared", max_grad_norm=float("inf"))
t = time.perf_counter(); agent = DQN("CartPole-v1", config, seed=0); init = time.perf_counter() - t
spent = {"env": 0.0, "device": 0.0}
catch_up, env_step = agent._catch_up, agent.env.step
def timed_catch_up(train, next_act):
    t = time.perf_counter(); loss = catch_up(train, next_act); loss = float(loss)
    spent["device"] += time.perf_counter() - t
    return loss
def timed_env_step(actions):
    t = time.perf_counter(); out = env_step(actions); spent["env"] += time.perf_counter() - t
    return out
agent._catch_up, agent.env.step = timed_catch_up, timed_env_step
t = time.perf_counter(); agent.learn(int(sys.argv[2])); learn = time.perf_counter() - t
# floors: the same work alone
core, state = agent.core, agent.state
gradient = jax.jit(core.gradient_step, donate_argnums=0)
state, loss = gradient(state); loss.block_until_ready()
times = []
for _ in range(300):
    t = time.perf_counter(); state, loss = gradient(state); loss.block_until_ready()
    times.append(time.perf_counter() - t)
phases = len(agent.losses)
weights = core.host_weights(np.asarray(state.params)); obs = np.zeros((1, 4), np.float32)
t = time.perf_counter()
for _ in range(2000): np.argmax(mlp_q(weights, obs, np), axis=1)
act_us = (time.perf_counter() - t) / 2000 * 1e6
from bellkit.deep.host_envs import HostEnvs
from bellkit.deep.host_envs import Replayable as _Replayable
from bellkit.gym_make import make_env
envs = HostEnvs([_Replayable(make_env("CartPole-v1"))]); envs.reset(seed=0)
actions = np.random.default_rng(0).integers(2, size=(20_000, 1))
t = time.perf_counter()
for a in actions: envs.step(a)
env_us = (time.perf_counter() - t) / 20_000 * 1e6
print(json.dumps({
    "imports_s": imports, "init_s": init, "learn_s": learn, "env_s": spent["env"],
    "device_s": spent["device"], "host_s": learn - spent["env"] - spent["device"], "phases": phases,
    "floor_gradient_step_us": float(np.median(times)) * 1e6,
    "floor_training_s": float(np.median(times)) * phases,
    "floor_env_step_us": env_us, "floor_act_us": act_us,
}))
"""


def breakdown(cache: Path) -> dict:
    """Where the agent's time goes at CleanRL's settings, next to a floor for each part."""
    settings = json.dumps(CLEANRL_SETTINGS)
    out = {}
    for label, env in (("cold", {"BELLKIT_XLA_CACHE": "off"}), ("warm", {"BELLKIT_XLA_CACHE": str(cache)})):
        row = child_args(CHILD_BREAKDOWN, [settings, str(CLEANRL_STEPS)], env=env)
        out[label] = row
        print(
            f"breakdown ({label} compilation cache): imports {row['imports_s']:.1f} s, "
            f"DQN() {row['init_s']:.1f} s, "
            f"learn {row['learn_s']:.1f} s = env {row['env_s']:.1f} s (floor "
            f"{row['floor_env_step_us'] * CLEANRL_STEPS / 1e6:.1f}) + device calls {row['device_s']:.1f} s "
            f"({row['phases']} training phases; gradient steps alone {row['floor_training_s']:.1f} s) "
            f"+ host loop {row['host_s']:.1f} s (greedy forward {row['floor_act_us']:.0f} us a step)",
            flush=True,
        )
    return out


def vector_envs(cache: Path) -> dict:
    """bellkit's agent at CleanRL's settings with 1, 4 and 8 envs (same counters), one seed, pinned."""
    settings = json.dumps(CLEANRL_SETTINGS)
    out = {}
    for n in (1, 4, 8):
        run = child_args(
            CHILD_BELLKIT_CLEANRL, ["CartPole-v1", "0", settings, str(CLEANRL_STEPS)],
            env={"BELLKIT_XLA_CACHE": str(cache), "BENCH_NUM_ENVS": str(n)},
        )  # fmt: skip
        run["env_steps_per_cpu_s"] = CLEANRL_STEPS / run["cpu_s"]
        out[n] = run
        print(
            f"{n} env(s): {run['cpu_s']:.1f} CPU s, {run['env_steps_per_cpu_s']:.0f} env steps per CPU s, "
            f"last 20 episodes {run['last20']:.1f}",
            flush=True,
        )
    return out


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
        "--skip",
        default="",
        help="sections to skip: cleanrl,breakdown,envs,dispatch,cartpole,unpinned,compiled,others",
    )
    parser.add_argument("--json", default=None)
    parser.add_argument(
        "--cleanrl", type=Path, default=None, help="a clone of vwxyzjn/cleanrl to run as the peer"
    )
    parser.add_argument("--cleanrl-seeds", type=int, default=2)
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
    import tempfile

    cache = Path(tempfile.mkdtemp(prefix="bellkit-xla-"))
    if "cleanrl" not in skip:
        report["cleanrl_settings"] = cleanrl_settings(args.seeds, args.cleanrl, args.cleanrl_seeds, cache)
    if "breakdown" not in skip:
        report["breakdown"] = breakdown(cache)
    if "envs" not in skip:
        report["vector_envs"] = vector_envs(cache)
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
        unpinned = None
        if "unpinned" not in skip:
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
