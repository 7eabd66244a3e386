"""DQN's tricks and deep exploration (issue 25): CleanRL's classic-control table, DeepSea, speed.

Parts (``--parts``, comma-separated):

``table``
    CleanRL's classic-control settings (``dqn_jax.py``/``c51_jax.py`` defaults: 500k steps, lr
    2.5e-4, buffer 10,000, learning_starts 10,000, batch 128, train_freq 10, target every 500
    steps, epsilon 1 -> 0.05 over half the run, MLP 120-84), bellkit's ``dqn``, ``c51`` (101 atoms
    on [-100, 100] and Adam's epsilon 0.01 / 128, as ``c51_jax.py``), ``qr-dqn`` (51 quantiles) and
    ``rainbow-lite`` on the
    compiled path, ``--seeds`` seeds each, beside CleanRL's published rows (3 seeds). Each cell:
    the mean of each seed's last 100 training episodes (mean, 95% t interval, IQM over seeds) and
    the greedy evaluation.
``deepsea``
    DeepSea(N) for ``--sizes``: epsilon-greedy DQN and bootstrapped DQN with priors (K = 10,
    beta = 3), ``--deep-seeds`` seeds, compiled: episodes to first reach the treasure and the
    average regret (0.99 less the mean return per episode).
``speed``
    CPU seconds per gradient step of prioritized against uniform replay (same process), and
    bellkit's ``c51`` on the Gymnasium agent against CleanRL's ``c51_jax.py`` (``--cleanrl``, a
    clone of vwxyzjn/cleanrl; run this script with the benchmark venv's python, which has flax), each
    a fresh process pinned to one core (``benchmarks/dqn.py``'s ``cleanrl_run``).

``before_after``
    The plain DQN agent of another checkout (``--before-src <tree>/src``) against this one at
    CleanRL's CartPole settings, alternated ``--reps`` times, each pinned.

Results go to ``--json`` (one record per cell, appended as each finishes) and stdout.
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
from typing import Any

import numpy as np

CLEANRL_SETTINGS: dict[str, Any] = dict(
    learning_rate=2.5e-4, buffer_size=10_000, learning_starts=10_000, batch_size=128, train_freq=10,
    gradient_steps=1, target_update_interval=500, tau=1.0, exploration_fraction=0.5,
    exploration_final_eps=0.05, gamma=0.99, hidden_sizes=(120, 84), loss="squared",
    max_grad_norm=float("inf"),
)  # fmt: skip
CLEANRL_STEPS = 500_000

#: CleanRL's published classic-control results (docs: dqn.md, c51.md; 500k steps, 3 seeds).
CLEANRL_PUBLISHED = {
    "dqn_jax": {"CartPole-v1": 498.38, "Acrobot-v1": -88.89, "MountainCar-v0": -188.90},
    "c51_jax": {"CartPole-v1": 491.07, "Acrobot-v1": -86.74, "MountainCar-v0": -174.30},
}
SB3_CONTRIB_QRDQN_CARTPOLE = (386.0, 64.0)

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "dqn": ("dqn", {}),
    "c51": ("c51", {"n_atoms": 101, "v_min": -100.0, "v_max": 100.0, "adam_eps": 0.01 / 128}),
    "qr-dqn": ("qr-dqn", {"n_atoms": 51}),
    "rainbow-lite": ("rainbow-lite", {"n_atoms": 101, "v_min": -100.0, "v_max": 100.0}),
}


def t_interval(x: np.ndarray) -> tuple[float, float]:
    """Mean and the half-width of its 95% t interval."""
    from scipy import stats

    x = np.asarray(x, float)
    if len(x) < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))


def iqm(x: np.ndarray) -> float:
    """Interquartile mean (rliable's): the mean of the middle 50%."""
    from scipy import stats

    return float(stats.trim_mean(np.asarray(x, float), 0.25))


def emit(record: dict[str, Any], path: Path | None) -> None:
    print(json.dumps(record), flush=True)
    if path is not None:
        with path.open("a") as f:
            f.write(json.dumps(record) + "\n")


def table(envs: list[str], variants: list[str], seeds: int, steps: int, out: Path | None) -> None:
    from bellkit.deep import DQNConfig, preset, train_many

    base = DQNConfig(**CLEANRL_SETTINGS)
    for env in envs:
        for name in variants:
            kind, extra = VARIANTS[name]
            config = preset(kind, base, **extra)
            t0 = time.perf_counter()
            res = train_many(config, env, range(seeds), steps, eval_episodes=20)  # seeds 0..N-1, as published
            wall = time.perf_counter() - t0
            last100 = np.array([r[-100:].mean() for r in res.episode_return])
            evals = res.eval_returns.mean(axis=1)
            mean, half = t_interval(last100)
            emit(
                {
                    "part": "table", "env": env, "variant": name, "seeds": seeds, "steps": steps,
                    "wall_s": wall, "last100_mean": mean, "last100_ci95": half, "last100_iqm": iqm(last100),
                    "last100": last100.tolist(), "eval_mean": t_interval(evals)[0], "eval": evals.tolist(),
                },
                out,
            )  # fmt: skip


def deepsea_configs() -> dict[str, Any]:
    from bellkit.deep import DQNConfig, preset

    base = DQNConfig(
        hidden_sizes=(50, 50), learning_rate=1e-3, batch_size=32, buffer_size=10_000, learning_starts=128,
        gamma=0.99, target_update_interval=4, train_freq=1, gradient_steps=1, loss="squared",
        exploration_initial_eps=0.05, exploration_final_eps=0.05,
    )  # fmt: skip
    return {
        "epsilon-greedy": base,
        "bootstrapped": preset(
            "bootstrapped", base, ensemble=10, prior_scale=3.0, exploration_initial_eps=0.0
        ),
    }


def deepsea(sizes: list[int], seeds: int, episodes: dict[int, int], out: Path | None) -> None:
    from bellkit.deep import DeepSea, train_many

    for n in sizes:
        env = DeepSea(n)
        for name, config in deepsea_configs().items():
            eps = episodes[n]
            t0 = time.perf_counter()
            res = train_many(config, env, range(seeds), eps * n, eval_episodes=1)
            wall = time.perf_counter() - t0
            first, regret, solved = [], [], []
            for rets in res.episode_return:
                hit = np.flatnonzero(rets > 0.5)
                first.append(int(hit[0]) + 1 if hit.size else None)
                regret.append(float(env.optimal_return - rets.mean()))
                solved.append(float(rets[-100:].mean() > 0.9))
            emit(
                {
                    "part": "deepsea", "size": n, "agent": name, "seeds": seeds, "episodes": eps,
                    "wall_s": wall, "first_treasure": first, "average_regret": regret,
                    "solved_last100": solved, "eval": res.eval_returns[:, 0].tolist(),
                },
                out,
            )  # fmt: skip


def plot_deepsea(records: list[dict[str, Any]], path: Path) -> None:
    """Episodes to the first treasure against N (log scale): each seed, and the budget where none."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    colors = {"epsilon-greedy": "tab:red", "bootstrapped": "tab:blue"}
    for agent, color in colors.items():
        rows = sorted((r for r in records if r["agent"] == agent), key=lambda r: r["size"])
        for r in rows:
            found = [f for f in r["first_treasure"] if f is not None]
            missed = len(r["first_treasure"]) - len(found)
            ax.scatter([r["size"]] * len(found), found, color=color, alpha=0.7, s=18)
            if missed:
                ax.scatter([r["size"]], [r["episodes"]], marker="^", color=color, s=60, facecolors="none")
        sizes = [r["size"] for r in rows]
        medians = [np.median([r["episodes"] if f is None else f for f in r["first_treasure"]]) for r in rows]
        ax.plot(sizes, medians, color=color, label=f"{agent} (median; triangle: none within the budget)")
        bx.plot(sizes, [np.mean(r["average_regret"]) for r in rows], "o-", color=color, label=agent)
    n = np.array(sorted({r["size"] for r in records}))
    ax.plot(n, 2.0**n, "k:", label="2^N (uniform random)")
    ax.set(xlabel="N", ylabel="episodes to the first treasure", yscale="log", title="DeepSea(N)")
    bx.set(xlabel="N", ylabel="average regret per episode", ylim=(0, 1.05), title="over the whole budget")
    ax.legend(fontsize=7)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def per_cost(out: Path | None, repeats: int = 5) -> None:
    """CPU per gradient step, prioritized vs uniform replay (CleanRL's CartPole settings, full buffer)."""
    import jax
    import jax.numpy as jnp

    from bellkit.deep import DQNConfig
    from bellkit.deep import replay as rb
    from bellkit.deep.updates import DQNCore

    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {}
    for prioritized in (False, True):
        cfg = DQNConfig(**CLEANRL_SETTINGS, prioritized=prioritized)
        core = DQNCore(cfg, (4,), jnp.float32, 2)
        state = core.init(jax.random.key(0))
        n = cfg.capacity_per_env
        rows = rb.Step(
            rng.normal(size=(n, 1, 4)).astype(np.float32), rng.integers(2, size=(n, 1)).astype(np.int32),
            np.ones((n, 1), np.float32), rng.normal(size=(n, 1, 4)).astype(np.float32),
            rng.random((n, 1)) < 0.01, rng.random((n, 1)) < 0.01,
        )  # fmt: skip
        state = jax.jit(core.store_many)(state, rows, jnp.int32(n))

        def thousand(s: Any, core: DQNCore = core) -> Any:
            return jax.lax.scan(lambda c, _: core.gradient_step(c, 500_000), s, None, length=1000)

        steps = jax.jit(thousand)
        state, _ = steps(state)
        jax.block_until_ready(state)
        label = "prioritized" if prioritized else "uniform"
        for _ in range(repeats):
            c0 = time.process_time()
            state, loss = steps(state)
            jax.block_until_ready(loss)
            times.setdefault(label, []).append((time.process_time() - c0) / 1000)
    med = {k: float(np.median(v)) for k, v in times.items()}
    emit(
        {
            "part": "per_cost",
            "cpu_s_per_step": med,
            "ratio": med["prioritized"] / med["uniform"],
            "all": times,
        },
        out,
    )


CHILD_BELLKIT_C51 = """
import json, resource, sys, time
t0 = time.perf_counter()
from bellkit.deep import DQN, DQNConfig, preset
settings = json.loads(sys.argv[2])
settings["hidden_sizes"] = tuple(settings["hidden_sizes"])
config = preset("c51", DQNConfig(**settings), n_atoms=101, v_min=-100.0, v_max=100.0)
agent = DQN("CartPole-v1", config, seed=int(sys.argv[1])).learn(int(sys.argv[3]))
ru = resource.getrusage(resource.RUSAGE_SELF)
last20 = sum(agent.episode_returns[-20:]) / len(agent.episode_returns[-20:])
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime, "last20": last20}))
"""


#: c51_jax.py calls ``jnp.clip(a_min=, a_max=)``, keywords JAX 0.10 renamed to ``min``/``max``.
C51_JAX_EDITS = (("a_min=", "min="), ("a_max=", "max="))


def pinned_child(code: str, args: list[str], env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run ``code`` in a fresh Python pinned to core 0; its last stdout line, as JSON."""
    cmd = ["taskset", "-c", "0", sys.executable, "-c", code, *args]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    row: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return row


def speed_c51(cleanrl: Path | None, seeds: list[int], steps: int, out: Path | None) -> None:
    """bellkit's ``c51`` on the Gymnasium agent and CleanRL's ``c51_jax.py``, each pinned, CPU seconds."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.dqn import cleanrl_run

    settings = {**CLEANRL_SETTINGS, "hidden_sizes": list(CLEANRL_SETTINGS["hidden_sizes"])}
    rows: dict[str, list[float]] = {"bellkit": [], "cleanrl": []}
    for seed in seeds:
        row = pinned_child(CHILD_BELLKIT_C51, [str(seed), json.dumps(settings), str(steps)])
        rows["bellkit"].append(row["cpu_s"])
        emit({"part": "speed", "who": "bellkit c51", "seed": seed, "steps": steps, **row}, out)
    if cleanrl is not None:
        for seed in seeds:
            row = cleanrl_run(cleanrl, seed + 1, "c51_jax.py", steps, C51_JAX_EDITS)
            rows["cleanrl"].append(row["cpu_s"])
            emit({"part": "speed", "who": "cleanrl c51_jax", "seed": seed + 1, "steps": steps, **row}, out)
        ratio = float(np.median(rows["cleanrl"]) / np.median(rows["bellkit"]))
        emit({"part": "speed", "median_cpu_s": {k: float(np.median(v)) for k, v in rows.items()},
              "cleanrl_over_bellkit": ratio}, out)  # fmt: skip


CHILD_BELLKIT_DQN = """
import json, resource, sys, time
t0 = time.perf_counter()
import bellkit
from bellkit.deep import DQN, DQNConfig
settings = json.loads(sys.argv[2])
settings["hidden_sizes"] = tuple(settings["hidden_sizes"])
agent = DQN("CartPole-v1", DQNConfig(**settings), seed=int(sys.argv[1])).learn(int(sys.argv[3]))
ru = resource.getrusage(resource.RUSAGE_SELF)
last20 = sum(agent.episode_returns[-20:]) / len(agent.episode_returns[-20:])
row = {"src": bellkit.__file__, "wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime}
print(json.dumps({**row, "last20": last20}))
"""


def before_after(before_src: Path, reps: int, steps: int, out: Path | None) -> None:
    """The plain DQN agent of another tree (``--before-src``, its ``src``) against this one, alternated."""
    settings = {**CLEANRL_SETTINGS, "hidden_sizes": list(CLEANRL_SETTINGS["hidden_sizes"])}
    here = Path(__file__).resolve().parents[1] / "src"
    rows: dict[str, list[float]] = {"before": [], "after": []}
    for rep in range(reps):
        for label, src in (("before", before_src), ("after", here)):
            env = {**os.environ, "PYTHONPATH": str(src)}
            row = pinned_child(CHILD_BELLKIT_DQN, ["0", json.dumps(settings), str(steps)], env)
            rows[label].append(row["cpu_s"])
            emit({"part": "before_after", "label": label, "rep": rep, **row}, out)
    med = {k: float(np.median(v)) for k, v in rows.items()}
    emit(
        {"part": "before_after", "median_cpu_s": med, "after_over_before": med["after"] / med["before"]}, out
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--parts", default="table,deepsea,speed")
    p.add_argument("--envs", default="CartPole-v1,Acrobot-v1,MountainCar-v0")
    p.add_argument("--variants", default="dqn,c51,qr-dqn,rainbow-lite")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--steps", type=int, default=CLEANRL_STEPS)
    p.add_argument("--sizes", default="10,14,20,30")
    p.add_argument("--deep-seeds", type=int, default=5)
    p.add_argument(
        "--episodes", default="10:2000,14:2000,20:3000,30:4000", help="N:episodes per DeepSea size"
    )
    p.add_argument("--cleanrl", type=Path, default=None)
    p.add_argument("--speed-steps", type=int, default=100_000)
    p.add_argument("--speed-seeds", default="0,1")
    p.add_argument("--before-src", type=Path, default=None, help="part before_after: another tree's src")
    p.add_argument("--reps", type=int, default=4)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--plot", type=Path, default=None, help="DeepSea's plot, from --json's deepsea records")
    args = p.parse_args()
    print(json.dumps({"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                      "python": platform.python_version()}), flush=True)  # fmt: skip
    parts = args.parts.split(",")
    if "table" in parts:
        table(args.envs.split(","), args.variants.split(","), args.seeds, args.steps, args.json)
    if "deepsea" in parts:
        episodes = {int(k): int(v) for k, v in (pair.split(":") for pair in args.episodes.split(","))}
        deepsea([int(n) for n in args.sizes.split(",")], args.deep_seeds, episodes, args.json)
    if args.plot is not None and args.json is not None:
        lines = [json.loads(x) for x in args.json.read_text().splitlines() if x.strip()]
        plot_deepsea([r for r in lines if r.get("part") == "deepsea"], args.plot)
    if "before_after" in parts and args.before_src is not None:
        before_after(args.before_src, args.reps, args.speed_steps, args.json)
    if "speed" in parts:
        per_cost(args.json)
        seeds = [int(s) for s in args.speed_seeds.split(",")]
        speed_c51(args.cleanrl, seeds, args.speed_steps, args.json)


if __name__ == "__main__":
    main()
