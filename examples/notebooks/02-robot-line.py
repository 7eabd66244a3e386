# %% [markdown]
# # 2. MDPs and the Bellman equations: the robot on a line
#
# The lecture's robot lives on positions -1..5. It moves `left` or `right`; a command is reversed
# with probability 0.01. Going right from 4 pays 100, going left from 0 pays 1, and the discount
# is `gamma = 0.9`. This notebook builds the model, evaluates a policy exactly, runs value
# iteration (the lecture's Algorithm 1), and reads its iterates against the notes' tables.

# %%
import numpy as np

import bellkit as bk
from bellkit.plot import plot_solution

mdp = bk.examples.robot_line()
mdp

# %% [markdown]
# ## Exact evaluation
#
# For a fixed policy the Bellman equation `V = R_pi + gamma T_pi V` is linear, so `V` is one
# linear solve. Always going right:

# %%
always_right = np.full(mdp.n_states, mdp.action_index("right"))
V_right = bk.evaluate_policy(mdp, always_right)
dict(zip(mdp.states, np.round(V_right, 2).tolist(), strict=True))

# %% [markdown]
# ## Value iteration on Q (Algorithm 1)
#
# `record=True` keeps every iterate: `history[0]` is the notes' `Q^1 = 0`, and `history[k]` is
# `Q^(k+1)`. The notes' "For t = 1" table is `Q^2`, and their "For t = 2" table is `Q^3` (they
# label it `Q^2` again: see the errata page).

# %%
sol = bk.value_iteration(mdp, tol=1e-9, record=True)
left, right = mdp.action_index("left"), mdp.action_index("right")
for k in (1, 2):
    print(f"Q^{k + 1}_left  =", np.round(sol.history[k][:, left], 3).tolist())
    print(f"Q^{k + 1}_right =", np.round(sol.history[k][:, right], 3).tolist())

# %% [markdown]
# Read against the notes: `Q^3_left = [0.009, 1, 0.891, 0, 0.9, 0, 89.1]` and
# `Q^3_right = [0.891, 0, 0.009, 0, 89.1, 100, 0.9]`, digit for digit.

# %%
notes_q3_left = [0.009, 1, 0.891, 0, 0.9, 0, 89.1]
notes_q3_right = [0.891, 0, 0.009, 0, 89.1, 100, 0.9]
assert np.allclose(sol.history[2][:, left], notes_q3_left, atol=1e-12)
assert np.allclose(sol.history[2][:, right], notes_q3_right, atol=1e-12)

# %% [markdown]
# ## The converged Q and the optimal policy
#
# The notes print `Q*` to two decimals. All but one value agree after rounding; the notes'
# `470.72` at state 3 is `470.7259...` (truncated, or a typo).

# %%
notes_left = [276.38, 277.73, 307.79, 342.65, 381.46, 423.66, 471.16]
notes_right = [306.75, 341.18, 379.82, 422.84, 470.72, 524.04, 424.52]
print("Q*_left  =", np.round(sol.Q[:, left], 2).tolist())
print("Q*_right =", np.round(sol.Q[:, right], 2).tolist())
differs = [s for s in range(7) if round(sol.Q[s, right], 2) != notes_right[s]]
assert np.allclose(np.round(sol.Q[:, left], 2), notes_left) and differs == [mdp.state_index(3)]

# %% [markdown]
# The solution shows itself: how value iteration stopped, its error bound, and `V*` as a heat map
# with the policy's arrows. Right everywhere but at 5, where left (471.16) beats right (424.52).

# %%
sol

# %%
plot_solution(mdp, sol, title="The robot's line: V* and pi*")

# %% [markdown]
# ## The other planners agree
#
# Policy iteration and linear programming are exact; value iteration's bound says how far it can be.

# %%
for solve in (bk.policy_iteration, bk.linear_programming):
    other = solve(mdp)
    print(
        f"{other.method:18s} max |V - V_vi| = {np.max(np.abs(other.V - sol.V)):.2e}  "
        f"(VI bound {sol.error_bound:.1e})"
    )
    assert np.abs(other.V - sol.V).max() <= sol.error_bound
