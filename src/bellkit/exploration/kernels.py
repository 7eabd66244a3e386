"""The exploration agents' rules, written once and compiled: planning from counts, acting, learning.

Every function here is a pure function of its arguments (arrays it fills are named ``out`` or
documented), compiled by numba. The readable Python driver (:func:`bellkit.exploration.drivers.run_python`)
calls them one step at a time; the compiled driver at the bottom of this file (:func:`run_many`)
calls the same functions in a loop over seeds and steps. Both draw from the same per-seed
xoroshiro128+ stream as the tabular learners (:func:`bellkit.tabular.step.seed_state`), so on the
same seed they give the same numbers bit for bit.

The planners, each beside its paper:

* :func:`optimistic_expectation` -- the inner maximisation of extended value iteration (Jaksch,
  Ortner and Auer 2010, Figure 2): the most valuable ``p`` within L1 distance ``eps`` of ``p_hat``.
* :func:`extended_value_iteration` -- value iteration over the optimistic models, discounted
  (MBIE, Strehl and Littman 2008) or average reward (UCRL2); with ``eps = 0`` it is plain value
  iteration on the estimate (certainty equivalence, MBIE-EB's bonus, R-MAX's known pairs, PSRL's
  sampled model).
* :func:`extended_backward_induction` -- the finite-horizon form (episodic UCRL2, PSRL, CE).
* :func:`ucbvi_plan` -- UCBVI (Azar, Osband and Munos 2017): backward induction with a Hoeffding
  or Bernstein bonus.
* :func:`sample_posterior` -- PSRL (Osband, Russo and Van Roy 2013): a model drawn from the
  Dirichlet posterior on ``T`` and the Normal-Gamma posterior on ``R``.

The bonus and confidence widths live in :func:`mbie_widths`, :func:`ucrl2_widths`,
:func:`mbie_eb_bonus` and :func:`ucbvi_bonus`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange

from bellkit._cache import numba_cache
from bellkit.planning._kernels import finite_horizon_policy_q
from bellkit.tabular.step import epsilon_greedy, epsilon_greedy_weight, q_learning_target, td_update, uniform

#: numba's on-disk cache, where a writable folder exists (bellkit._cache).
CACHE = numba_cache()

CE, RMAX, MBIE, MBIE_EB, UCBVI, PSRL, UCRL2, Q_LEARNING, OPTIMISTIC_Q = range(9)


@njit(cache=CACHE)
def is_model_based(kind: int) -> bool:
    """Whether the agent plans on a model (CE .. UCRL2), not a model-free learner."""
    return kind <= UCRL2


class Rule(NamedTuple):
    """An agent as numbers the kernels read (built by :meth:`bellkit.exploration.agents.Agent.rule`).

    Each parameter has its own field; an agent reads only its own (the others keep their defaults).
    """

    kind: int
    """The agent code (``CE`` .. ``OPTIMISTIC_Q``)."""
    epsilon: float
    """Probability of a uniformly random action (``ce:eps``, ``q-learning:eps``; 0 for the others)."""
    r_max: float
    """The reward bound the optimistic agents are told."""
    gamma: float
    """Discount of the planners in the continuing case (1: average reward)."""
    horizon: int
    """Episode length; 0: continuing."""
    tol: float
    """Value iteration's tolerance (relative to ``r_max / (1 - gamma)``, or ``r_max`` for the average)."""
    max_iter: int
    """Value iteration's sweep cap per plan."""
    laplace: float = 0.0
    """CE: the estimate's pseudo-count."""
    m: float = 1.0
    """R-MAX: visits after which a pair is known."""
    delta: float = 0.05
    """MBIE, UCRL2, UCBVI: the confidence parameter (widths hold with probability ``1 - delta``)."""
    scale: float = 1.0
    """MBIE, UCBVI: what the widths or bonuses are multiplied by."""
    beta: float = 0.0
    """MBIE-EB: the bonus, in units of ``r_max``."""
    bernstein: bool = True
    """UCBVI: the Bernstein bonus (else Hoeffding's)."""
    prior: float = 1.0
    """PSRL: the Dirichlet prior's pseudo-count."""
    tsde: bool = False
    """PSRL: TSDE's epochs (else the doubling rule)."""
    alpha: float = 0.1
    """Q-learning, optimistic Q-learning: the step size."""


