"""The seven sections of ``bellkit tour``, one function each, following the lecture's order.

Each takes ``quick`` (small budgets, for the test suite) and a ``tick`` callback for the progress
bar, and returns a :class:`~bellkit.tour.report.Section`. Every number shown is computed in the
run; where the notes print a number, the section prints both and names any mismatch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from bellkit.mdp.registry import resolve
from bellkit.tour.report import Section

Tick = Callable[[str], None]

# Printed in the lecture notes (CIS5200, Lecture 24), to compare with what bellkit computes.
NOTES_Q2 = {"left": [0, 1, 0, 0, 0, 0, 0], "right": [0, 0, 0, 0, 0, 100, 0]}
NOTES_Q3 = {"left": [0.009, 1, 0.891, 0, 0.9, 0, 89.1], "right": [0.891, 0, 0.009, 0, 89.1, 100, 0.9]}
NOTES_Q = {
    "left": [276.38, 277.73, 307.79, 342.65, 381.46, 423.66, 471.16],
    "right": [306.75, 341.18, 379.82, 422.84, 470.72, 524.04, 424.52],
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _f(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


def bandits(quick: bool, tick: Tick) -> Section:
    """Explore vs exploit: a Bernoulli bandit and the 10-armed testbed."""
    from bellkit import bandits as b

    sec = Section(1, "Bandits: explore vs exploit")
    names = {"greedy": "greedy", "eps-greedy 0.1": "eps:0.1", "UCB1 (c = 2)": "ucb:2", "Thompson": "ts"}
    means = [0.2, 0.4, 0.5, 0.6]
    runs, steps = (50, 500) if quick else (400, 3000)
    tick("Bernoulli bandit")
    res = b.simulate(
        b.BernoulliBandit(np.array(means)), {k: b.parse_policy(v) for k, v in names.items()}, runs, steps, 0
    )
    sec.text(
        f"A Bernoulli bandit with arm means {means}: pulling arm `a` pays 1 with probability `mu_a`. "
        f"{runs} runs of {steps} pulls per policy, on common random numbers. Greedy commits to whichever "
        "arm looked best first; exploring policies keep testing the others, and UCB and Thompson "
        "sampling do it where the uncertainty is."
    )
    rows = []
    tail = max(1, steps // 10)
    for name, r in res.items():
        regret = r.cumulative_regret[:, -1]
        rows.append(
            [name, _f(r.rewards.mean()), f"{100 * r.optimal[:, -tail:].mean():.1f}%", f"{regret.mean():.1f}"]
        )
    sec.table(["policy", "average reward", "% optimal (last 10%)", f"regret at T = {steps}"], rows)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    t = np.arange(1, steps + 1)
    for name, r in res.items():
        m, h = r.mean_and_halfwidth(r.cumulative_regret)
        ax.plot(t, m, label=name)
        ax.fill_between(t, m - h, m + h, alpha=0.2)
    c = b.lai_robbins_constant(np.array(means))
    ax.plot(t, c * np.log(t), "k--", linewidth=1, label="Lai-Robbins C ln t")
    ax.set_xlabel("pulls")
    ax.set_ylabel("cumulative regret")
    ax.legend()
    sec.figure(
        fig,
        "bandit-regret",
        "Cumulative pseudo-regret (mean and 95% band) against the Lai-Robbins lower bound.",
    )
    tick("10-armed testbed")
    runs, steps = (100, 300) if quick else (1000, 1000)
    tb = {"greedy": "greedy", "eps 0.01": "eps:0.01", "eps 0.1": "eps:0.1", "UCB (c = 2)": "ucb:2"}
    res = b.simulate(b.Testbed(), {k: b.parse_policy(v) for k, v in tb.items()}, runs, steps, 0)
    sec.text(
        f"Sutton and Barto's 10-armed testbed (section 2.3): {runs} problems with arm means drawn from "
        f"N(0, 1), Gaussian rewards, {steps} steps. The book's Figure 2.2 shows greedy near 1.0 average "
        "reward and epsilon = 0.1 near 1.4; UCB (Figure 2.4) does better still."
    )
    rows = [
        [n, _f(r.rewards[:, -tail:].mean()), f"{100 * r.optimal[:, -tail:].mean():.1f}%"]
        for n, r in res.items()
    ]
    sec.table(["policy", "average reward (last 10%)", "% optimal (last 10%)"], rows)
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    for name, r in res.items():
        ax.plot(np.arange(1, steps + 1), 100 * r.optimal.mean(axis=0), label=name)
    ax.set_xlabel("steps")
    ax.set_ylabel("% optimal action")
    ax.legend()
    sec.figure(fig, "testbed-optimal", "The testbed: % of runs pulling the best arm at each step.")
    best = max(res, key=lambda k: res[k].rewards[:, -tail:].mean())
    sec.summary = (
        f"testbed: best is {best} ({res[best].rewards[:, -tail:].mean():.2f} average reward, last 10%)"
    )
    return sec


def contextual(quick: bool, tick: Tick) -> Section:
    """The online-learning reduction: a labelled dataset as bandit feedback."""
    sec = Section(2, "Contextual bandits: a labelled dataset as bandit feedback")
    try:
        from bellkit import bandits as b

        problem = b.digits_bandit()
    except ImportError:
        sec.text("This section needs scikit-learn's digits: `pip install 'bellkit[datasets]'`.")
        sec.summary = "skipped: scikit-learn is not installed (pip install 'bellkit[datasets]')"
        return sec
    steps = 400 if quick else None
    sec.text(
        "The lecture's reduction: each round a context `x` (an 8x8 digit image) arrives, the learner "
        "picks a label `a`, and sees only the reward `1[a = y]` of that label, never the true `y`. A "
        "full-information learner that sees `y` every round is the benchmark; the gap is the price of "
        "bandit feedback."
    )
    policies = {
        "full information (ridge, sees y)": b.FullInformationRidge(),
        "LinUCB (alpha = 0.5)": b.LinUCB(0.5),
        "epsilon-greedy regressor (0.1)": b.EpsilonGreedyRegressor(0.1),
    }
    rows = []
    acc = {}
    for name, pol in policies.items():
        tick(name.split(" (")[0])
        r = b.run_contextual(problem, pol, steps=steps, seed=0)
        acc[name] = r.cumulative_accuracy
        rows.append([name, f"{r.cumulative_accuracy:.3f}", f"{r.seconds:.2f}"])
    sec.table(["policy", "online accuracy (one pass)", "seconds"], rows)
    full, lin = acc["full information (ridge, sees y)"], acc["LinUCB (alpha = 0.5)"]
    sec.summary = (
        f"digits: full information {full:.3f}, LinUCB {lin:.3f} "
        f"(price of bandit feedback {100 * (full - lin):.1f} points)"
    )
    return sec


def robot_line(quick: bool, tick: Tick) -> Section:
    """The MDP of the notes, value iteration on Q, and exact policy evaluation."""
    from bellkit.mdp import examples
    from bellkit.planning.evaluation import evaluate_policy
    from bellkit.planning.value_iteration import value_iteration

    sec = Section(3, "The robot on a line: T, R, Q iterates, Q*, pi* and V^pi")
    mdp = examples.robot_line()
    tick("model")
    states = list(mdp.states)
    sec.text(
        "Positions -1..5, actions left and right, obeyed with probability 0.99 and reversed with 0.01; "
        "`R(0, left) = 1`, `R(4, right) = 100`, gamma = 0.9. `T(s, right, s')` and `R`:"
    )
    R_ = mdp.action_index("right")
    sec.table(
        ["s \\ s'", *map(str, states)],
        [[str(s), *(f"{mdp.T[i, R_, j]:g}" for j in range(len(states)))] for i, s in enumerate(states)],
        caption="T(s, right, s')",
    )
    sec.table(
        ["", *map(str, states)],
        [[a, *(f"{mdp.R[i, k]:g}" for i in range(len(states)))] for k, a in enumerate(mdp.actions)],
        caption="R(s, a)",
    )
    tick("value iteration")
    sol = value_iteration(mdp, tol=1e-9, record=True)
    H = sol.history
    assert H is not None  # record=True

    def row(Q: Any, a: str, digits: int) -> list[str]:
        return [
            a,
            *(
                f"{Q[i, mdp.action_index(a)]:.{digits}f}".rstrip("0").rstrip(".") or "0"
                for i in range(len(states))
            ),
        ]

    sec.text(
        "Algorithm 1 from `Q^1 = 0`: each sweep applies `Q(s, a) <- R(s, a) + gamma sum_s' T(s, a, s') "
        "max_a' Q(s', a')`. Computed iterates beside the notes' printed ones:"
    )
    mismatches = []
    for label, Q, printed, digits in (
        ("Q^2 (the notes' t = 1)", H[1], NOTES_Q2, 3),
        ("Q^3 (the notes' t = 2, printed as Q^2 again)", H[2], NOTES_Q3, 3),
        ("converged Q", sol.Q, NOTES_Q, 2),
    ):
        rows = []
        for a in (str(x) for x in mdp.actions):
            ours = [round(float(Q[i, mdp.action_index(a)]), digits) for i in range(len(states))]
            rows.append(row(Q, a, digits))
            rows.append([f"{a} (printed)", *(f"{v:g}" for v in printed[a])])
            for i, (x, y) in enumerate(zip(ours, printed[a], strict=True)):
                if abs(x - y) > 10 ** (-digits) / 2 + 1e-12:
                    value = float(Q[i, mdp.action_index(a)])
                    mismatches.append(f"{label}, {a}, state {states[i]}: printed {y}, computed {value:.4f}")
        sec.table(["", *map(str, states)], rows, caption=label)
    pi = [mdp.actions[a] for a in sol.policy]
    sec.table(
        ["", *map(str, states)], [["V*", *(f"{v:.2f}" for v in sol.V)], ["pi*", *pi]], caption="V* and pi*"
    )
    sec.text(
        "Every printed entry matches except: "
        + ("; ".join(mismatches) if mismatches else "none")
        + ". The notes' other typos (see `docs/lecture-errata.md`): the t = 2 iterate is labelled Q^2 "
        "again, their Q_right^2 has 8 entries for 7 states, and pi* lists 6 actions for 7 states."
    )
    tick("policy evaluation")
    always_right = np.full(mdp.n_states, R_)
    v = evaluate_policy(mdp, always_right)
    sec.text(
        "V^pi of the fixed policy 'always right', by solving the linear Bellman equations "
        "`(I - gamma T_pi) V = R_pi` exactly (no iteration):"
    )
    sec.table(["", *map(str, states)], [["V^right", *(f"{x:.2f}" for x in np.asarray(v))]])
    off = "; ".join(mismatches) or "none"
    sec.summary = f"robot line: Q* in {sol.iterations} sweeps; printed digits off: {len(mismatches)} ({off})"
    return sec


def estimation(quick: bool, tick: Tick) -> Section:
    """Estimate T and R from experience with the Laplace correction, then plan on the estimate."""
    from bellkit.estimation.collect import collect
    from bellkit.estimation.estimate import estimate_mdp
    from bellkit.planning.evaluation import evaluate_policy
    from bellkit.planning.value_iteration import value_iteration

    sec = Section(4, "Estimating T and R from experience (Laplace correction), then planning")
    mdp = resolve("FrozenLake-v1").mdp  # the named record, gamma 0.99
    T_true = mdp.to_dense().T
    star = value_iteration(mdp, tol=1e-9)
    sizes = [1_000, 10_000, 100_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    sec.text(
        "FrozenLake 4x4 (gamma 0.99). Uniformly random actions for n steps; "
        "`T_hat(s'|s,a) = (N(s,a,s') + lambda) / (N(s,a) + lambda S)` with lambda = 1 (the lecture's "
        "Laplace correction), `R_hat` the sample mean; then value iteration on the estimate and the "
        "planned policy evaluated exactly on the true model."
    )
    rows, errs, gaps = [], [], []
    for n in sizes:
        tick(f"{n:,} transitions")
        data = collect(mdp, "random", steps=n, seed=0)
        est = estimate_mdp(data, mdp.n_states, mdp.n_actions, gamma=mdp.gamma, laplace=1.0)
        plan = value_iteration(est.mdp, tol=1e-9)
        v = np.asarray(evaluate_policy(mdp, plan.policy))
        T_hat = est.mdp.to_dense().T  # the Laplace part folded in
        live = ~mdp.terminal
        tv = 0.5 * np.abs(T_hat - T_true).sum(axis=2)[live].max()
        gap = float(np.max(np.abs(v - star.V)[live]))
        errs.append(tv)
        gaps.append(gap)
        same = bool(np.array_equal(plan.policy[live], star.policy[live]))
        rows.append([f"{n:,}", f"{tv:.3f}", f"{gap:.4f}", "yes" if same else "no"])
    sec.table(["transitions", "max TV error of T_hat", "max |V^pi_hat - V*|", "pi_hat = pi*"], rows)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.loglog(sizes, errs, "o-", label="max TV error of T_hat")
    ax.loglog(sizes, [max(g, 1e-6) for g in gaps], "s-", label="max |V^pi_hat - V*|")
    ax.loglog(sizes, errs[0] * np.sqrt(sizes[0] / np.array(sizes)), "k--", linewidth=1, label="1/sqrt(n)")
    ax.set_xlabel("transitions")
    ax.legend()
    sec.figure(
        fig,
        "estimation-error",
        "Estimation error and the value lost by planning on the estimate, against 1/sqrt(n).",
    )
    sec.summary = (
        f"estimation: TV error {errs[0]:.3f} -> {errs[-1]:.3f} from {sizes[0]:,} to {sizes[-1]:,} "
        f"transitions; value gap {gaps[-1]:.4f}"
    )
    return sec


def exploration(quick: bool, tick: Tick) -> Section:
    """Why exploration matters: optimism and posterior sampling on Strehl and Littman's RiverSwim."""
    from bellkit.exploration.run import optimal_total_reward, run
    from bellkit.stats import mean_interval

    sec = Section(5, "Exploring to learn T and R: optimism and posterior sampling on RiverSwim")
    mdp = resolve("riverswim").mdp
    steps, seeds = 5000, 10 if quick else 100
    ceiling = optimal_total_reward(mdp, steps)
    sec.text(
        "Estimating T and R needs data from every pair that matters, and the agent chooses its data. "
        "Strehl and Littman's RiverSwim: six states, swimming left to the bank pays 5 at once; the far "
        "end pays 10,000, but only against a current that sweeps the swimmer back. A learner that "
        "acts greedily on what it has seen (epsilon-greedy Q-learning, like Algorithm 2) settles for "
        "the bank; agents that are optimistic about what they have not tried (MBIE, MBIE-EB, R-MAX) "
        "or that act on a model drawn from their posterior (PSRL) swim. Total reward over 5000 "
        f"steps, {seeds} seeds, against the exact ceiling {ceiling:,.0f} (backward induction)."
    )
    rows = []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    x = np.arange(1, steps + 1)
    for spec, published in (("mbie", "3.17e6"), ("mbie-eb", "3.09e6"), ("rmax:16", "3.01e6"),
                            ("psrl", ""), ("q-learning:0.1", "")):  # fmt: skip
        tick(spec)
        res = run(mdp, spec, steps, seeds=seeds, seed=0)
        mean, half = mean_interval(res.total_reward)
        rows.append(
            [
                spec,
                f"{float(mean):,.0f} +- {float(half):,.0f}",
                f"{100 * float(mean) / ceiling:.1f}%",
                published,
            ]
        )
        ax.plot(x, np.cumsum(res.rewards, axis=1).mean(axis=0), label=spec)
    ax.plot(x, x * ceiling / steps, "k--", linewidth=1, label="ceiling (its average pace)")
    ax.set_xlabel("step")
    ax.set_ylabel("cumulative reward (mean)")
    ax.legend(fontsize=8)
    sec.table(["agent", "total reward (95% interval)", "of the ceiling", "Strehl & Littman's figure"], rows)
    sec.figure(fig, "riverswim", "Cumulative reward on RiverSwim: the optimists swim, epsilon-greedy stays.")
    sec.summary = f"exploration: RiverSwim ceiling {ceiling:,.0f}; " + ", ".join(
        f"{r[0]} {r[2]}" for r in rows
    )
    return sec


