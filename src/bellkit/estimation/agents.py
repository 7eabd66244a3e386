"""Model-based agents: certainty equivalence and R-MAX, acting in an env while they learn its model.

Both keep a :class:`ModelEstimator` of everything seen, plan on a model built from it with
:func:`~bellkit.value_iteration`, and act greedily in the plan:

* **Certainty equivalence** plans on the Laplace-corrected estimate as if it were the truth, and
  explores with epsilon-greedy on top (collect -> estimate -> plan -> act, repeated).
* **R-MAX** plans on an optimistic model: every pair tried fewer than ``m`` times leads to a
  fictitious absorbing state that pays ``r_max`` forever, so the greedy plan drives the agent to
  the unknown pairs until each is known. It is PAC: with probability ``1 - delta`` all but a
  polynomial number of its steps are ``epsilon``-optimal (Brafman and Tennenholtz, 2002).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import BoolArray, FloatArray, IntArray, Seed
from bellkit.choice import greedy, near_best, random_among
from bellkit.estimation.estimate import ModelEstimator
from bellkit.mdp.model import FiniteMDP
from bellkit.seeding import make_rng
from bellkit.specs import check_count, check_number

__all__ = ["ModelBasedResult", "certainty_equivalence", "optimistic_model", "rmax", "rmax_values"]


@dataclass(frozen=True, eq=False)
class ModelBasedResult:
    """What a model-based agent did.

    Attributes:
        method: ``"certainty_equivalence"`` or ``"rmax"``.
        Q: The last plan's action values ``(S, A)``.
        policy: Greedy policy of the last plan ``(S,)``.
        checkpoints: Steps at which the greedy policy was checked against the true model.
        optimal: Whether the greedy policy was optimal (from the initial distribution) at each.
        steps_to_optimal: First checkpoint at which it was optimal (``None`` if never).
        replans: How many times the agent planned.
        estimator: The counts gathered.
    """

    method: str
    Q: FloatArray
    policy: IntArray
    checkpoints: IntArray
    optimal: BoolArray
    steps_to_optimal: int | None
    replans: int
    estimator: ModelEstimator

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("method", "Q", "steps_to_optimal", "replans"))

    def _repr_html_(self) -> str:
        """The notebook view: the method, when its greedy policy became optimal, and how often it planned."""
        from bellkit._display import card, num

        reached = "never" if self.steps_to_optimal is None else f"after {num(self.steps_to_optimal)} steps"
        facts = [
            ("method", self.method),
            ("states x actions", f"{num(self.Q.shape[0])} x {num(self.Q.shape[1])}"),
            ("greedy policy optimal", reached),
            ("optimal at checkpoints", f"{num(int(self.optimal.sum()))} of {num(self.optimal.size)}"),
            ("replans", num(self.replans)),
        ]
        return card("ModelBasedResult", facts)


def certainty_equivalence(
    mdp: FiniteMDP,
    steps: int,
    epsilon: float = 0.1,
    replan_every: int = 50,
    laplace: float = 1.0,
    check_every: int = 100,
    seed: Seed = None,
) -> ModelBasedResult:
    """Estimate, plan, act epsilon-greedily in the plan, and re-plan every ``replan_every`` steps.

    Args:
        mdp: The true model; the agent only samples from it through ``mdp.to_env()`` (it is also
            used, outside the agent, to check the greedy policy at each checkpoint).
        steps: Environment steps.
        epsilon: Exploration rate of the epsilon-greedy behaviour.
        replan_every: Steps between plans.
        laplace: Pseudo-count of the estimate (1: the lecture's Laplace correction).
        check_every: Steps between optimality checks.
        seed: Seed for the env and the agent.

    Returns:
        A :class:`ModelBasedResult`.
    """
    from bellkit.planning import value_iteration

    def plan(est: ModelEstimator) -> FloatArray:
        model = est.estimate(mdp.gamma, laplace=laplace, terminal=mdp.terminal).mdp
        return np.asarray(value_iteration(model, tol=1e-8).Q)

    return _run(
        "certainty_equivalence",
        mdp,
        steps,
        epsilon,
        plan,
        lambda est, t: t % replan_every == 0,
        check_every,
        seed,
    )


def rmax(
    mdp: FiniteMDP,
    steps: int,
    r_max: float,
    m: int = 20,
    check_every: int = 100,
    seed: Seed = None,
) -> ModelBasedResult:
    """R-MAX: plan on the optimistic model and act greedily; re-plan when a pair becomes known.

    Args:
        mdp: The true model, sampled through ``mdp.to_env()`` (and used to check the policy).
        steps: Environment steps.
        r_max: An upper bound on the reward (R-MAX assumes one is known).
        m: Visits after which a pair counts as known.
        check_every: Steps between optimality checks.
        seed: Seed for the env and the agent.

    Returns:
        A :class:`ModelBasedResult`.

    References:
        Brafman and Tennenholtz, "R-MAX - A general polynomial time algorithm for near-optimal
        reinforcement learning", JMLR 3 (2002).
    """
    m = check_count("m", m)
    if mdp.gamma >= 1:
        raise ValueError("rmax needs gamma < 1 (its optimistic values are r_max / (1 - gamma))")
    known_before = np.zeros((mdp.n_states, mdp.n_actions), dtype=bool)

    def plan(est: ModelEstimator) -> FloatArray:
        known_before[:] = est.visits >= m
        return rmax_values(est, mdp.gamma, r_max, m, mdp.terminal)

    def replan(est: ModelEstimator, t: int) -> bool:
        return bool(((est.visits >= m) != known_before).any())

    return _run("rmax", mdp, steps, 0.0, plan, replan, check_every, seed)


def rmax_values(est: ModelEstimator, gamma: float, r_max: float, m: int, terminal: Any) -> FloatArray:
    """R-MAX's plan ``Q`` from the counts: the exploration agents' one rule (``bk.exploration``'s ``rmax:m``).

    A pair tried fewer than ``m`` times is worth ``r_max / (1 - gamma)``; the others back up the
    empirical model (:func:`bellkit.exploration.kernels.extended_value_iteration` with no
    confidence width). A terminal state is absorbing and earns 0. The same values as value
    iteration on :func:`optimistic_model`.
    """
    from bellkit.exploration import kernels as k

    S, A = est.n_states, est.n_actions
    N = est.visits.astype(np.float64)
    P_hat, r_hat = np.zeros((S, A, S)), np.zeros((S, A))
    k.empirical_model(N, est.counts.toarray().reshape(S, A, S), est.reward_sum, 0.0, P_hat, r_hat)
    term = np.asarray(terminal, dtype=bool)
    P_hat[term] = np.eye(S)[term][:, None, :]
    r_hat[term] = 0.0
    pinned = np.zeros((S, A), dtype=bool)
    k.unknown_pairs(N, float(m), pinned)
    pinned &= ~term[:, None]
    V, Q = np.zeros(S), np.zeros((S, A))
    vmax = r_max / (1.0 - gamma)
    k.extended_value_iteration(
        P_hat, r_hat, np.zeros((S, A)), pinned, vmax, gamma, V, Q, 1e-12 * max(1.0, abs(vmax)), 10**7
    )
    return Q


def optimistic_model(est: ModelEstimator, gamma: float, r_max: float, m: int, terminal: Any) -> FiniteMDP:
    """R-MAX's optimistic model over ``S + 1`` states, to read (the agents plan with :func:`rmax_values`).

    Known pairs (``#(s,a) >= m``) use the empirical estimate; the others jump to an extra
    absorbing state ``S`` that pays ``r_max`` for ever (value ``r_max / (1 - gamma)``).
    """
    S, A = est.n_states, est.n_actions
    known = (est.visits >= m).ravel()
    counts = est.counts.astype(np.float64)
    n = est.visits.ravel().astype(np.float64)
    scale = np.where(known, 1.0 / np.maximum(n, 1.0), 0.0)
    explicit = sp.csr_array(sp.diags_array(scale) @ counts)
    unknown_rows = np.flatnonzero(~known)
    heaven = sp.csr_array(
        (
            np.ones(unknown_rows.size + A),
            (np.concatenate([unknown_rows, S * A + np.arange(A)]), np.full(unknown_rows.size + A, S)),
        ),
        shape=((S + 1) * A, S + 1),
    )
    explicit.resize(((S + 1) * A, S + 1))
    T = sp.csr_array(explicit + heaven)
    R_hat = np.where(est.visits > 0, est.reward_sum / np.maximum(est.visits, 1), 0.0)
    R = np.vstack([np.where(known.reshape(S, A), R_hat, r_max), np.full((1, A), r_max)])
    term = np.append(np.asarray(terminal, dtype=bool), False)
    return FiniteMDP(T, R, gamma, terminal=term)


def _run(
    method: str,
    mdp: FiniteMDP,
    steps: int,
    epsilon: float,
    plan: Any,
    replan: Any,
    check_every: int,
    seed: Seed,
) -> ModelBasedResult:
    from bellkit.planning import evaluate_policy, policy_iteration

    steps = check_count("steps", steps)
    epsilon = check_number("epsilon", epsilon, low=0.0, high=1.0)
    rng = make_rng(seed)
    env = mdp.to_env()
    est = ModelEstimator(mdp.n_states, mdp.n_actions)
    best = float(mdp.initial @ policy_iteration(mdp).V)
    tol = 1e-6 * max(1.0, abs(best))
    Q = plan(est)
    replans = 1
    checkpoints, optimal = [], []
    s, _ = env.reset(seed=int(rng.integers(2**31)))
    for t in range(1, steps + 1):
        if rng.random() < epsilon:
            a = int(rng.integers(mdp.n_actions))
        else:
            # Planned values equal up to rounding count as tied; one is picked at random.
            a = int(random_among(near_best(Q[int(s)][None]), rng)[0])
        s_next, r, terminated, truncated, _ = env.step(a)
        est.update(int(s), a, float(r), int(s_next), bool(terminated))
        s = env.reset()[0] if terminated or truncated else s_next
        if replan(est, t):
            Q = plan(est)
            replans += 1
        if t % check_every == 0:
            policy = greedy(Q)
            checkpoints.append(t)
            optimal.append(float(mdp.initial @ evaluate_policy(mdp, policy)) >= best - tol)
    opt = np.asarray(optimal, dtype=bool)
    first = int(np.asarray(checkpoints)[opt][0]) if opt.any() else None
    return ModelBasedResult(
        method,
        Q,
        greedy(Q),
        np.asarray(checkpoints, dtype=np.int64),
        opt,
        first,
        replans,
        est,
    )
