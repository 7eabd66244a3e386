# %% [markdown]
# # 4. Q-learning: the alpha = 1 story, exploration, FrozenLake
#
# Q-learning (the lecture's Algorithm 2) learns `Q*` from transitions alone:
# `Q(s, a) <- (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a'))`, choosing actions
# epsilon-greedily. Because the robot's model is known, bellkit scores every run exactly: the
# distance `||Q_t - Q*||` and the true value of the greedy policy at each checkpoint.

# %%
import os

import numpy as np

import bellkit as bk
from bellkit.plot import plot_learning_curve
from bellkit.tabular import Linear
from bellkit.tabular.lecture import robot_line_story

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
mdp = bk.examples.robot_line()

# %% [markdown]
# ## The lecture's story: alpha = 1 on a scripted walk
#
# The robot obeys every command and walks right from the origin, five times. With `alpha = 1`
# each update copies its target, so the 100 at the right end travels back one state per pass:

# %%
for k, q_right in enumerate(robot_line_story(passes=5), start=1):
    print(f"pass {k}: Q_right =", np.round(q_right, 2).tolist())

# %% [markdown]
# The notes' 90 (a robot that always obeys: `0.9 * 100`) is value iteration's 89.1 with the 1%
# slip left out (`0.9 * 0.99 * 100`).
#
# ## Why exploration matters
#
# With `epsilon = 0` most runs find the reward of 1 for going left at the origin and never learn
# about the 100; with `epsilon = 0.3` every run goes right.

# %%
seeds = 16 if QUICK else 32
steps = 20_000 if QUICK else 50_000
origin, right = mdp.state_index(0), mdp.action_index("right")
for eps in (0.0, 0.3):
    res = bk.q_learning(mdp, steps=steps, alpha=0.5, epsilon=eps, seed=0, seeds=seeds, evaluate=False)
    share = (res.policy[:, origin] == right).mean()
    print(f"epsilon = {eps}: {100 * share:.0f}% of {seeds} runs go right from the origin")

# %% [markdown]
# ## Convergence, measured exactly

# %%
res = bk.q_learning(mdp, steps=steps, alpha=0.5, epsilon=0.3, seed=0, seeds=8)
res

# %%
plot_learning_curve(res.checkpoints, res.q_error, None, "Q-learning on the robot's line", "||Q_t - Q*||")

# %% [markdown]
# ## FrozenLake
#
# Gymnasium's slippery 4x4 lake. Many seeds run at once in a compiled loop; each checkpoint
# reports the exact success probability of the greedy policy, against the optimum 0.8235.

# %%
lake = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", gamma=0.99)
lake_steps = 60_000 if QUICK else 300_000
lake_res = bk.q_learning(
    lake, steps=lake_steps, alpha=0.05, epsilon=Linear(1.0, 0.05, lake_steps // 2), seed=0, seeds=16
)
plot_learning_curve(
    lake_res.checkpoints,
    lake_res.greedy_value,
    None,
    "Q-learning on FrozenLake: the greedy policy's exact value",
    "success probability",
    reference=lake_res.optimal_value,
)

# %%
lake_res
