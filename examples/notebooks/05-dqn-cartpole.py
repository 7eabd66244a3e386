# %% [markdown]
# # 5. DQN on CartPole
#
# When the states are too many for a table, approximate `Q` with a network. DQN (Mnih et al.
# 2015) adds the two tricks the lecture alludes to: a replay buffer (learn from old transitions,
# uncorrelated) and a target network (a frozen copy for the bootstrap target). bellkit's DQN runs
# Gymnasium's CartPole through JAX on the CPU, with RL-Baselines3-Zoo's tuned hyperparameters.

# %%
import os

import numpy as np

from bellkit.deep import DQN
from bellkit.deep.config import RL_ZOO

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
config, budget = RL_ZOO["CartPole-v1"]  # RL-Baselines3-Zoo's tuned hyperparameters and budget
STEPS = 3_000 if QUICK else budget
config

# %%
agent = DQN("CartPole-v1", config, seed=0).learn(STEPS)
returns = agent.evaluate(episodes=5)
print(f"after {STEPS:,} steps: greedy return {returns.mean():.1f} over 5 episodes (500 is the cap)")

# %% [markdown]
# The episodes' returns during training, as the agent logged them:

# %%
import matplotlib.pyplot as plt

episode_returns = np.asarray(agent.episode_returns, dtype=float)
fig, ax = plt.subplots(figsize=(6.5, 3.2))
ax.plot(episode_returns, linewidth=1)
ax.set_xlabel("episode")
ax.set_ylabel("return")
ax.set_title("DQN on CartPole-v1: training episodes")
plt.close(fig)
fig
