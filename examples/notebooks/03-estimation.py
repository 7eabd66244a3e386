# %% [markdown]
# # 3. Estimating T and R with the Laplace correction
#
# When `T` and `R` are unknown, count: `T_hat(s, a, s') = (N(s, a, s') + 1) / (N(s, a) + S)` with
# the Laplace correction, which never gives a transition probability 0 before it has been tried.
# Then plan on the estimate (certainty equivalence) and see what it costs on the true model.

# %%
import os

import numpy as np

import bellkit as bk

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
STEPS = 20_000 if QUICK else 200_000

lake = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", gamma=0.99)
lake

# %% [markdown]
# ## Collect, count, estimate
#
# A uniformly random behaviour policy logs transitions; `estimate_mdp` counts them.

# %%
data = bk.collect(lake, "random", steps=STEPS, seed=0)
est = bk.estimate_mdp(data, lake.n_states, lake.n_actions, gamma=0.99, laplace=1.0)
print(
    f"{len(data):,} transitions; "
    f"fewest visits of a non-terminal pair: {int(est.visits[~lake.terminal].min())}"
)
est.mdp

# %% [markdown]
# The estimate's error shrinks like `1 / sqrt(N)`. (The holes and the goal are terminal: no
# transition ever leaves them, so their rows stay at the Laplace prior and are left out here.)

# %%
T_true = lake.to_dense().T
live = ~lake.terminal
for n in (STEPS // 100, STEPS // 10, STEPS):
    part = bk.estimate_mdp(data[:n], lake.n_states, lake.n_actions, gamma=0.99, laplace=1.0)
    err = np.abs(part.mdp.to_dense().T - T_true)[live].max()
    print(f"{n:>7,} steps: max |T_hat - T| over the non-terminal states = {err:.3f}")

# %% [markdown]
# ## Plan on the estimate
#
# The greedy policy of the estimated model, evaluated exactly on the true one:

# %%
plan = bk.value_iteration(est.mdp)
optimal = bk.value_iteration(lake, tol=1e-9)
lost = np.max(optimal.V - bk.evaluate_policy(lake, plan.policy))
print(f"value lost by planning on the estimate: {lost:.4f} (V* from the start: {optimal.V[0]:.4f})")
optimal  # the lake carries its grid: drawn 4 x 4

# %% [markdown]
# ## Estimate while acting
#
# An agent that re-plans on its running Laplace estimate and acts epsilon-greedily in its plan
# (certainty equivalence, the exploration agent `ce:EPSILON:LAPLACE`), on 10 seeds; then the step at
# which the policy it acts on first is optimal, seed by seed (`inf`: not within the budget).

# %%
line = bk.examples.robot_line()
ce = bk.exploration.run(line, "ce:0.2:1", 3_000 if QUICK else 20_000, seeds=10, seed=0, checkpoints=100)
print("steps to optimal:", bk.exploration.steps_to_optimal(ce, line))
ce
