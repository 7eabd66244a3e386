# %% [markdown]
# # 7. Exploring MDPs with guarantees
#
# Epsilon-greedy explores by accident (the `q-learning` agent below is epsilon-greedy). The
# algorithms with regret guarantees explore on purpose: optimism (MBIE, UCBVI and UCRL2 act as if
# the uncertain is good) or posterior sampling (PSRL acts on a model drawn from its posterior).
# Their test bed is RiverSwim (Strehl and Littman 2008): swimming upstream pays 10,000 at the far
# end, against a current; a small reward waits downstream.
#
# Because the true model is known, bellkit scores every run exactly: the regret is the optimal
# gain minus the gain of the policy in force, summed over the steps.

# %%
import os

import numpy as np

import bellkit as bk
from bellkit.plot import plot_curves

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
STEPS, SEEDS = (2_000, 4) if QUICK else (5_000, 20)

mdp = bk.examples.riverswim()
mdp

# %% [markdown]
# The optimal policy swims right everywhere:

# %%
bk.relative_value_iteration(mdp)

# %% [markdown]
# ## A continuing river: many seeds at once (compiled)

# %%
agents = ("mbie", "psrl", "ucrl2", "q-learning")
runs = {a: bk.exploration.run(mdp, a, STEPS, seeds=SEEDS, seed=0) for a in agents}
runs["mbie"]

# %%
for name, r in runs.items():
    s = r.summary()
    print(
        f"{name:15s} {100 * s['fraction of ceiling']:5.1f}% of the ceiling  "
        f"regret {s['regret']:12,.0f} ± {s['regret +-']:,.0f}"
    )

# %% [markdown]
# UCRL2's and UCBVI's confidence sets are built to hold for every MDP at once, so on a short run
# they are wide and these agents keep exploring long after MBIE and PSRL have started to exploit;
# their guarantees are about the long run. Q-learning with epsilon-greedy rarely reaches the far
# end of the river at all.

# %%
steps = np.arange(1, STEPS + 1)
plot_curves(
    steps,
    {a: r.regret for a, r in runs.items()},
    None,
    "RiverSwim: exact cumulative regret",
    "regret",
    "step",
)

# %% [markdown]
# ## An episodic river: UCBVI and PSRL
#
# Osband's RiverSwim restarts every 20 steps; UCBVI (Azar et al. 2017) is built for episodes. The
# regret here is the optimal episode value minus the policy's, summed over the episodes.

# %%
osband = bk.examples.riverswim("osband")
EPISODIC = 20 * (100 if QUICK else 1_000)
episodic = {
    a: bk.exploration.run(osband, a, EPISODIC, seeds=SEEDS, seed=0, horizon=20) for a in ("ucbvi", "psrl")
}
{a: round(float(r.regret[:, -1].mean()), 2) for a, r in episodic.items()}

# %%
plot_curves(
    np.arange(1, EPISODIC + 1),
    {a: r.regret for a, r in episodic.items()},
    None,
    "Osband's RiverSwim (H = 20): exact regret",
    "regret",
    "step",
)