class TrueModel(NamedTuple):
    """The environment the agents act in, as the driver samples it (``T`` in CSR)."""

    indptr: Any
    indices: Any
    cum: Any
    """Cumulative probability within each row."""
    prob: Any
    """Each entry's probability."""
    reward: Any
    """What a step to each entry pays."""
    R: Any
    """Expected reward ``(S, A)``, for the episodes' exact values."""
    terminal: Any
    init_cdf: Any
    initial: Any


# ---------------------------------------------------------------------- random draws
@njit(cache=CACHE)
def draw(st: Any) -> float:
    """The stream's next uniform number in [0, 1) (what ``uniform`` gives compiled)."""
    return float(uniform(st))


@njit(cache=CACHE)
def normal(st: Any) -> float:
    """A standard normal (Box-Muller, two draws)."""
    u1 = 1.0 - uniform(st)  # (0, 1]
    u2 = uniform(st)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=CACHE)
def gamma_draw(shape: float, st: Any) -> float:
    """A Gamma(shape, 1) draw (Marsaglia and Tsang 2000; ``shape < 1`` by the boost ``U^(1/shape)``).

    ``shape = 1`` (a Dirichlet prior's unseen successor) is the exponential ``-log U``, one draw.
    """
    if shape == 1.0:
        return -math.log(1.0 - uniform(st))
    boost = 1.0
    if shape < 1.0:
        boost = (1.0 - uniform(st)) ** (1.0 / shape)
        shape += 1.0
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = normal(st)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = 1.0 - uniform(st)
        if math.log(u) < 0.5 * x * x + d - d * v + d * math.log(v):
            return d * v * boost


# ---------------------------------------------------------------------- the planners
@njit(cache=CACHE)
def optimistic_expectation(p_hat: Any, eps: float, V: Any, order: Any) -> float:
    """``max p . V`` over distributions ``p`` with ``||p - p_hat||_1 <= eps`` (Jaksch et al., Figure 2).

    Moves ``eps / 2`` of mass (at most what the others hold) onto the most valuable state
    ``order[0]``, taking it from the least valuable states first. ``order`` sorts the states by
    ``V``, highest first. With ``eps = 0`` this is ``p_hat . V``.
    """
    S = V.shape[0]
    value = 0.0
    for j in range(S):
        value += p_hat[j] * V[j]
    if eps <= 0.0:
        return value
    best = order[0]
    add = min(eps / 2.0, 1.0 - p_hat[best])
    if add <= 0.0:
        return value
    value += add * V[best]
    left = add
    for k in range(S - 1, 0, -1):
        j = order[k]
        take = min(p_hat[j], left)
        value -= take * V[j]
        left -= take
        if left <= 0.0:
            break
    return float(value)


@njit(cache=CACHE)
def extended_value_iteration(
    P_hat: Any,
    r: Any,
    eps: Any,
    pinned: Any,
    q_pinned: float,
    gamma: float,
    V: Any,
    Q: Any,
    tol: float,
    max_iter: int,
) -> int:
    """Value iteration over the models within ``eps[s, a]`` (L1) of ``P_hat``, warm-started from ``V``.

    ``Q[s, a] = r[s, a] + gamma * max_p p . V`` (:func:`optimistic_expectation`), except that a
    pinned pair's ``Q`` is ``q_pinned`` (R-MAX's and MBIE's unknown pairs: ``r_max / (1 - gamma)``).
    Discounted (``gamma < 1``) it stops when ``max |V' - V| < tol``; undiscounted (``gamma = 1``,
    UCRL2's average reward) when ``span(V' - V) < tol``, and keeps ``V`` relative (``min V = 0``).
    ``V`` and ``Q`` are updated in place.

    Returns:
        Sweeps done.
    """
    S, A = r.shape
    V_new = np.empty(S)
    it = 0
    while it < max_iter:
        it += 1
        order = np.argsort(-V, kind="mergesort")
        for s in range(S):
            best = -np.inf
            for a in range(A):
                if pinned[s, a]:
                    q = q_pinned
                else:
                    q = r[s, a] + gamma * optimistic_expectation(P_hat[s, a], eps[s, a], V, order)
                Q[s, a] = q
                if q > best:
                    best = q
            V_new[s] = best
        if gamma < 1.0:
            diff = 0.0
            for s in range(S):
                diff = max(diff, abs(V_new[s] - V[s]))
                V[s] = V_new[s]
            if diff < tol:
                break
        else:
            lo, hi = np.inf, -np.inf
            for s in range(S):
                d = V_new[s] - V[s]
                lo, hi = min(lo, d), max(hi, d)
            base = V_new.min()
            for s in range(S):
                V[s] = V_new[s] - base
            if hi - lo < tol:
                break
    return it


