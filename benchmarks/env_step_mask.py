"""FiniteMDPEnv.step before and after the action mask in ``info`` (issue 12), in one run.

Usage: python benchmarks/env_step_mask.py OLD_ENV_PY  (a copy of the earlier src/bellkit/mdp/env.py,
e.g. ``git show 95a4f89:src/bellkit/mdp/env.py > /tmp/old_env.py``). Prints medians and the ratio.
"""

import importlib.util
import statistics
import sys
import time

import bellkit as bk
from bellkit.mdp.env import FiniteMDPEnv as Current


def per_step_us(cls, mdp, steps=50_000):
    env = cls(mdp, seed=0)
    env.reset(seed=0)
    start = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(i % 4)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / steps * 1e6


def main() -> None:
    spec = importlib.util.spec_from_file_location("old_env", sys.argv[1])
    old = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(old)
    mdp = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", gamma=0.99)
    before, after = [], []
    for _ in range(5):
        before.append(per_step_us(old.FiniteMDPEnv, mdp))
        after.append(per_step_us(Current, mdp))
    b, a = statistics.median(before), statistics.median(after)
    print(f"FiniteMDPEnv.step, FrozenLake, median of 5 x 50k: before {b:.2f} us, after {a:.2f} us")
    print(f"ratio after / before: {a / b:.3f}")


if __name__ == "__main__":
    main()
