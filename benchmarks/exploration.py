"""Exploration benchmark: Strehl & Littman's tables, regret on Osband's RiverSwim, speed, and rlberry's UCBVI.

Run with ``make bench-exploration`` (it installs rlberry-scool 0.7.3, which needs gymnasium < 0.30, into
its own ``.bench-explore-venv``; bellkit runs in its own venv, the peer in a subprocess).

1. RiverSwim (Strehl & Littman 2008) and SixArms, 5000 steps, 100 seeds: total reward of MBIE, MBIE-EB,
   R-MAX (m = 16), PSRL, UCRL2, CE and epsilon-greedy Q-learning with 95% intervals, beside the figure's
   published values (read off their plot, about +-2%) and the exact ceiling; the sweep that chose MBIE's
   width scale and MBIE-EB's beta.
2. Osband's RiverSwim, 10^4 episodes of 20 steps (2 * 10^5 steps), 10 seeds: exact cumulative regret of
   PSRL, UCBVI (Bernstein and Hoeffding), UCRL2 and Q-learning at K/2 and K episodes and their ratio
   (sublinear: < 1.6), plotted with intervals.
3. Speed: 100 seeds x 5000 steps of MBIE, MBIE-EB, R-MAX, UCBVI (Osband's chain, horizon 20), PSRL and
   UCRL2, all six in one timed block; PSRL and UCRL2 on Taxi-v4 and slow-grid:20, 5 seeds x 2 * 10^5.
4. rlberry-scool's UCBVIAgent on its Chain(L=6), horizon 20, 1000 episodes, one seed, timed in its own
   process, against bellkit's UCBVI on the same chain (its P and R, exported by the peer), horizon 20,
   1000 episodes x 100 seeds: steps per second, the ratio, and the regret each reaches.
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

import numpy as np

import bellkit as bk
from bellkit.mdp.registry import resolve

# Strehl & Littman (2008), RiverSwim figure, cumulative reward over 5000 steps (read off the plot).
PUBLISHED = {"mbie": 3.17e6, "mbie-eb": 3.09e6, "e3": 3.02e6, "rmax:16": 3.01e6}
# SixArms: the same protocol; its figure's values are not transcribed here (only the exact ceiling).
PUBLISHED_SIX_ARMS: dict[str, float] = {}

TABLE_AGENTS = ["mbie", "mbie-eb", "rmax:16", "psrl", "psrl:1:tsde", "ucrl2", "ce:0.1", "q-learning:0.1"]

PEER = r"""
import json, sys, time
import numpy as np
from rlberry_scool.agents.ucbvi import UCBVIAgent
from rlberry_scool.envs import Chain

env = Chain(L=6)
np.savez(sys.argv[1], P=env.P, R=env.R)
episodes, horizon = 1000, 20
env.reseed(0)
agent = UCBVIAgent(env, horizon=horizon, gamma=1.0)
t0 = time.perf_counter()
agent.fit(budget=episodes)
seconds = time.perf_counter() - t0
rewards = []
for name in ("episode_rewards", "episode_returns"):
    try:
        rewards = list(agent.writer.read_tag_value(name))
    except Exception:
        continue
    break