@njit(cache=CACHE)
def extended_backward_induction(P_hat: Any, r: Any, eps: Any, terminal: Any, cap: float, Q: Any) -> None:
    """Finite-horizon extended value iteration: ``Q[h] = min(cap_h, r + max_p p . V_{h+1})``, h = H-1..0.

    ``V_H = 0`` and terminal states are worth 0; ``cap_h = cap * (H - h)`` bounds an optimistic
    value by what ``H - h`` steps can earn (``cap = inf``: no bound). ``Q`` is ``(H, S, A)``.
    """
    H, S, A = Q.shape
    V = np.zeros(S)
    for h in range(H - 1, -1, -1):
        order = np.argsort(-V, kind="mergesort")
        limit = cap * (H - h)
        for s in range(S):
            for a in range(A):
                Q[h, s, a] = min(limit, r[s, a] + optimistic_expectation(P_hat[s, a], eps[s, a], V, order))
        for s in range(S):
            V[s] = 0.0 if terminal[s] else Q[h, s].max()


@njit(cache=CACHE)
def ucbvi_bonus(n: float, var: float, H: int, L: float, bernstein: bool, scale: float) -> float:
    """UCBVI's bonus for a pair tried ``n`` times (Azar et al. 2017, Algorithms 3 and 4).

    Hoeffding: ``scale * H * sqrt(L / n)``. Bernstein: ``scale * (sqrt(2 L Var / n) + 7 H L / (3 n))``
    with ``Var`` the empirical variance of ``V_{h+1}`` under ``p_hat`` (the empirical-Bernstein
    form, without Azar et al.'s correction term). ``L = ln(5 S A T / delta)``.
    """
    if bernstein:
        return scale * (math.sqrt(2.0 * L * var / n) + 7.0 * H * L / (3.0 * n))
    return scale * H * math.sqrt(L / n)


@njit(cache=CACHE)
def ucbvi_plan(
    P_hat: Any, r: Any, N: Any, terminal: Any, r_max: float, L: float, bernstein: bool, scale: float, Q: Any
) -> None:
    """UCBVI: ``Q_h = min(r_max (H - h), r + p_hat . V_{h+1} + b_h)``; an untried pair gets the cap.

    ``Q`` is ``(H, S, A)``; ``V_H = 0``; terminal states are worth 0.
    """
    H, S, A = Q.shape
    V = np.zeros(S)
    for h in range(H - 1, -1, -1):
        limit = r_max * (H - h)
        for s in range(S):
            for a in range(A):
                n = N[s, a]
                if n == 0:
                    Q[h, s, a] = limit
                    continue
                mean = 0.0
                second = 0.0
                for j in range(S):
                    mean += P_hat[s, a, j] * V[j]
                    second += P_hat[s, a, j] * V[j] * V[j]
                var = max(0.0, second - mean * mean)
                b = ucbvi_bonus(n, var, H, L, bernstein, scale)
                Q[h, s, a] = min(limit, r[s, a] + mean + b)
        for s in range(S):
            V[s] = 0.0 if terminal[s] else Q[h, s].max()


@njit(cache=CACHE)
def mbie_widths(N: Any, delta: float, scale: float, r_max: float, eps: Any, r_width: Any) -> None:
    """MBIE's confidence widths (Strehl and Littman 2008, Section 3): on ``T`` (L1) and on ``R``.

    ``eps_T = scale * sqrt(2 [ln(2^S - 2) - ln delta] / n)`` and ``eps_R = scale * r_max *
    sqrt(ln(2 / delta) / (2 n))``, for ``n = N[s, a] >= 1``.
    """
    S, A = N.shape
    log_sets = S * math.log(2.0) if S > 40 else math.log(2.0**S - 2.0) if S > 1 else 0.0
    for s in range(S):
        for a in range(A):
            n = max(N[s, a], 1.0)
            eps[s, a] = scale * math.sqrt(2.0 * (log_sets - math.log(delta)) / n)
            r_width[s, a] = scale * r_max * math.sqrt(math.log(2.0 / delta) / (2.0 * n))


@njit(cache=CACHE)
def ucrl2_widths(N: Any, t: float, delta: float, r_max: float, eps: Any, r_width: Any) -> None:
    """UCRL2's confidence widths at the start of an episode at time ``t`` (Jaksch et al. 2010, Figure 1).

    ``eps_T = sqrt(14 S ln(2 A t / delta) / max(1, n))`` and ``eps_R = r_max * sqrt(7 ln(2 S A t /
    delta) / (2 max(1, n)))``.
    """
    S, A = N.shape
    t = max(t, 1.0)
    for s in range(S):
        for a in range(A):
            n = max(N[s, a], 1.0)
            eps[s, a] = math.sqrt(14.0 * S * math.log(2.0 * A * t / delta) / n)
            r_width[s, a] = r_max * math.sqrt(7.0 * math.log(2.0 * S * A * t / delta) / (2.0 * n))


