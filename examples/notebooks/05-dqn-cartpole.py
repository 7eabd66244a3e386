# %% [markdown]
# # 5. DQN on CartPole
#
# When the states are too many for a table, approximate `Q` with a network. DQN (Mnih et al.
# 2015) adds the two tricks the lecture alludes to: a replay buffer (learn from old transitions,
# uncorrelated) and a target network (a frozen copy for the bootstrap target). bellkit's DQN runs
# Gymnasium's CartPole through JAX on the CPU.

# %%
import os

import numpy as np

from bellkit.deep import DQN, DQNConfig

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
STEPS = 3_000 if QUICK else 50_000

config = DQNConfig(
    hidden_sizes=(64, 64),
    learning_rate=1e-3,
    buffer_size=10_000,
    learning_starts=500,
    train_freq=4,
    gradient_steps=1,
    target_update_interval=500,
    exploration_fraction=0.2,
)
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
