# %% [markdown]
# # 8. Off-policy evaluation
#
# What would a new policy earn, judged only from what an old one logged? Inverse propensity
# weighting reweights the logged rewards; the direct method trusts a reward model; doubly robust
# estimators combine the two. For a bandit log bellkit reproduces Open Bandit Pipeline's
# estimators; for MDP episodes it has per-decision importance sampling, weighted doubly robust,
# MAGIC and fitted Q evaluation, scored against the exact value.

# %%
import os

import numpy as np

import bellkit as bk
from bellkit import ope

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
ROUNDS, EPISODES = (5_000, 200) if QUICK else (50_000, 1_000)

# %% [markdown]
# ## A synthetic bandit log (OBP's `SyntheticBanditDataset`)
#
# The behaviour policy logs `ROUNDS` rounds over 10 actions; the evaluation policy is a sharper
# softmax of the true expected reward, so the exact answer is known.

# %%
data = ope.synthetic_logged_data(n_rounds=ROUNDS, n_actions=10, dim_context=5, beta=-3, seed=0)
pi_e = ope.synthetic.softmax(3 * data.expected_reward)
truth = data.truth(pi_e)
estimators = ["dm", "ipw", "snipw", "dr", "sndr", "switch-dr:slope", "dros:slope"]
out = ope.evaluate(data, pi_e, estimators, seed=0)
print(f"truth {truth:.4f}")
for spec, est in out.items():
    err = ope.relative_error(est, truth)
    print(f"{spec:16s} {est.value:.4f}  [{est.low:.4f}, {est.high:.4f}]  relative error {err:.3f}")

# %% [markdown]
# ## Episodes on the robot's line
#
# A behaviour policy that goes right 70% of the time logs episodes of 30 steps. The policy to
# evaluate follows the optimal policy 90% of the time; every estimator is compared with its exact
# value. Whole-trajectory importance sampling multiplies 30 ratios, so its variance is huge;
# per-decision weights, a model (FQE) or both (WDR, MAGIC) do far better.

# %%
mdp = bk.examples.robot_line()
mu = np.array([[0.3, 0.7]] * mdp.n_states)
episodes = ope.sample_episodes(mdp, mu, n_episodes=EPISODES, horizon=30, seed=0)
best = bk.value_iteration(mdp).policy
pi = np.full((mdp.n_states, mdp.n_actions), 0.1)
pi[np.arange(mdp.n_states), best] = 0.9
exact = ope.true_value(mdp, pi, horizon=30)
mdp_out = ope.evaluate(
    episodes, pi, mu, gamma=0.9, estimators=["is", "wis", "pdis", "wdr", "magic", "fqe"], horizon=30, seed=0
)
print(f"exact value {exact:.3f}")
for spec, est in mdp_out.items():
    print(
        f"{spec:6s} {est.value:9.3f}  [{est.low:9.3f}, {est.high:9.3f}]  "
        f"relative error {abs(est.value - exact) / abs(exact):.3f}"
    )

# %%
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(6.5, 3.2))
names = list(mdp_out)
values = np.array([mdp_out[n].value for n in names])
# a percentile bootstrap's interval need not hold its point estimate: a bar never goes negative
err = np.maximum(
    0.0,
    [[mdp_out[n].value - mdp_out[n].low for n in names], [mdp_out[n].high - mdp_out[n].value for n in names]],
)
ax.errorbar(names, values, yerr=err, fmt="o", capsize=4)
ax.axhline(exact, color="black", linestyle="--", linewidth=1, label="exact value")
ax.set_ylabel("estimated value")
ax.set_title(f"OPE on the robot's line, {EPISODES:,} episodes (95% intervals)")
ax.legend()
plt.close(fig)
fig