@njit(cache=CACHE)
def unknown_pairs(N: Any, m: float, out: Any) -> None:
    """R-MAX's unknown pairs, tried fewer than ``m`` times (Brafman and Tennenholtz 2002).

    The planners value them at ``r_max / (1 - gamma)`` (``r_max`` per step left, episodic).
    """
    S, A = N.shape
    for s in range(S):
        for a in range(A):
            out[s, a] = N[s, a] < m


@njit(cache=CACHE)
def mbie_eb_bonus(n: float, beta: float) -> float:
    """MBIE-EB's exploration bonus ``beta / sqrt(n)`` (Strehl and Littman 2008, Section 4).

    The agent's spec gives ``beta`` in units of ``r_max`` (``mbie-eb:0.1`` on RiverSwim: 1000).
    """
    return beta / math.sqrt(n)


@njit(cache=CACHE)
def empirical_model(N: Any, Nsas: Any, Rsum: Any, laplace: float, P_hat: Any, r_hat: Any) -> None:
    """``P_hat = (#(s,a,s') + L) / (#(s,a) + L S)`` and ``r_hat`` the mean reward (0 for an untried pair).

    ``L = laplace`` (1: the lecture's Laplace correction; 0: the maximum-likelihood estimate, with
    an untried pair's row uniform).
    """
    S, A = N.shape
    for s in range(S):
        for a in range(A):
            n = N[s, a]
            r_hat[s, a] = Rsum[s, a] / n if n > 0 else 0.0
            denom = n + laplace * S
            for j in range(S):
                if denom > 0:
                    P_hat[s, a, j] = (Nsas[s, a, j] + laplace) / denom
                else:
                    P_hat[s, a, j] = 1.0 / S


@njit(cache=CACHE)
def normal_gamma_posterior(
    n: float, total: float, squares: float, prior: Any
) -> tuple[float, float, float, float]:
    """The Normal-Gamma posterior ``(mu, kappa, alpha, beta)`` of a mean reward after ``n`` rewards.

    ``prior = (mu0, kappa0, alpha0, beta0)``; with the sample mean ``m`` and ``SS = sum (x - m)^2``:
    ``kappa = kappa0 + n``, ``mu = (kappa0 mu0 + n m) / kappa``, ``alpha = alpha0 + n / 2``,
    ``beta = beta0 + SS / 2 + kappa0 n (m - mu0)^2 / (2 kappa)`` (Murphy 2007, eq. 85-89).
    """
    mu0, kappa0, alpha0, beta0 = prior[0], prior[1], prior[2], prior[3]
    if n == 0:
        return mu0, kappa0, alpha0, beta0
    m = total / n
    ss = max(0.0, squares - n * m * m)
    kappa = kappa0 + n
    mu = (kappa0 * mu0 + n * m) / kappa
    alpha = alpha0 + n / 2.0
    beta = beta0 + ss / 2.0 + kappa0 * n * (m - mu0) ** 2 / (2.0 * kappa)
    return mu, kappa, alpha, beta


@njit(cache=CACHE)
def sample_posterior(
    N: Any, Nsas: Any, Rsum: Any, R2sum: Any, dirichlet: float, prior: Any, st: Any, P: Any, r: Any
) -> None:
    """PSRL's draw: ``T[s, a] ~ Dirichlet(dirichlet + #(s,a,.))``, ``R[s, a]`` from a Normal-Gamma posterior.

    The reward's precision ``tau ~ Gamma(alpha, 1 / beta)``, then its mean ``~ N(mu, 1 / (kappa tau))``.
    """
    S, A = N.shape
    for s in range(S):
        for a in range(A):
            total = 0.0
            for j in range(S):
                g = gamma_draw(dirichlet + Nsas[s, a, j], st)
                P[s, a, j] = g
                total += g
            for j in range(S):
                P[s, a, j] /= total
            mu, kappa, alpha, beta = normal_gamma_posterior(N[s, a], Rsum[s, a], R2sum[s, a], prior)
            tau = gamma_draw(alpha, st) / beta
            r[s, a] = mu + normal(st) / math.sqrt(kappa * tau)


