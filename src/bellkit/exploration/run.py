"""``run`` and ``optimal_total_reward``: exploration agents on a known model, with exact regret.

The agents only sample the model (through the drivers); the model itself is used outside them,
to score what they did:

* **continuing** (no horizon): the regret of step ``t`` is ``g*(s_t) - g^pi_t(s_t)``, the optimal
  gain minus the gain of the policy in force at ``t``, from the state the agent is in; an episode
  that ends in a terminal state restarts from the initial distribution (the chain the agent lives
  in). Gains are exact: each policy's chain is split into its closed classes.
* **episodic** (``horizon = H``): the regret of episode ``k`` is ``V*_H - V^pi_k_H``, both exact
  (backward induction from the initial distribution), counted at the episode's last step.

The realized regret is ``t g* - sum of rewards`` (continuing) or ``t V*_H / H - sum of rewards``
(episodic): the sampled counterpart.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._interrupt import interruptible
from bellkit._memory import require_memory
from bellkit._types import FloatArray, IntArray, Seed
from bellkit.exploration import kernels as k
from bellkit.exploration.agents import Agent, parse_agent
from bellkit.exploration.scoring import (
    gain_vector,
    optimal_gain,
    optimal_total_reward,
    policy_chain,
    policy_gains,
    restart_model,
)
from bellkit.mdp.model import FiniteMDP
from bellkit.seeding import seed_count, seed_list
from bellkit.specs import check_count, check_number
from bellkit.stats import cut_to_support, mean_interval
from bellkit.tabular.step import seed_state

__all__ = [
    "ExplorationResult",
    "optimal_gain",
    "optimal_total_reward",
    "policy_gains",
    "restart_model",
    "run",
    "run_python",
]

#: Memory the recorded policies may take (bytes): more seeds run in chunks.
_EVENT_BUDGET = 2**28


@dataclass(frozen=True, eq=False)
class ExplorationResult:
    """What an exploration agent earned and lost, per seed.

    Attributes:
        agent: The agent's spec as it ran (``mbie-eb:0.5``).
        steps: Steps per seed.
        horizon: Episode length (``None``: continuing).
        rewards: Reward of every step ``(seeds, steps)``.
        total_reward: ``(seeds,)``.
        regret: Cumulative exact regret after each step ``(seeds, steps)`` (see the module).
        realized_regret: Cumulative ``t g* - sum r`` (or ``t V*/H - sum r``) ``(seeds, steps)``.
        checkpoints: Steps at which ``policies`` were taken.
        policies: A greedy action of the policy in force per state at each checkpoint
            ``(seeds, checkpoints, S)`` (the first of tied actions; step 0 of an episode).
        ceiling: ``optimal_total_reward(mdp, steps)``, the expected total of an optimal policy.
        optimum: The optimal gain (continuing) or episode value (episodic).
        seeds: The integer seed of each run.
        seconds: Wall time of the runs.
    """

    agent: str
    steps: int
    horizon: int | None
    rewards: FloatArray
    total_reward: FloatArray
    regret: FloatArray
    realized_regret: FloatArray
    checkpoints: IntArray
    policies: IntArray
    ceiling: float
    optimum: float
    seeds: tuple[int, ...]
    seconds: float

    def __repr__(self) -> str:
        from bellkit._display import short_repr

        return short_repr(self, ("agent", "steps", "horizon", "seeds", "regret", "ceiling", "seconds"))

    def _repr_html_(self) -> str:
        """The notebook view: :meth:`summary` as a card (means with their 95% half-widths)."""
        from html import escape

        from bellkit._display import card, mean_pm, num

        facts = [
            ("agent", escape(self.agent)),
            ("seeds x steps", f"{num(len(self.seeds))} x {num(self.steps)}"),
            ("horizon", "continuing" if self.horizon is None else num(self.horizon)),
            ("total reward", mean_pm(self.total_reward)),
            ("expected total of an optimal policy", num(self.ceiling)),
            ("regret at the end (exact)", mean_pm(self.regret[:, -1], support=(0.0, np.inf))),
            ("realized regret at the end", mean_pm(self.realized_regret[:, -1])),
            ("seconds", num(self.seconds)),
        ]
        return card("ExplorationResult", facts)

    def summary(self) -> dict[str, Any]:
        """Total reward (mean, 95% interval), its fraction of the ceiling and the final regret."""
        mean, half = (float(x) for x in mean_interval(self.total_reward))
        reg, reg_half = (float(x) for x in mean_interval(self.regret[:, -1]))
        # no policy's gain exceeds the optimal one: the regret's interval stops at 0
        reg_low, reg_high = (float(x) for x in cut_to_support(reg, reg_half, (0.0, np.inf)))
        return {
            "agent": self.agent,
            "seeds": len(self.seeds),
            "steps": self.steps,
            "total reward": mean,
            "total reward +-": half,
            "fraction of ceiling": mean / self.ceiling if self.ceiling > 0 else float("nan"),
            "ceiling": self.ceiling,
            "regret": reg,
            "regret +-": reg_half,
            "regret interval": [reg_low, reg_high],
            "realized regret": float(self.realized_regret[:, -1].mean()),
        }


def _true_model(mdp: FiniteMDP) -> k.TrueModel:
    mdp = mdp.to_dense() if mdp.uniform is not None else mdp
    T = mdp.csr()
    rows = np.repeat(np.arange(T.shape[0]), np.diff(T.indptr))
    total = np.cumsum(T.data)
    row_start = np.concatenate([[0.0], total])[T.indptr[:-1]]
    return k.TrueModel(
        T.indptr.astype(np.int64),
        T.indices.astype(np.int64),
        total - row_start[rows],
        np.asarray(T.data, dtype=np.float64),
        mdp.entry_rewards(),
        np.ascontiguousarray(mdp.R, dtype=np.float64),
        np.ascontiguousarray(mdp.terminal, dtype=np.bool_),
        np.cumsum(mdp.initial),
        np.ascontiguousarray(mdp.initial, dtype=np.float64),
    )


def _check(
    mdp: FiniteMDP, agent: Agent, steps: int, horizon: int | None, r_max: float | None
) -> tuple[int, float]:
    if not isinstance(mdp, FiniteMDP):
        raise ValueError(f"exploration runs on a FiniteMDP, got {type(mdp).__name__}")
    if mdp.n_actions > 62:
        raise ValueError(f"exploration agents handle at most 62 actions, the model has {mdp.n_actions}")
    if mdp.allowed is not None:
        raise ValueError("exploration agents need every action allowed; this model has an action mask")
    H = 0 if horizon is None else check_count("horizon", horizon)
    if steps < H:
        raise ValueError(f"horizon must be at most steps ({steps:,}): no episode would end; got {H:,}")
    if agent.episodic_only and H == 0:
        raise ValueError(f"{agent.name} is episodic: give horizon=H (Osband's RiverSwim: 20)")
    if H == 0 and mdp.gamma >= 1 and agent.kind not in (k.UCRL2, k.PSRL):
        raise ValueError(f"{agent.name} plans with a discount: a continuing run needs the model's gamma < 1")
    if r_max is None:
        bound = float(np.abs(mdp.entry_rewards()).max())
        if bound == 0:
            raise ValueError("every reward of this model is 0: there is nothing to explore for")
    else:
        bound = check_number("r_max", r_max, low=0.0, low_open=True, finite=True)
    return H, bound


def _setup(
    mdp: FiniteMDP,
    agent: str | Agent,
    steps: int,
    horizon: int | None,
    r_max: float | None,
    tol: float,
    max_iter: int,
) -> tuple[Agent, k.Rule, int, int]:
    spec = parse_agent(agent)
    steps = check_count("steps", steps)
    H, bound = _check(mdp, spec, steps, horizon, r_max)
    tol = check_number("tol", tol, low=0.0, low_open=True, finite=True)
    max_iter = check_count("max_iter", max_iter)
    return spec, spec.rule(bound, mdp.gamma, H, tol, max_iter), steps, H


def run(
    mdp: FiniteMDP,
    agent: str | Agent,
    steps: int,
    seeds: int | Sequence[int] = 1,
    seed: Seed = None,
    *,
    horizon: int | None = None,
    r_max: float | None = None,
    checkpoints: int = 10,
    tol: float = 1e-4,
    max_iter: int = 10_000,
    driver: str = "compiled",
) -> ExplorationResult:
    """Run an exploration agent on ``mdp`` for ``steps`` steps per seed; score it exactly.

    Args:
        mdp: The true model. The agent only samples it; it is used to score the agent.
        agent: A spec (``"mbie"``, ``"mbie-eb:0.5"``, ``"rmax:16"``, ``"ucbvi:bernstein"``, ``"psrl"``,
            ``"ucrl2:0.05"``, ``"ce:0.1"``, ``"q-learning:0.1"``, ``"optimistic-q"``) or an :class:`Agent`.
        steps: Steps per seed.
        seeds: How many runs (their seeds spawned from ``seed``), or the seeds themselves
            (:func:`bellkit.seeding.seed_list`).
        seed: Root seed for ``seeds = n``.
        horizon: Episode length for an episodic run (Osband's RiverSwim: 20; ``deep-sea:N``: N);
            ``None``: continuing.
        r_max: The reward bound the optimistic agents are told (default: the largest reward in
            magnitude, so that every reward lies in ``[-r_max, r_max]``).
        checkpoints: How many times ``policies`` are recorded (evenly spaced).
        tol: Value iteration's tolerance, relative to the value scale ``r_max / (1 - gamma)``
            (``r_max`` undiscounted).
        max_iter: Value iteration's sweep cap per plan.
        driver: ``"compiled"`` (all seeds, numba, in parallel) or ``"python"`` (the readable loop,
            one seed after another; the same numbers).

    Returns:
        An :class:`ExplorationResult`.

    Raises:
        ValueError: For an unknown agent spec, a count that is not a positive integer, UCBVI without
            a horizon, a discounted agent on an undiscounted continuing model, or another driver.
    """
    spec, rule, steps, H = _setup(mdp, agent, steps, horizon, r_max, tol, max_iter)
    if driver not in ("compiled", "python"):
        raise ValueError(f"driver must be 'compiled' or 'python', got {driver!r}")
    n_seeds = seed_count(seeds)
    n_check = check_count("checkpoints", checkpoints)
    S, A = mdp.n_states, mdp.n_actions
    require_memory(  # before anything is spawned or built: ten million seeds are refused at once
        n_seeds * steps * 40 + min(n_seeds, 64) * (S * A * S * 16 + (H + 1) * S * (A + 1) * 8),
        f"{n_seeds} seeds x {steps:,} steps of {spec.spec} on {S} states",
    )
    run_seeds = seed_list(seeds, seed, bits=63)
    model = _true_model(mdp)
    start = time.perf_counter()
    n_ep = steps // H + 1 if H else 0
    terminal = mdp.terminal if H else np.zeros(S, dtype=bool)
    rewards = np.zeros((len(run_seeds), steps))
    states = np.zeros((len(run_seeds), steps if not H else 0), dtype=np.int64)
    ep_value = np.zeros((len(run_seeds), n_ep))
    events: list[tuple[IntArray, IntArray]] = []
    cap = max(64, min(steps + 1, _EVENT_BUDGET // (8 * S * min(64, len(run_seeds)))))
    for lo in range(0, len(run_seeds), 64):
        chunk = run_seeds[lo : lo + 64]
        n = len(chunk)
        ev_step = np.zeros((n, cap), dtype=np.int64)
        ev_sets = np.zeros((n, cap, S), dtype=np.int64)
        n_events = np.zeros(n, dtype=np.int64)
        st = np.stack([seed_state(s) for s in chunk])
        if driver == "compiled":
            arrays = _stacked(S, A, H, rule, terminal, n)
            interruptible(
                "explore", k.run_many, model, rule, arrays, steps, st, rewards[lo : lo + n],
                states[lo : lo + n], ev_step, ev_sets, ep_value[lo : lo + n], n_events,
            )  # fmt: skip
        else:
            for i in range(n):
                c = k.new_counts(S, A, H, rule, terminal)
                n_events[i] = run_python(
                    model,
                    rule,
                    c,
                    steps,
                    st[i],
                    rewards[lo + i],
                    states[lo + i],
                    ev_step[i],
                    ev_sets[i],
                    ep_value[lo + i],
                )
        if (n_events > cap).any():
            raise ValueError(
                f"the policy changed {int(n_events.max()):,} times, more than the {cap:,} recorded; "
                "run fewer seeds at once"
            )
        events += [(ev_step[i, : n_events[i]].copy(), ev_sets[i, : n_events[i]].copy()) for i in range(n)]
    seconds = time.perf_counter() - start
    return _result(mdp, spec, rule, steps, H, rewards, states, ep_value, events, run_seeds, n_check, seconds)


def _first_actions(ev_t: IntArray, ev_sets: IntArray, checkpoints: IntArray) -> IntArray:
    """The first action of each state's set in the policy in force after each checkpoint's step."""
    at = np.searchsorted(ev_t, checkpoints - 1, side="right") - 1
    low_bit = ev_sets[at] & -ev_sets[at]
    return np.asarray(np.log2(low_bit), dtype=np.int64)


def _stacked(S: int, A: int, H: int, rule: k.Rule, terminal: Any, n: int) -> tuple[Any, ...]:
    one = k.new_counts(S, A, H, rule, terminal)
    fields = [np.repeat(np.asarray(f)[None], n, axis=0).copy() for f in one[:-1]]
    return (*fields, one.terminal)


def run_python(
    model: k.TrueModel,
    rule: k.Rule,
    c: k.Counts,
    steps: int,
    st: Any,
    rewards: FloatArray,
    states: IntArray,
    ev_step: IntArray,
    ev_sets: IntArray,
    ep_value: FloatArray,
) -> int:
    """The readable driver: :func:`bellkit.exploration.kernels.run_seed`, one step at a time in Python.

    It calls the same compiled rules in the same order, so it gives the same numbers.
    """
    _, A = c.N.shape
    H = rule.horizon
    episodic = H > 0
    model_based = rule.kind <= k.UCRL2
    n_ev = 0
    s = k.start_state(model, st)
    t_epoch = last_epoch = h = episode = 0
    if model_based:
        k.plan(c, rule, 1, steps, st)  # the first plan, from no data
    k.policy_sets(c, rule)
    if not episodic:
        ev_step[0], ev_sets[0], n_ev = 0, c.sets[0], 1
    else:
        ev_step[0], ev_sets[0], n_ev = 0, c.sets[0], 1  # the policy of each episode's first step
        if ep_value.shape[0] > 0:
            ep_value[0] = k.episode_value(model, c.sets, rule.epsilon, A)
    for t in range(steps):
        a = k.act(c.Q[h if episodic and model_based else 0, s], rule.epsilon, st)  # act
        s2, r = k.sample_step(model, s, a, A, st)  # the environment answers
        rewards[t] = r
        if not episodic:
            states[t] = s
        ended = bool(model.terminal[s2])
        h += 1
        restart = ended or (episodic and h == H)
        nxt = k.start_state(model, st) if restart else s2
        if ended and not episodic:
            s2 = nxt  # continuing: the agent sees the restart as the transition
        k.record(c.N, c.Nsas, c.Rsum, c.R2sum, s, a, r, s2)  # count it
        changed = False
        if not model_based:  # learn from it
            k.q_update(c.Q[0], c.N, s, a, r, s2, episodic and ended, rule)
            changed = not episodic and k.policy_sets(c, rule)
        elif not episodic and k.replans(c, rule, t + 1, s, a, t_epoch, last_epoch):  # or plan again
            if rule.kind in (k.UCRL2, k.PSRL):  # a new epoch
                last_epoch, t_epoch = t + 1 - t_epoch, t + 1
                c.N_epoch[:] = c.N
            k.plan(c, rule, t + 1, steps, st)
            changed = k.policy_sets(c, rule)
        if episodic and restart:  # a new episode: plan for it, score its policy
            h = 0
            episode += 1
            if model_based:
                c.N_epoch[:] = c.N
                k.plan(c, rule, t + 1, steps, st)
            changed = k.policy_sets(c, rule)
            if episode < ep_value.shape[0]:
                ep_value[episode] = k.episode_value(model, c.sets, rule.epsilon, A)
        if changed:
            if n_ev < ev_step.shape[0]:
                ev_step[n_ev], ev_sets[n_ev] = t + 1, c.sets[0]
            n_ev += 1
        s = nxt
    return n_ev


def _result(
    mdp: FiniteMDP,
    spec: Agent,
    rule: k.Rule,
    steps: int,
    H: int,
    rewards: FloatArray,
    states: IntArray,
    ep_value: FloatArray,
    events: list[tuple[IntArray, IntArray]],
    run_seeds: list[int],
    n_check: int,
    seconds: float,
) -> ExplorationResult:
    n = len(run_seeds)
    S = mdp.n_states
    checkpoints = np.unique(np.linspace(steps / n_check, steps, n_check).round().astype(np.int64))
    policies = np.zeros((n, checkpoints.size, S), dtype=np.int64)
    t_axis = np.arange(1, steps + 1)
    if H:
        from bellkit.planning import backward_induction

        optimum = float(mdp.initial @ backward_induction(mdp.replace(gamma=1.0), H).V)
        per_step = np.zeros((n, steps))
        ends = np.arange(H, steps + 1, H) - 1
        per_step[:, ends] = optimum - ep_value[:, : ends.size]
        regret = np.cumsum(per_step, axis=1)
        realized = t_axis * (optimum / H) - np.cumsum(rewards, axis=1)
        for i, (ev_t, ev_sets) in enumerate(events):
            policies[i] = _first_actions(ev_t, ev_sets, checkpoints)
        ceiling = optimal_total_reward(mdp, steps, H)
    else:
        g_star = optimal_gain(mdp)
        optimum = float(mdp.initial @ g_star)
        model = restart_model(mdp)
        T = sp.csr_array(model.csr())
        R = np.asarray(model.R)
        cache: dict[bytes, FloatArray] = {}
        regret = np.zeros((n, steps))
        for i, (ev_t, ev_sets) in enumerate(events):
            gains = np.empty((len(ev_t), S))
            for e in range(len(ev_t)):
                key = ev_sets[e].tobytes()
                if key not in cache:
                    cache[key] = gain_vector(*policy_chain(T, R, ev_sets[e], rule.epsilon))
                gains[e] = cache[key]
            which = np.searchsorted(ev_t, np.arange(steps), side="right") - 1
            s_t = states[i]
            regret[i] = np.cumsum(g_star[s_t] - gains[which, s_t])
            policies[i] = _first_actions(ev_t, ev_sets, checkpoints)
        realized = t_axis * optimum - np.cumsum(rewards, axis=1)
        ceiling = optimal_total_reward(mdp, steps)
    return ExplorationResult(
        spec.spec,
        steps,
        H or None,
        rewards,
        rewards.sum(axis=1),
        regret,
        np.asarray(realized, dtype=np.float64),
        checkpoints,
        policies,
        ceiling,
        optimum,
        tuple(run_seeds),
        seconds,
    )
