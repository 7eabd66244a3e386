# %% [markdown]
# # 6. Sweeps and honest statistics
#
# One run of a learner says little: another seed gives another curve. A sweep runs every
# configuration of a grid on many seeds, stores each run as it finishes (a killed sweep resumes
# where it stopped), and reports intervals, not single numbers: the interquartile mean with a
# bootstrap interval, and the probability that one configuration beats another (rliable's tools,
# Agarwal et al. 2021).

# %%
import os
import tempfile
from pathlib import Path

import bellkit as bk
from bellkit.experiments import aggregate, probability_of_improvement, sweep
from bellkit.experiments.tasks import TabularTask
from bellkit.plot import plot_curves, plot_interval_bars

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
SEEDS, STEPS = (6, 5_000) if QUICK else (20, 200_000)
store = Path(tempfile.mkdtemp()) / "runs.sqlite"  # the store is one SQLite file

# %% [markdown]
# Q-learning on the robot's line with the step size `alpha = 1 / N(s, a)^0.6`, three exploration
# rates, each on `SEEDS` seeds. The task runs all seeds of a configuration in one compiled call.

# %%
task = TabularTask("q_learning", "robot-line")
grid = {"steps": [STEPS], "alpha": ["count:0.6"], "epsilon": ["0.1", "0.3", "0.5"]}
res = sweep(task, grid, seeds=SEEDS, store=store, workers=1)
res

# %% [markdown]
# ## Interquartile mean with 95% bootstrap intervals

# %%
scores = res.scores("q_error")
intervals = {label: aggregate(s, "iqm", seed=0) for label, s in scores.items()}
for label, iv in intervals.items():
    print(f"{label:45s} IQM ||Q - Q*|| = {iv.value:7.2f}  [{iv.low:.2f}, {iv.high:.2f}]")
labels = list(intervals)
plot_interval_bars(
    labels,
    [iv.value for iv in intervals.values()],
    [iv.low for iv in intervals.values()],
    [iv.high for iv in intervals.values()],
    None,
    "Final ||Q - Q*|| (IQM, 95% bootstrap interval)",
    "||Q - Q*||",
)

# %% [markdown]
# ## Probability of improvement
#
# `P(X > Y)`: how often a run of one configuration beats a run of another, with its interval.
# Lower error is better here, so the errors go in negated: how often does a run with
# epsilon = 0.5 end closer to `Q*` than one with epsilon = 0.1?

# %%
a, b = labels[2], labels[0]
p = probability_of_improvement(-scores[a], -scores[b], seed=0)
print(f"P({a} beats {b}) = {p.value:.2f} [{p.low:.2f}, {p.high:.2f}]")

# %% [markdown]
# ## Curves with their bands

# %%
curves = res.curves("q_error")
steps = bk.q_learning(bk.examples.robot_line(), steps=STEPS, seed=0).checkpoints
plot_curves(steps, curves, None, "||Q_t - Q*|| (mean, 95% t interval)", "||Q - Q*||")