# ---------------------------------------------------------------------- acting, learning, the policy in force
@njit(cache=CACHE)
def greedy_sets(Q: Any, out: Any) -> bool:
    """The set of maximal actions of each row of ``Q`` as a bit mask; returns whether any row changed."""
    S = Q.shape[0]
    changed = False
    for s in range(S):
        best = Q[s].max()
        bits = np.int64(0)
        for a in range(Q.shape[1]):
            if Q[s, a] == best:
                bits |= np.int64(1) << np.int64(a)
        if bits != out[s]:
            out[s] = bits
            changed = True
    return changed


@njit(cache=CACHE)
def act(q_row: Any, epsilon: float, st: Any) -> int:
    """The tabular learners' epsilon-greedy rule (ties uniformly at random): one implementation."""
    return int(epsilon_greedy(q_row, epsilon, st))


@njit(cache=CACHE)
def record(N: Any, Nsas: Any, Rsum: Any, R2sum: Any, s: int, a: int, r: float, s2: int) -> None:
    """Count the transition ``(s, a, r, s2)``."""
    N[s, a] += 1.0
    Nsas[s, a, s2] += 1.0
    Rsum[s, a] += r
    R2sum[s, a] += r * r


@njit(cache=CACHE)
def q_update(Q: Any, N: Any, s: int, a: int, r: float, s2: int, terminated: bool, rule: Any) -> None:
    """One Q-learning update with step size ``alpha`` (the tabular learners' target and TD step)."""
    target = q_learning_target(r, Q[s2], rule.gamma, terminated)
    Q[s, a] = td_update(Q[s, a], target, rule.alpha)


@njit(cache=CACHE)
def sample_step(model: Any, s: int, a: int, A: int, st: Any) -> tuple[int, float]:
    """A next state from ``T[s, a]`` and what the step pays (one draw)."""
    row = s * A + a
    lo, hi = model.indptr[row], model.indptr[row + 1]
    u = uniform(st) * model.cum[hi - 1]
    k = hi - 1
    for j in range(lo, hi):
        if u < model.cum[j]:
            k = j
            break
    return model.indices[k], model.reward[k]


@njit(cache=CACHE)
def start_state(model: Any, st: Any) -> int:
    """A first state drawn from the initial distribution (one draw)."""
    S = model.init_cdf.shape[0]
    u = uniform(st) * model.init_cdf[S - 1]
    for j in range(S):
        if u < model.init_cdf[j]:
            return j
    return int(S - 1)


@njit(cache=CACHE)
def episode_value(model: Any, sets: Any, epsilon: float, A: int) -> float:
    """The exact expected return of one episode under the policy in force, from the initial distribution.

    ``sets`` is ``(H, S)``: at step ``h`` in ``s`` the policy picks uniformly among the actions
    of ``sets[h, s]`` with probability ``1 - epsilon``, and any action with ``epsilon``; its value
    is the one finite-horizon value of a policy, ``finite_horizon_policy_q``.
    """
    H, S = sets.shape
    pi = np.zeros((H, S, A))
    for h in range(H):
        for s in range(S):
            bits = sets[h, s]
            n_set = 0
            for a in range(A):
                n_set += (bits >> np.int64(a)) & np.int64(1)
            for a in range(A):
                pi[h, s, a] = epsilon_greedy_weight((bits >> np.int64(a)) & np.int64(1), 1, n_set, A, epsilon)
    V = finite_horizon_policy_q(
        model.indptr, model.indices, model.prob, model.R.ravel(), 1.0, model.terminal, pi, 0,
        np.zeros((0, S, A)), np.zeros(0),
    )  # fmt: skip
    total = 0.0
    for s in range(S):
        total += model.initial[s] * V[s]
    return total


# ---------------------------------------------------------------------- one agent's state and plan
class Counts(NamedTuple):
    """What one seed's agent has: counts, its plan and the bookkeeping of its episodes."""

    N: Any
    Nsas: Any
    Rsum: Any
    R2sum: Any
    N_epoch: Any
    """Visits at the start of the current epoch (UCRL2's and PSRL's doubling rule)."""
    Q: Any
    """``(H, S, A)`` episodic, ``(1, S, A)`` continuing."""
    V: Any
    P_hat: Any
    r_hat: Any
    eps: Any
    r_width: Any
    pinned: Any
    sets: Any
    """The policy in force as bit masks ``(H, S)`` (``(1, S)`` continuing)."""
    terminal: Any


