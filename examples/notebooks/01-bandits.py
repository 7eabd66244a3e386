# %% [markdown]
# # 1. Bandits: explore or exploit
#
# The lecture opens with a k-armed bandit: each pull of arm `a` pays a random reward with an
# unknown mean, and a policy must trade exploring (learning the means) against exploiting (pulling
# the arm that looks best). This notebook runs the usual policies on Sutton and Barto's 10-armed
# testbed and on a Bernoulli bandit, and reads their regret against the Lai-Robbins bound.
#
# Every call takes a seed: run it again and you get the same numbers.

# %%
import os

import numpy as np

from bellkit import bandits
from bellkit.plot import plot_bandits

QUICK = os.environ.get("BELLKIT_QUICK") == "1"  # the test suite's small budget
RUNS, STEPS = (200, 500) if QUICK else (2000, 1000)

# %% [markdown]
# ## The 10-armed testbed (Sutton and Barto, Figure 2.2)
#
# Each run draws ten means from a standard normal; rewards are the mean plus unit noise. Greedy
# locks onto the first arm that pays; a little epsilon keeps looking.

# %%
testbed = bandits.Testbed(k=10)
policies = {name: bandits.parse_policy(name) for name in ("greedy", "eps:0.01", "eps:0.1", "ucb:2")}
results = bandits.simulate(testbed, policies, runs=RUNS, steps=STEPS, seed=0)
results["eps:0.1"]

# %%
plot_bandits(results, title=f"10-armed testbed, {RUNS} runs")

# %% [markdown]
# At the end, epsilon = 0.1 finds the best arm far more often than greedy does:

# %%
for name, r in results.items():
    print(
        f"{name:9s} optimal action {100 * r.optimal[:, -100:].mean():5.1f}%   "
        f"reward {r.rewards[:, -100:].mean():.3f}"
    )
assert results["eps:0.1"].optimal[:, -100:].mean() > results["greedy"].optimal[:, -100:].mean()

# %% [markdown]
# ## Regret and the Lai-Robbins bound
#
# On a Bernoulli bandit every consistent policy's regret grows at least like `c log t`, with `c`
# the Lai-Robbins constant (a sum of gaps over KL divergences). UCB1, KL-UCB and Thompson sampling
# come close to it; epsilon-greedy's regret grows linearly.

# %%
problem = bandits.BernoulliBandit(np.array([0.3, 0.5, 0.6]))
names = ("eps:0.1", "ucb:1.4142", "klucb", "ts")
bernoulli = bandits.simulate(
    problem, {n: bandits.parse_policy(n) for n in names}, runs=RUNS, steps=STEPS, seed=0
)
c = bandits.lai_robbins_constant(problem.means)
plot_bandits(bernoulli, lai_robbins=c, title="Bernoulli bandit (0.3, 0.5, 0.6)")

# %%
{name: round(float(r.cumulative_regret[:, -1].mean()), 1) for name, r in bernoulli.items()}