def q_learning(quick: bool, tick: Tick) -> Section:
    """Algorithm 2: the alpha = 1 story, convergence to Q*, FrozenLake."""
    from bellkit.mdp import examples
    from bellkit.planning.value_iteration import value_iteration
    from bellkit.tabular import CountStep
    from bellkit.tabular.lecture import robot_line_story
    from bellkit.tabular.q_learning import q_learning

    sec = Section(6, "Q-learning with epsilon-greedy exploration")
    tick("the alpha = 1 story")
    story = robot_line_story(passes=5)
    sec.text(
        "The notes' story: with alpha = 1 and the robot walked from 0 to the right end again and again, "
        "the reward 100 propagates back one state per pass (Q_right over states -1..5):"
    )
    sec.table(
        ["pass", *map(str, range(-1, 6))],
        [[str(i + 1), *(f"{x:g}" for x in np.round(q, 3))] for i, q in enumerate(story)],
    )
    mdp = examples.robot_line()
    steps, seeds = (20_000, 4) if quick else (200_000, 16)
    tick("convergence to Q*")
    res = q_learning(mdp, steps=steps, alpha=CountStep(0.6), epsilon=0.3, seed=0, seeds=seeds)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    assert res.q_error is not None  # the model is known
    m = res.q_error.mean(axis=0)
    ax.semilogy(res.checkpoints, m, label=f"mean of {seeds} seeds")
    ax.fill_between(
        res.checkpoints, res.q_error.min(axis=0), res.q_error.max(axis=0), alpha=0.2, label="min-max"
    )
    ax.set_xlabel("steps")
    ax.set_ylabel("||Q_t - Q*||_inf")
    ax.legend()
    sec.figure(
        fig, "q-convergence", "Q-learning on the robot line (alpha = 1/N^0.6, epsilon = 0.3): distance to Q*."
    )
    optimal = int(
        (np.asarray(res.policy).reshape(seeds, -1) == value_iteration(mdp).policy).all(axis=1).sum()
    )
    sec.text(
        f"After {steps:,} steps the greedy policy is pi* on {optimal} of {seeds} seeds; "
        f"||Q - Q*|| falls from {m[0]:.1f} to {m[-1]:.2f}."
    )
    tick("FrozenLake")
    lake = resolve("FrozenLake-v1").mdp  # the named record, gamma 0.99
    steps, seeds = (100_000, 4) if quick else (1_000_000, 8)
    res = q_learning(lake, steps=steps, alpha=CountStep(0.6), epsilon=0.5, seed=0, seeds=seeds)
    gv, best = res.greedy_value, res.optimal_value
    assert gv is not None and best is not None  # the model is known
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    ax.plot(res.checkpoints, gv.mean(axis=0), label=f"greedy policy, mean of {seeds} seeds")
    ax.axhline(best, color="k", linestyle="--", linewidth=1, label="optimal")
    ax.set_xlabel("steps")
    ax.set_ylabel("value from the start (exact)")
    ax.legend(loc="lower right")
    sec.figure(fig, "frozenlake", "FrozenLake 4x4: exact value of the greedy policy during Q-learning.")
    sec.text(
        f"FrozenLake: final greedy value {gv[:, -1].mean():.4f} (mean of {seeds} seeds) against the "
        f"optimum {best:.4f}."
    )
    sec.summary = f"Q-learning: FrozenLake greedy value {gv[:, -1].mean():.3f} vs optimal {best:.3f}"
    return sec