def new_counts(S: int, A: int, H: int, rule: Rule, terminal: Any) -> Counts:
    """Zero counts and the agent's first values (optimistic ones for the optimistic agents)."""
    q0 = rule.r_max / (1.0 - rule.gamma) if rule.kind == OPTIMISTIC_Q else 0.0
    return Counts(
        np.zeros((S, A)),
        np.zeros((S, A, S)),
        np.zeros((S, A)),
        np.zeros((S, A)),
        np.zeros((S, A)),
        np.full((max(H, 1), S, A), q0),
        np.zeros(S),
        np.zeros((S, A, S)),
        np.zeros((S, A)),
        np.zeros((S, A)),
        np.zeros((S, A)),
        np.zeros((S, A), dtype=np.bool_),
        np.zeros((max(H, 1), S), dtype=np.int64),
        np.ascontiguousarray(terminal, dtype=np.bool_),
    )


# ---------------------------------------------------------------------- one planner per agent
@njit(cache=CACHE)
def plan(c: Any, rule: Any, t: int, total_steps: int, st: Any) -> None:
    """The agent's plan from its counts at time ``t``: fills ``c.Q`` (and ``c.V``)."""
    kind = rule.kind
    if kind == CE:
        plan_ce(c, rule)
    elif kind == RMAX:
        plan_rmax(c, rule)
    elif kind == MBIE:
        plan_mbie(c, rule)
    elif kind == MBIE_EB:
        plan_mbie_eb(c, rule)
    elif kind == UCBVI:
        plan_ucbvi(c, rule, total_steps)
    elif kind == PSRL:
        plan_psrl(c, rule, st)
    elif kind == UCRL2:
        plan_ucrl2(c, rule, t)


