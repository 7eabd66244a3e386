# %% [markdown]
# # 9. POMDPs: acting on a belief
#
# When the state is hidden the agent sees an observation `o ~ Z[a, s', :]` after each action, and
# what it can act on is its **belief**, a distribution over states kept exact by Bayes' rule. The
# value of a belief is the maximum of finitely many dot products `alpha . b`: a solver returns
# those alpha-vectors. This notebook solves the tiger exactly, draws its vectors over the belief
# line, checks the bounds against what the policy earns, and solves RockSample with HSVI's two
# bounds.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

from bellkit import pomdp

QUICK = os.environ.get("BELLKIT_QUICK") == "1"
EPISODES, HSVI_SECONDS = (1_000, 5) if QUICK else (10_000, 60)

tiger = pomdp.tiger(gamma=0.95)
tiger

# %% [markdown]
# ## A belief, updated
#
# The tiger is behind the left or the right door. Listening hears its side with probability
# 0.85. From the uniform belief, hearing it on the left twice:

# %%
b = tiger.initial
for _ in range(2):
    b = tiger.belief_update(b, "listen", "tiger-left")
    print(np.round(b, 4))
assert np.isclose(b[0], 0.85**2 / (0.85**2 + 0.15**2))

# %% [markdown]
# ## Exact value iteration (incremental pruning)
#
# From the blind vectors, each epoch stays below `V*`, and the solver stops when its certified
# gap is below `tol`. pomdp-solve reports 9 vectors and `V(b0) = 19.3714` after 477 epochs.

# %%
exact = pomdp.incremental_pruning(tiger, tol=1e-9)
print(exact.n_vectors, "vectors,", exact.iterations, "epochs, V(b0) in", [exact.lower, exact.upper])
assert exact.n_vectors == 9 and exact.iterations == 477
assert round(exact.lower, 4) == 19.3714 and exact.upper - exact.lower < 1e-8

# %% [markdown]
# Over the belief line `p = P(tiger-left)`, seven `listen` vectors hold the middle and one
# `open-…` vector each end: open a door only when nearly sure of the other.

# %%
p = np.linspace(0, 1, 201)
B = np.stack([p, 1 - p], axis=1)
fig, ax = plt.subplots(figsize=(7, 4))
for vec, a in zip(exact.vectors, exact.actions, strict=True):
    ax.plot(p, B @ vec, lw=1, color={0: "tab:blue", 1: "tab:red", 2: "tab:green"}[int(a)])
ax.plot(p, exact.values(B), color="black", lw=2.5, label="V*(b)")
ax.set(xlabel="P(tiger-left)", ylabel="value", ylim=(-20, 30), title="Tiger, gamma 0.95: the alpha-vectors")
ax.legend()
plt.show()

# %% [markdown]
# ## The bounds against what the policy earns
#
# Acting on the vectors with exact belief tracking: the discounted return and its 95% interval.
# The quick bounds bracket it too: the blind policies below, QMDP and the fast informed bound above.

# %%
earned = pomdp.simulate(tiger, exact, EPISODES, seed=0).value
bounds = {
    m.method: (m.lower, m.upper)
    for m in (pomdp.blind(tiger), pomdp.fast_informed_bound(tiger), pomdp.qmdp(tiger))
}
print("earned", earned)
print(bounds)
assert earned.low <= exact.lower <= earned.high
assert bounds["blind"][0] <= exact.lower <= exact.upper <= bounds["fib"][1] <= bounds["qmdp"][1]

# %% [markdown]
# ## RockSample, named by its source
#
# RockSample's instances differ in their rocks, start cells and sensors; bellkit names ZMDP's
# generators' instances by their source.

# %%
for name, layout in pomdp.ROCK_SAMPLES.items():
    print(
        f"{name:11} {layout.n}x{layout.n}, {len(layout.rocks)} rocks, start {layout.start}, "
        f"{layout.n_states:,} states, half-efficiency distance {layout.half_distance:.3g}"
    )

# %% [markdown]
# HSVI keeps a lower bound (alpha-vectors) and an upper bound (points read by the sawtooth
# interpolation) and explores where their gap is. Both ends are proven, and what its policy earns
# must lie between them.

# %%
rs = pomdp.rock_sample("zmdp-4-4")
h = pomdp.hsvi(rs, gap=0.1, time_limit=HSVI_SECONDS)
rs_earned = pomdp.simulate(rs, h, EPISODES // 2, seed=0).value
print(f"V*(b0) in [{h.lower:.3f}, {h.upper:.3f}] after {h.iterations} trials; earned {rs_earned}")
assert h.lower <= rs_earned.high and rs_earned.low <= h.upper
assert h.lower > pomdp.blind(rs).lower  # better than leaving at once (8.57)