print(json.dumps({"seconds": seconds, "episodes": episodes, "horizon": horizon, "episode_rewards": rewards}))
"""


def _row(res: bk.exploration.ExplorationResult) -> dict[str, float]:
    s = res.summary()
    return {
        "total": s["total reward"],
        "pm": s["total reward +-"],
        "fraction": s["fraction of ceiling"],
        "regret": s["regret"],
        "regret_pm": s["regret +-"],
        "seconds": res.seconds,
    }


def tables(seeds: int) -> dict[str, object]:
    out: dict[str, object] = {}
    for name, mdp, published in (
        ("riverswim", bk.examples.riverswim(), PUBLISHED),
        ("six-arms", bk.examples.six_arms(), PUBLISHED_SIX_ARMS),
    ):
        ceiling = bk.exploration.optimal_total_reward(mdp, 5000)
        print(f"\n{name}: 5000 steps, {seeds} seeds; ceiling (exact) {ceiling:,.0f}")
        print(f"{'agent':>16} {'total reward':>14} {'95% +-':>10} {'of ceiling':>10} {'published':>10}")
        rows = {}
        for spec in TABLE_AGENTS:
            row = _row(bk.exploration.run(mdp, spec, 5000, seeds=seeds, seed=0))
            rows[spec] = row
            pub = published.get(spec)
            print(
                f"{spec:>16} {row['total']:>14,.0f} {row['pm']:>10,.0f} {100 * row['fraction']:>9.1f}% "
                f"{'' if pub is None else f'{pub:,.0f}':>10}"
            )
        out[name] = {"ceiling": ceiling, "rows": rows, "published": published}
    print("\nthe sweep behind the defaults (riverswim, 30 seeds): MBIE's width scale, MBIE-EB's beta")
    sweep = {}
    for spec in ["mbie:0.05:1", "mbie:0.05:0.3", "mbie:0.05:0.1", "mbie:0.05:0.03", "mbie:0.05:0.01",
                 "mbie-eb:1", "mbie-eb:0.3", "mbie-eb:0.1", "mbie-eb:0.03", "mbie-eb:0.01",
                 "rmax:4", "rmax:8", "rmax:16", "rmax:32"]:  # fmt: skip
        res = bk.exploration.run(bk.examples.riverswim(), spec, 5000, seeds=30, seed=1)
        total = float(res.total_reward.mean())
        sweep[spec] = total
        print(f"{spec:>16} {total:>14,.0f}")
    out["sweep"] = sweep
    return out


def regret(seeds: int, plot: Path | None) -> dict[str, object]:
    mdp = bk.examples.riverswim("osband")
    print(f"\nOsband's RiverSwim: 10^4 episodes x 20 steps, {seeds} seeds; exact cumulative regret")
    print(f"{'agent':>18} {'regret at K/2':>14} {'regret at K':>12} {'ratio':>7}")
    out = {}
    curves = {}
    for spec in ["psrl", "ucbvi:bernstein", "ucbvi:hoeffding", "ucrl2", "q-learning:0.1"]:
        res = bk.exploration.run(mdp, spec, 200_000, seeds=seeds, seed=0, horizon=20)
        mean = res.regret.mean(axis=0)
        half, full = float(mean[100_000 - 1]), float(mean[-1])
        out[spec] = {"K/2": half, "K": full, "ratio": full / half, "seconds": res.seconds}
        curves[spec] = res
        print(f"{spec:>18} {half:>14,.2f} {full:>12,.2f} {full / half:>7.3f}")
    if plot is not None:
        from bellkit.plot import plot_curves

        episodes = np.arange(1, 10_001)
        regret_per_episode = {spec: res.regret[:, 19::20] for spec, res in curves.items()}
        plot_curves(
            episodes,
            regret_per_episode,
            plot,
            "Osband's RiverSwim, H = 20 (95% intervals)",
            "cumulative regret (exact)",
            xlabel="episode",
            log=True,
        )
        print(f"plot -> {plot}")
    return out


def speed() -> dict[str, object]:
    rs, osb = bk.examples.riverswim(), bk.examples.riverswim("osband")
    for spec in ("mbie", "psrl"):  # compile (or load the cache) outside the timing
        bk.exploration.run(rs, spec, 10, seeds=2)
    runs = [("mbie", rs, None), ("mbie-eb", rs, None), ("rmax:16", rs, None), ("ucbvi", osb, 20),
            ("psrl", rs, None), ("ucrl2", rs, None)]  # fmt: skip
    print("\nspeed: 100 seeds x 5000 steps each (UCBVI on Osband's chain, H = 20)")
    out: dict[str, object] = {}
    t0 = time.perf_counter()
    for spec, mdp, H in runs:
        t = time.perf_counter()
        bk.exploration.run(mdp, spec, 5000, seeds=100, seed=0, horizon=H)
        out[spec] = time.perf_counter() - t
        print(f"{spec:>10} {out[spec]:>7.2f} s (scoring included)")
    total = time.perf_counter() - t0
    out["all six"] = total
    print(f"{'all six':>10} {total:>7.2f} s (target < 10 s)")
    return out


def speed_large(agents: list[str]) -> dict[str, object]:
    out: dict[str, object] = {}
    for name in ("Taxi-v4", "slow-grid:20"):
        mdp = resolve(name).mdp
        for spec in agents:
            t = time.perf_counter()
            res = bk.exploration.run(mdp, spec, 200_000, seeds=5, seed=0)
            wall = time.perf_counter() - t
            frac = res.total_reward.mean() / res.ceiling if res.ceiling > 0 else float("nan")
            out[f"{name} {spec}"] = {"wall_s_5_seeds": wall, "fraction_of_ceiling": frac}
            print(
                f"{name:>12} {spec:>6}: 5 seeds x 2e5 steps in {wall:,.0f} s on 2 cores "
                f"(each seed under that; target 300 s); total {res.total_reward.mean():,.0f} "
                f"of {res.ceiling:,.0f}"
            )
    return out


def peer(python: str) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as tmp:
        chain = Path(tmp) / "chain.npz"
        script = Path(tmp) / "peer.py"
        script.write_text(PEER)
        proc = subprocess.run([python, str(script), str(chain)], capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise SystemExit(f"rlberry-scool failed:\n{proc.stderr[-3000:]}")
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        data = np.load(chain)
        P, R = data["P"], data["R"]
    S = R.shape[0]
    mdp = bk.FiniteMDP(P, R, 0.95, initial=np.eye(S)[0])
    episodes, H = row["episodes"], row["horizon"]
    steps = episodes * H
    bk.exploration.run(mdp, "ucbvi", 40, seeds=2, horizon=H)  # compiled already; load it
    t = time.perf_counter()
    res = bk.exploration.run(mdp, "ucbvi", steps, seeds=100, seed=0, horizon=H)
    wall = time.perf_counter() - t
    ours = 100 * steps / wall
    theirs = steps / row["seconds"]
    v_star = res.optimum
    peer_rewards = np.asarray(row["episode_rewards"], dtype=float)
    peer_regret = episodes * v_star - peer_rewards.sum() if peer_rewards.size else float("nan")
    print(
        f"\nrlberry-scool UCBVIAgent, Chain(L=6), H = 20, {episodes} episodes, one seed: "
        f"{row['seconds']:.2f} s, {theirs:,.0f} steps/s; realized regret {peer_regret:,.1f}"
    )
    exact, realized = res.regret[:, -1].mean(), res.realized_regret[:, -1].mean()
    print(
        f"bellkit ucbvi (Bernstein), same chain, 100 seeds: {wall:.2f} s, {ours:,.0f} steps/s; "
        f"exact regret {exact:,.1f}, realized {realized:,.1f}"
    )
    print(f"ratio {ours / theirs:,.0f}x (target >= 50x)")
    others = {}
    for spec in ("ucbvi:bernstein:0.1", "ucbvi:bernstein:0.03", "ucbvi:hoeffding:0.03", "psrl"):
        other = bk.exploration.run(mdp, spec, steps, seeds=100, seed=0, horizon=H)
        others[spec] = float(other.regret[:, -1].mean())
        print(f"bellkit {spec}, same chain, 100 seeds: exact regret {others[spec]:,.1f}")
    return {
        "peer_seconds": row["seconds"],
        "peer_steps_per_s": theirs,
        "peer_realized_regret": peer_regret,
        "bellkit_seconds_100_seeds": wall,
        "bellkit_steps_per_s": ours,
        "bellkit_regret": float(res.regret[:, -1].mean()),
        "bellkit_realized_regret": float(res.realized_regret[:, -1].mean()),
        "ratio": ours / theirs,
        "bellkit_other_regrets": others,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--peer", default=None, help="python of the venv with rlberry-scool 0.7.3")
    parser.add_argument("--json", default=None)
    parser.add_argument("--plot", default="benchmarks/results/exploration-regret.png")
    parser.add_argument("--quick", action="store_true", help="fewer seeds (a smoke run)")
    parser.add_argument(
        "--parts",
        default="tables,regret,speed,large,peer",
        help="which parts to run (tables, regret, speed, large, peer; default all)",
    )
    parser.add_argument("--large-agents", default="psrl,ucrl2", help="agents of the Taxi and slow-grid runs")
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    cpu = platform.processor() or platform.machine()
    print(f"machine: {cpu}, {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    out: dict[str, object] = {}
    if "tables" in parts:
        out["tables"] = tables(20 if args.quick else 100)
    if "regret" in parts:
        out["regret"] = regret(3 if args.quick else 10, Path(args.plot) if args.plot else None)
    if "speed" in parts:
        out["speed"] = speed()
    if "large" in parts:
        out["large"] = speed_large(args.large_agents.split(","))
    if args.peer and "peer" in parts:
        out["rlberry"] = peer(args.peer)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