@njit(cache=CACHE)
def plan_ce(c: Any, rule: Any) -> None:
    """Certainty equivalence: the Laplace-corrected estimate, planned as if it were the truth."""
    empirical_model(c.N, c.Nsas, c.Rsum, rule.laplace, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    c.pinned[:] = False
    _solve(c, rule, c.r_hat, np.inf, rule.gamma, rule.tol * _vmax(rule))


@njit(cache=CACHE)
def plan_rmax(c: Any, rule: Any) -> None:
    """R-MAX: the empirical model, each pair tried fewer than ``m`` times worth ``r_max`` for ever."""
    empirical_model(c.N, c.Nsas, c.Rsum, 0.0, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    unknown_pairs(c.N, rule.m, c.pinned)
    _solve(c, rule, c.r_hat, rule.r_max, rule.gamma, rule.tol * _vmax(rule))


@njit(cache=CACHE)
def plan_mbie(c: Any, rule: Any) -> None:
    """MBIE: the best model within ``mbie_widths`` of the estimate, rewards raised by theirs."""
    empirical_model(c.N, c.Nsas, c.Rsum, 0.0, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    mbie_widths(c.N, rule.delta, rule.scale, rule.r_max, c.eps, c.r_width)
    unknown_pairs(c.N, 1.0, c.pinned)  # an untried pair: r_max / (1 - gamma)
    r = np.minimum(c.r_hat + c.r_width, rule.r_max)
    _solve(c, rule, r, rule.r_max, rule.gamma, rule.tol * _vmax(rule))


@njit(cache=CACHE)
def plan_mbie_eb(c: Any, rule: Any) -> None:
    """MBIE-EB: the empirical model with the bonus ``mbie_eb_bonus`` on every tried pair."""
    empirical_model(c.N, c.Nsas, c.Rsum, 0.0, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    S, A = c.N.shape
    r = c.r_hat.copy()
    for s in range(S):
        for a in range(A):
            if c.N[s, a] > 0:
                r[s, a] += mbie_eb_bonus(c.N[s, a], rule.beta * rule.r_max)
    unknown_pairs(c.N, 1.0, c.pinned)  # an untried pair: r_max / (1 - gamma)
    _solve(c, rule, r, rule.r_max, rule.gamma, rule.tol * _vmax(rule))


@njit(cache=CACHE)
def plan_ucbvi(c: Any, rule: Any, total_steps: int) -> None:
    """UCBVI: backward induction on the empirical model with ``ucbvi_bonus`` (episodic)."""
    empirical_model(c.N, c.Nsas, c.Rsum, 0.0, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    S, A = c.N.shape
    L = math.log(5.0 * S * A * max(total_steps, 1) / rule.delta)
    ucbvi_plan(c.P_hat, c.r_hat, c.N, c.terminal, rule.r_max, L, rule.bernstein, rule.scale, c.Q)


@njit(cache=CACHE)
def plan_psrl(c: Any, rule: Any, st: Any) -> None:
    """PSRL: one model drawn from the posterior (``sample_posterior``), planned undiscounted."""
    prior = np.array([0.0, 1.0, 1.0, rule.r_max * rule.r_max])
    sample_posterior(c.N, c.Nsas, c.Rsum, c.R2sum, rule.prior, prior, st, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    c.pinned[:] = False
    _solve(c, rule, c.r_hat, np.inf, 1.0, rule.tol * rule.r_max)


@njit(cache=CACHE)
def plan_ucrl2(c: Any, rule: Any, t: int) -> None:
    """UCRL2: extended value iteration within ``ucrl2_widths``, to ``1 / sqrt(t)`` (Jaksch et al.)."""
    empirical_model(c.N, c.Nsas, c.Rsum, 0.0, c.P_hat, c.r_hat)
    c.eps[:] = 0.0
    ucrl2_widths(c.N, float(t), rule.delta, rule.r_max, c.eps, c.r_width)
    c.pinned[:] = False
    r = np.minimum(c.r_hat + c.r_width, rule.r_max)
    _solve(c, rule, r, rule.r_max, 1.0, max(rule.tol, 1.0 / math.sqrt(max(t, 1))) * rule.r_max)


@njit(cache=CACHE)
def _vmax(rule: Any) -> float:
    """The value scale: ``r_max / (1 - gamma)``, or ``r_max`` undiscounted."""
    return float(rule.r_max / (1.0 - rule.gamma) if rule.gamma < 1.0 else rule.r_max)


@njit(cache=CACHE)
def _solve(c: Any, rule: Any, r: Any, cap: float, gamma: float, tol: float) -> None:
    """Plan on ``(c.P_hat, r)`` within ``c.eps``, the pinned pairs at their optimistic value.

    Episodic: extended backward induction, values capped at ``cap (H - h)``; a pinned pair pays
    ``r_max`` at every step left. Continuing: extended value iteration at ``gamma`` (1: average
    reward) to ``tol``.
    """
    H = rule.horizon
    if H > 0:
        S, A = c.N.shape
        for s in range(S):
            for a in range(A):
                if c.pinned[s, a]:
                    r[s, a] = rule.r_max * H  # capped to r_max (H - h) below
                    c.eps[s, a] = 0.0
        extended_backward_induction(c.P_hat, r, c.eps, c.terminal, cap, c.Q)
        return
    extended_value_iteration(c.P_hat, r, c.eps, c.pinned, _vmax(rule), gamma, c.V, c.Q[0], tol, rule.max_iter)


@njit(cache=CACHE)
def replans(c: Any, rule: Any, t: int, s: int, a: int, t_epoch: int, last_epoch: int) -> bool:
    """Whether a continuing agent plans again after the step ``t`` from ``(s, a)``.

    CE, MBIE and MBIE-EB: after every step. R-MAX: when ``(s, a)`` becomes known (``m`` visits).
    UCRL2 and PSRL: the doubling rule, when the visits to ``(s, a)`` in this epoch reach
    ``max(1, visits before it)`` (Jaksch et al. 2010; for posterior sampling, Agrawal and Jia 2017).
    PSRL with ``psrl:PRIOR:tsde``: TSDE's rule (Ouyang et al. 2017), when this epoch (it began at
    ``t_epoch``) is longer than the last (``last_epoch`` steps) or ``(s, a)``'s visits have doubled.
    """
    kind = rule.kind
    if kind == CE or kind == MBIE or kind == MBIE_EB:  # noqa: SIM109 (numba)
        return True
    if kind == RMAX:
        return bool(c.N[s, a] == rule.m)
    if kind == PSRL and rule.tsde:
        return bool(t - t_epoch > last_epoch or c.N[s, a] > 2.0 * max(1.0, c.N_epoch[s, a]))
    if kind == UCRL2 or kind == PSRL:  # noqa: SIM109 (numba)
        return bool(c.N[s, a] - c.N_epoch[s, a] >= max(1.0, c.N_epoch[s, a]))
    return False


@njit(cache=CACHE)
def policy_sets(c: Any, rule: Any) -> bool:
    """Refresh the policy in force (``c.sets``) from ``c.Q``; returns whether it changed."""
    H = c.sets.shape[0]
    if rule.horizon > 0 and is_model_based(rule.kind):
        changed = False
        for h in range(H):
            changed |= greedy_sets(c.Q[h], c.sets[h])
        return changed
    changed = greedy_sets(c.Q[0], c.sets[0])
    for h in range(1, H):
        c.sets[h, :] = c.sets[0]
    return changed


@njit(cache=CACHE)
def run_seed(
    model: Any,
    rule: Any,
    c: Any,
    steps: int,
    st: Any,
    rewards: Any,
    states: Any,
    ev_step: Any,
    ev_sets: Any,
    ep_value: Any,
) -> int:
    """One seed's run: ``steps`` steps of acting, counting and planning; returns the events recorded.

    Continuing (``rule.horizon == 0``): an episode that ends in a terminal state restarts from the
    initial distribution, and the agent sees the restart as the transition. Each change of the
    policy in force is recorded (``ev_step``, ``ev_sets``), and each step's state (``states``).
    Episodic: every ``horizon`` steps (or on a terminal state) the env restarts; the agent plans at
    each episode's start, the exact value of its policy for that episode goes to ``ep_value``, and
    a change of its first step's policy is recorded as an event.
    """
    _, A = c.N.shape
    H = rule.horizon
    episodic = H > 0
    cap = ev_step.shape[0]
    n_ev = 0
    s = start_state(model, st)
    t_epoch, last_epoch, h, k = 0, 0, 0, 0
    if is_model_based(rule.kind):
        plan(c, rule, 1, steps, st)
    policy_sets(c, rule)
    ev_step[0] = 0  # continuing: the policy in force; episodic: that of each episode's first step
    ev_sets[0] = c.sets[0]
    n_ev = 1
    if episodic and ep_value.shape[0] > 0:
        ep_value[0] = episode_value(model, c.sets, rule.epsilon, A)
    for t in range(steps):
        a = act(c.Q[h if episodic and is_model_based(rule.kind) else 0, s], rule.epsilon, st)
        s2, r = sample_step(model, s, a, A, st)
        rewards[t] = r
        if not episodic:
            states[t] = s
        ended = model.terminal[s2]
        h += 1
        if episodic and (ended or h == H):
            nxt = start_state(model, st)
        elif ended:
            nxt = start_state(model, st)
            s2 = nxt  # the agent sees the restart as the transition
        else:
            nxt = s2
        record(c.N, c.Nsas, c.Rsum, c.R2sum, s, a, r, s2)
        changed = False
        if rule.kind == Q_LEARNING or rule.kind == OPTIMISTIC_Q:
            q_update(c.Q[0], c.N, s, a, r, s2, episodic and ended, rule)
            changed = not episodic and policy_sets(c, rule)
        elif not episodic and replans(c, rule, t + 1, s, a, t_epoch, last_epoch):
            if rule.kind == UCRL2 or rule.kind == PSRL:
                last_epoch = t + 1 - t_epoch
                t_epoch = t + 1
                c.N_epoch[:] = c.N
            plan(c, rule, t + 1, steps, st)
            changed = policy_sets(c, rule)
        if episodic and (ended or h == H):
            h = 0
            k += 1
            if is_model_based(rule.kind):
                c.N_epoch[:] = c.N
                plan(c, rule, t + 1, steps, st)
            changed = policy_sets(c, rule)
            if k < ep_value.shape[0]:
                ep_value[k] = episode_value(model, c.sets, rule.epsilon, A)
        if changed:
            if n_ev < cap:
                ev_step[n_ev] = t + 1
                ev_sets[n_ev] = c.sets[0]
            n_ev += 1
        s = nxt
    return n_ev


@njit(cache=CACHE, parallel=True, nogil=True)
def run_many(
    model: Any,
    rule: Any,
    arrays: Any,
    steps: int,
    states0: Any,
    rewards: Any,
    states: Any,
    ev_step: Any,
    ev_sets: Any,
    ep_value: Any,
    n_events: Any,
) -> None:
    """:func:`run_seed` for every seed, in parallel; seed ``i`` uses and writes row ``i`` of each array.

    ``arrays`` holds the fields of :class:`Counts` stacked over seeds, in their order.
    """
    N, Nsas, Rsum, R2sum, N_epoch, Q, V, P_hat, r_hat, eps, r_width, pinned, sets, terminal = arrays
    for i in prange(states0.shape[0]):
        c = Counts(
            N[i], Nsas[i], Rsum[i], R2sum[i], N_epoch[i], Q[i], V[i], P_hat[i], r_hat[i], eps[i],
            r_width[i], pinned[i], sets[i], terminal,
        )  # fmt: skip
        n_events[i] = run_seed(
            model, rule, c, steps, states0[i], rewards[i], states[i], ev_step[i], ev_sets[i], ep_value[i]
        )