def dqn(quick: bool, tick: Tick) -> Section:
    """DQN on CartPole, compiled path."""
    sec = Section(7, "Neural Q-learning: DQN on CartPole")
    try:
        from bellkit.deep import RL_ZOO, DQNConfig, train_many
    except ImportError:
        sec.text("This section needs the deep extra: `pip install 'bellkit[deep]'` (JAX, optax, equinox).")
        sec.summary = "skipped: the deep extra is not installed (pip install 'bellkit[deep]')"
        return sec
    if quick:
        config, steps, seeds = (
            DQNConfig(
                hidden_sizes=(64, 64),
                learning_rate=1e-3,
                buffer_size=10_000,
                learning_starts=500,
                train_freq=4,
                gradient_steps=1,
                target_update_interval=500,
                exploration_fraction=0.2,
            ),
            8_000,
            2,
        )
    else:
        (config, steps), seeds = RL_ZOO["CartPole-v1"], 4
    sec.text(
        f"Q as a 2-layer network, trained on the squared (Huber) Bellman error with a replay buffer and a "
        f"target network; {seeds} seeds x {steps:,} steps in one compiled call (`jax.vmap` over seeds, "
        "`lax.scan` over steps) on bellkit's JAX CartPole, checked step for step against Gymnasium's."
    )
    tick(f"{seeds} seeds x {steps:,} steps")
    res = train_many(config, "CartPole-v1", range(seeds), steps, eval_episodes=10)
    x, curves = res.learning_curve(points=40)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 3.4))
    for i, s in enumerate(res.seeds):
        ax.plot(x, curves[i], label=f"seed {s}")
    ax.axhline(500, color="k", linestyle="--", linewidth=1, label="maximum")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return (last 10 episodes)")
    ax.legend()
    sec.figure(fig, "dqn-cartpole", "DQN on CartPole-v1: learning curves.")
    sec.table(
        ["seed", "greedy return (10 episodes)"],
        [[str(s), f"{r.mean():.1f}"] for s, r in zip(res.seeds, res.eval_returns, strict=True)],
    )
    sec.summary = "DQN: greedy returns " + ", ".join(f"{r.mean():.0f}" for r in res.eval_returns)
    return sec


SECTIONS = [bandits, contextual, robot_line, estimation, exploration, q_learning, dqn]
