"""Off-policy evaluation for finite MDPs, with the exact truth beside it.

Episodes logged by a behaviour policy ``mu`` estimate the discounted value of an evaluation policy
``pi`` from the start, ``v(pi) = E[sum_t gamma^t r_t]``. With ``rho_t = pi(a_t|s_t) / mu(a_t|s_t)``
and ``w_{0:t} = prod_{k<=t} rho_k`` (``w_{0:-1} = 1``), over ``n`` episodes ``i``:

==============  ==============================================================================
spec            estimate
==============  ==============================================================================
``is``          ``1/n sum_i w_{0:T-1} G_i``: trajectory importance sampling (Precup et al. 2000)
``wis``         ``sum_i w_{0:T-1} G_i / sum_i w_{0:T-1}``: weighted
``pdis``        ``1/n sum_i sum_t gamma^t w_{0:t} r_t``: per-decision
``pdwis``       ``sum_t gamma^t sum_i (w_{0:t} / sum_j w_{0:t}) r_t``: weighted per-decision
``dr[:Q]``      ``1/n sum_i sum_t gamma^t (w_{0:t} (r_t - Q(s_t, a_t)) + w_{0:t-1} V(s_t))``
                (Jiang and Li 2016), ``Q`` that of ``fqe`` (the default) or ``model-based``
``wdr[:Q]``     ``dr`` with the weights of ``pdwis`` (Thomas and Brunskill 2016)
``magic[:Q]``   MAGIC (Thomas and Brunskill 2016): the blend of importance sampling up to step
                ``j`` and the model after it that minimises an estimate of the MSE
``fqe``         ``mean_i V(s_0)``, ``Q`` the exact fixed point of fitted Q evaluation on a
                table: ``Q = r_hat + gamma P_hat pi Q`` over the visited pairs, 0 elsewhere
``model-based`` ``mean_i V(s_0)`` of ``evaluate_policy`` on ``estimate_mdp`` with the Laplace
                correction (``model-based:LAPLACE`` sets the pseudo-count)
==============  ==============================================================================

Episodes of unequal length are padded with an absorbing state of reward 0 and ratio 1, as in
Thomas and Brunskill. With ``horizon=H`` the target is the ``H``-step value (episodes cut at
``H``; the models plan ``H - t`` steps ahead at step ``t``, so DR is exact when the model is);
without it the target is the infinite-horizon value, which the logged episodes must reach (by
terminating) for the importance-sampling estimators to be unbiased.

:func:`sample_episodes` rolls out a policy on a :class:`FiniteMDP` for many episodes at once,
recording the behaviour's probabilities, and :func:`true_value` is the exact answer.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.bandits.ope import Estimate
from bellkit.choice import sample_rows
from bellkit.estimation.transitions import Transitions, episode_runs
from bellkit.mdp.model import FiniteMDP
from bellkit.seeding import make_rng
from bellkit.specs import Form, Param, Registry, check_count, check_number
from bellkit.stats import mean_interval

__all__ = [
    "DEFAULT_ESTIMATORS",
    "ESTIMATORS",
    "Episodes",
    "MDPEstimate",
    "evaluate",
    "policy_matrix",
    "sample_episodes",
    "true_value",
]

_NAMES = ("is", "wis", "pdis", "pdwis", "dr", "wdr", "magic", "fqe", "model-based")
DEFAULT_ESTIMATORS = _NAMES
"""Every estimator, in the table's order."""
ESTIMATORS = Registry(
    "MDP OPE estimator",
    (
        *(Form(name, (), (lambda n=name: (n, None))) for name in ("is", "wis", "pdis", "pdwis", "fqe")),
        *(
            Form(
                name,
                (Param("Q", "str", default="fqe", choices=("fqe", "model-based")),),
                (lambda q, n=name: (n, q)),
                note="Q: whose action values correct the weights",
            )
            for name in ("dr", "wdr", "magic")
        ),
        Form(
            "model-based",
            (Param("LAPLACE", "float", default=1.0, low=0.0),),
            lambda lam: ("model-based", lam),
            note="LAPLACE >= 0, the pseudo-count; 1 is the lecture's correction",
        ),
    ),
)
"""The estimator specs of :func:`evaluate` (each parses to ``(name, argument)``)."""


def policy_matrix(policy: Any, n_states: int, n_actions: int, what: str = "policy") -> FloatArray:
    """``(S, A)`` probabilities from a deterministic ``(S,)`` policy or a stochastic ``(S, A)`` one.

    Raises:
        ValueError: Naming the first bad state, for an action out of range or a row that is not a
            distribution, or for another shape.
    """
    arr = np.asarray(policy)
    if arr.shape == (n_states,) and np.issubdtype(arr.dtype, np.integer):
        bad = np.flatnonzero((arr < 0) | (arr >= n_actions))
        if bad.size:
            raise ValueError(f"{what}[{int(bad[0])}] = {arr[bad[0]]} is not an action in 0..{n_actions - 1}")
        return np.asarray(np.eye(n_actions)[arr])
    if arr.shape == (n_states, n_actions):
        p = np.asarray(arr, dtype=np.float64)
        ok = np.isfinite(p).all(axis=1) & (p.min(axis=1) >= 0) & (np.abs(p.sum(axis=1) - 1) <= 1e-8)
        if not ok.all():
            raise ValueError(f"{what} row {int(np.argmin(ok))} is not a probability distribution")
        return p
    raise ValueError(
        f"{what} must be ({n_states},) actions or ({n_states}, {n_actions}) probabilities, "
        f"got shape {arr.shape}"
    )


def sample_episodes(
    mdp: FiniteMDP, policy: Any, n_episodes: int, horizon: int, seed: Seed = None
) -> Transitions:
    """Roll out ``policy`` for ``n_episodes`` episodes of at most ``horizon`` steps, all at once.

    Episodes start from ``mdp.initial`` and end on entering a terminal state (``terminated``) or
    after ``horizon`` steps (``truncated``). Each transition records the behaviour's probability
    of the action taken (``propensity``) and the model's expected reward ``R(s, a)`` (a
    :class:`FiniteMDP` keeps no reward per next state: on FrozenLake's model a step beside the
    goal earns 1/3 whether or not it arrives, so a value fitted to such episodes may exceed 1).

    Returns:
        :class:`Transitions` with episode ids ``0..n_episodes-1``, episode by episode.
    """
    S, A = mdp.n_states, mdp.n_actions
    pi = policy_matrix(policy, S, A)
    n = check_count("n_episodes", n_episodes)
    H = check_count("horizon", horizon)
    from bellkit._memory import require_memory

    # at most n H transitions: 8 columns of 8 bytes, and the sort's copies
    require_memory(n * H * 8 * 8 * 3, f"sampling {n} episodes of up to {H} steps")
    rng = make_rng(seed)
    T = mdp.csr()
    cum = np.cumsum(T.data)
    entry_r = mdp.entry_rewards() if mdp.transition_rewards is not None else None
    R = mdp.R.reshape(-1)
    terminal = mdp.terminal
    s = sample_rows(np.broadcast_to(mdp.initial, (n, S)), rng)
    cols: dict[str, list[IntArray | FloatArray]] = {
        k: [] for k in ("s", "a", "r", "s2", "ep", "p", "term", "t")
    }
    alive = ~terminal[s]
    for t in range(H):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        st = s[idx]
        a = sample_rows(pi[st], rng)
        row = st * A + a
        lo, hi = T.indptr[row], T.indptr[row + 1]
        base = np.where(lo > 0, cum[np.maximum(lo - 1, 0)], 0.0)
        mass = np.where(hi > lo, cum[np.maximum(hi - 1, 0)] - base, 0.0)
        u = rng.random(idx.size)
        explicit = u < mass
        k = np.clip(np.searchsorted(cum, base + u, side="right"), lo, np.maximum(hi - 1, lo))
        k = np.minimum(k, max(T.data.size - 1, 0))
        s2 = np.where(explicit, T.indices[k], rng.integers(0, S, idx.size))
        r = entry_r[k] if entry_r is not None else R[row]
        term = terminal[s2]
        for key, v in (
            ("s", st),
            ("a", a),
            ("r", r),
            ("s2", s2),
            ("ep", idx),
            ("p", pi[st, a]),
            ("term", term),
        ):
            cols[key].append(v)
        cols["t"].append(np.full(idx.size, t))
        s[idx] = s2
        alive[idx] = ~term
    if not cols["s"]:
        return Transitions.empty()
    c: dict[str, Any] = {k: np.concatenate(v) for k, v in cols.items()}
    order = np.lexsort((c["t"], c["ep"]))
    truncated = (c["t"] == H - 1) & ~c["term"]
    return Transitions(
        c["s"][order],
        c["a"][order],
        c["r"][order],
        c["s2"][order],
        c["term"][order],
        truncated[order],
        c["ep"][order],
        c["p"][order],
    )


def true_value(mdp: FiniteMDP, policy: Any, horizon: int | None = None) -> float:
    """The exact value of ``policy`` from ``mdp.initial``: ``evaluate_policy``, or ``H`` backups.

    With ``horizon=H`` it is ``sum_{t<H} gamma^t E[r_t]``, by ``H`` exact Bellman backups from 0.
    """
    pi = policy_matrix(policy, mdp.n_states, mdp.n_actions)
    if horizon is None:
        from bellkit.planning.evaluation import evaluate_policy

        return float(mdp.initial @ evaluate_policy(mdp, pi))
    Qs = _q_of_model(mdp, pi, horizon, keep=1)
    return float(mdp.initial @ (pi * Qs[0]).sum(axis=1))


def _finite_horizon(
    backup: Any, terminal: Any, pi: FloatArray, H: int, keep: int | None = None
) -> FloatArray:
    """``Q_t`` for ``t = 0..keep-1`` (``H - t`` steps to go), terminal states worth 0: ``(keep, S, A)``.

    ``H`` backups from ``Q = 0``; only the first ``keep`` (default ``H``) are stored.
    """
    from bellkit._memory import require_memory

    S, A = pi.shape
    keep = H if keep is None else min(keep, H)
    require_memory(keep * S * A * 8, f"action values for {keep} steps of {S} states x {A} actions")
    Qs = np.zeros((keep, S, A))
    V = np.zeros(S)
    for t in range(H - 1, -1, -1):
        Q = backup(V)
        Q[terminal] = 0.0
        if t < keep:
            Qs[t] = Q
        V = (pi * Q).sum(axis=1)
    return Qs


@dataclass(frozen=True)
class Episodes:
    """Logged episodes as padded ``(n, H)`` arrays (steps past an episode's end: mask False)."""

    s: IntArray
    a: IntArray
    r: FloatArray
    mask: Any
    rho: FloatArray
    """``pi(a_t|s_t) / mu(a_t|s_t)``, 1 on padding."""

    @classmethod
    def from_transitions(
        cls, data: Transitions, pi: FloatArray, mu: FloatArray | None, horizon: int | None
    ) -> Episodes:
        """Group by episode id (rows of an episode in order), cut at ``horizon``.

        Raises:
            ValueError: Without episode ids, without the behaviour's probabilities, or for an
                action the behaviour never takes.
        """
        if data.episode is None:
            raise ValueError("off-policy evaluation of an MDP needs episode ids (bk.collect records them)")
        if len(data) == 0:
            raise ValueError("no transitions to evaluate on")
        ep = data.episode
        if np.any(np.diff(ep) < 0) and not _grouped(ep):
            raise ValueError("the rows of each episode must be contiguous")
        starts, lengths = episode_runs(ep)
        n = starts.size
        # padded to the longest episode kept (never to a horizon longer than every episode)
        H = int(lengths.max()) if horizon is None else min(horizon, int(lengths.max()))
        pos = np.arange(ep.size) - np.repeat(starts, lengths)
        epi = np.repeat(np.arange(n), lengths)
        keep = pos < H
        if mu is not None:
            mu_taken = mu[data.s, data.a]
        elif data.propensity is not None:
            mu_taken = data.propensity
        else:
            raise ValueError("give behavior (S, A) probabilities, or transitions with a propensity column")
        bad = np.flatnonzero(mu_taken <= 0)
        if bad.size:
            row = int(bad[0])
            raise ValueError(
                f"row {row}: the behaviour takes a = {data.a[row]} in s = {data.s[row]} with probability 0"
            )
        shape = (n, H)
        s = np.zeros(shape, dtype=np.int64)
        a = np.zeros(shape, dtype=np.int64)
        r = np.zeros(shape)
        mask = np.zeros(shape, dtype=bool)
        rho = np.ones(shape)
        i, t = epi[keep], pos[keep]
        s[i, t], a[i, t], r[i, t], mask[i, t] = data.s[keep], data.a[keep], data.r[keep], True
        rho[i, t] = pi[data.s[keep], data.a[keep]] / mu_taken[keep]
        return cls(s, a, r, mask, rho)

    @property
    def horizon(self) -> int:
        """Padded length ``H``."""
        return int(self.s.shape[1])

    def take(self, rows: IntArray) -> Episodes:
        """The episodes ``rows`` (repeats allowed), in that order."""
        return Episodes(self.s[rows], self.a[rows], self.r[rows], self.mask[rows], self.rho[rows])


def _grouped(ep: IntArray) -> bool:
    """Whether equal ids are contiguous (ids need not be sorted)."""
    starts = np.r_[True, ep[1:] != ep[:-1]]
    return bool(np.unique(ep[starts]).size == int(starts.sum()))


def _fqe(
    data: Transitions, pi: FloatArray, S: int, A: int, gamma: float, H: int | None, keep: int | None = None
) -> FloatArray:
    """Tabular FQE's fixed point: ``Q = r_hat + gamma P_hat pi Q`` on the visited pairs, else 0.

    ``P_hat`` counts only the transitions that did not terminate (a terminal next state is worth
    0). Returns ``(S, A)``, or ``(H, S, A)`` with a horizon.
    """
    rows = data.s * A + data.a
    visits = np.bincount(rows, minlength=S * A).astype(np.float64)
    r_hat = np.divide(
        np.bincount(rows, weights=data.r, minlength=S * A), visits, out=np.zeros(S * A), where=visits > 0
    )
    go = ~data.terminated
    inv = np.divide(1.0, visits, out=np.zeros(S * A), where=visits > 0)
    P = sp.csr_array((inv[rows[go]], (rows[go], data.s_next[go])), shape=(S * A, S))
    Pi = sp.csr_array((pi.reshape(-1), (np.repeat(np.arange(S), A), np.arange(S * A))), shape=(S, S * A))
    if H is None:
        from scipy.sparse.linalg import spsolve

        M = sp.csr_array(P @ Pi)
        if gamma == 1.0:
            _refuse_endless(M, A)
        return np.asarray(spsolve(sp.identity(S * A, format="csc") - gamma * sp.csc_array(M), r_hat)).reshape(
            S, A
        )
    no_terminal = np.zeros(S, dtype=bool)
    return _finite_horizon(lambda V: (r_hat + gamma * (P @ V)).reshape(S, A), no_terminal, pi, H, keep)


def _refuse_endless(M: Any, A: int) -> None:
    """At ``gamma = 1``, refuse a chain in which some pair never reaches an end (a singular system).

    A pair ends where its row of ``P_hat pi`` sums below 1 (some of its transitions terminated, or
    it leads to a pair never seen, worth 0); every pair must reach one.

    Raises:
        ValueError: Naming a state whose episodes, in the data, never end.
    """
    from scipy.sparse.csgraph import breadth_first_order

    n = M.shape[0]
    leaks = np.flatnonzero(M.sum(axis=1) < 1.0 - 1e-12)
    reversed_graph = sp.csr_array(M.T)
    reach = np.zeros(n, dtype=bool)
    reach[leaks] = True
    if leaks.size:
        # a virtual node joined to every leaking pair, searched back along the edges
        hub = sp.csr_array((np.ones(leaks.size), (np.full(leaks.size, n), leaks)), shape=(n + 1, n + 1))
        graph = sp.block_array([[reversed_graph, None], [None, sp.csr_array((1, 1))]], format="csr") + hub
        order = breadth_first_order(graph, n, directed=True, return_predecessors=False)
        reach[order[order < n]] = True
    stuck = np.flatnonzero(~reach & (np.asarray(M.sum(axis=1)).ravel() > 0))
    if stuck.size:
        raise ValueError(
            f"at gamma = 1 the data's chain from state {int(stuck[0]) // A} never ends (no episode there "
            "terminates), so FQE's value is not finite; give a horizon or gamma < 1"
        )


def _model_q(
    data: Transitions,
    pi: FloatArray,
    S: int,
    A: int,
    gamma: float,
    H: int | None,
    laplace: float = 1.0,
    keep: int | None = None,
) -> FloatArray:
    """``Q`` of ``pi`` on ``estimate_mdp``'s model (pseudo-count ``laplace``): ``(S, A)`` or ``(H, S, A)``."""
    from bellkit.estimation.estimate import estimate_mdp

    return _q_of_model(estimate_mdp(data, S, A, gamma, laplace=laplace).mdp, pi, H, keep)


def _q_of_model(model: FiniteMDP, pi: FloatArray, H: int | None, keep: int | None = None) -> FloatArray:
    """Exact ``Q^pi`` of a model: ``(S, A)``, or ``(H, S, A)`` for ``H`` steps to go."""
    gamma = model.gamma
    if H is None:
        from bellkit.planning.evaluation import evaluate_policy

        V = evaluate_policy(model, pi)
        Q = model.R + gamma * model.expected_next(V)
        Q[model.terminal] = 0.0
        return np.asarray(Q)
    return _finite_horizon(lambda V: model.R + gamma * model.expected_next(V), model.terminal, pi, H, keep)


def _at_steps(Q: FloatArray, s: IntArray, a: IntArray | None, pi: FloatArray) -> FloatArray:
    """``Q_t(s_t, a_t)`` (or ``V_t(s_t)`` when ``a`` is None) for every padded step ``(n, H)``."""
    V = (pi[None] * Q).sum(axis=-1) if Q.ndim == 3 else (pi * Q).sum(axis=-1)
    if Q.ndim == 2:
        return Q[s, a] if a is not None else V[s]
    t = np.broadcast_to(np.arange(s.shape[1]), s.shape)
    return Q[t, s, a] if a is not None else V[t, s]


MDPEstimate = Estimate
"""An MDP estimate is a bandit one: value, interval, method (``parameter`` is None)."""


def evaluate(
    transitions: Transitions,
    policy: Any,
    behavior: Any = None,
    gamma: float = 0.9,
    estimators: Sequence[str] = _NAMES,
    *,
    n_states: int | None = None,
    n_actions: int | None = None,
    horizon: int | None = None,
    model: FiniteMDP | None = None,
    interval: Literal["clt", "bootstrap"] = "clt",
    n_bootstrap: int = 200,
    seed: Seed = None,
) -> dict[str, Estimate]:
    """Estimate ``policy``'s discounted value from episodes logged under ``behavior``.

    Args:
        transitions: Logged transitions with episode ids (``bk.collect``, :func:`sample_episodes`).
        policy: The evaluation policy, ``(S,)`` actions or ``(S, A)`` probabilities.
        behavior: The logging policy, the same forms; ``None`` uses the transitions' ``propensity``.
        gamma: Discount in ``[0, 1]``.
        estimators: Specs among ``is``, ``wis``, ``pdis``, ``pdwis``, ``dr``, ``wdr``, ``fqe``,
            ``model-based``.
        n_states: ``S`` (default: the policy's rows).
        n_actions: ``A`` (default: the policy's columns, else the behaviour's, else the largest
            logged action + 1).
        horizon: Estimate the ``H``-step value (episodes cut at ``H``); ``None``: infinite horizon.
        model: A model whose ``Q^pi`` every model-based estimator (``dr``, ``wdr``, ``fqe``,
            ``model-based``) uses instead of the estimate from the data (the true model, to check
            an estimator, or one fitted on other episodes); its discount is replaced by ``gamma``.
        interval: ``"clt"``: the normal interval of the per-episode terms (the delta method for
            the weighted ones); for ``fqe`` and ``model-based``, which have no such terms, and for
            ``dr``, ``wdr`` and ``magic`` unless ``model`` is given (their terms hold the model
            fixed, but it was fitted on the same episodes), a percentile bootstrap over episodes
            in which each resample refits the model; ``"bootstrap"``: that bootstrap for every
            estimator. A bootstrap whose resamples all agree gives a NaN interval, with a warning.
        n_bootstrap: Resamples of the bootstrap; 0 skips it (``fqe`` and ``model-based`` then
            have NaN bounds: the point estimates alone, as a benchmark wants them).
        seed: Seed of the bootstrap's resamples.

    Returns:
        ``{spec: MDPEstimate}`` in the order given.

    Raises:
        ValueError: For an unknown spec, a policy that does not fit, data without episode ids,
            or an action the behaviour never takes.
    """
    gamma = check_number("gamma", gamma, low=0.0, high=1.0)
    if horizon is not None:
        horizon = check_count("horizon", horizon)
    specs = [estimators] if isinstance(estimators, str) else list(estimators)
    names = {}
    for spec in specs:
        key = spec.strip() if isinstance(spec, str) else spec
        if key in names:
            raise ValueError(f"estimator {key!r} is listed twice")
        names[key] = ESTIMATORS.parse(spec)
    if not names:
        raise ValueError(f"no estimator given; use some of {ESTIMATORS.allowed()}")
    arr = np.asarray(policy)
    S = n_states if n_states is not None else int(arr.shape[0])
    mu_arr = None if behavior is None else np.asarray(behavior)
    if n_actions is not None:
        A = n_actions
    elif arr.ndim == 2:
        A = int(arr.shape[1])
    elif mu_arr is not None and mu_arr.ndim == 2:
        A = int(mu_arr.shape[1])
    else:
        A = int(transitions.a.max()) + 1
    transitions.validate(S, A)
    pi = policy_matrix(policy, S, A)
    mu = None if behavior is None else policy_matrix(behavior, S, A, "behavior")
    ep = Episodes.from_transitions(transitions, pi, mu, horizon)
    data = transitions if horizon is None else _cut(transitions, horizon)
    if model is not None and (model.n_states, model.n_actions) != (S, A):
        raise ValueError(
            f"model has {model.n_states} states and {model.n_actions} actions, the data {S} and {A}"
        )
    if interval not in ("clt", "bootstrap"):
        raise ValueError(f"interval must be 'clt' or 'bootstrap', got {interval!r}")
    n_bootstrap = check_count("n_bootstrap", n_bootstrap, low=0)
    context = _Context(pi, gamma, horizon, S, A, model, n_bootstrap, seed)
    out = _point_estimates(ep, data, names, context)
    # FQE and model-based have no per-episode terms: their interval is always the bootstrap's. The
    # per-episode terms of DR, WDR and MAGIC hold the model fixed; fitted on these same episodes,
    # the model's own error is as large as theirs (all of it, where no episode could come from
    # the target policy), so their interval refits it in each resample unless ``model`` is given.
    refit = ("fqe", "model-based") if model is not None else ("fqe", "model-based", "dr", "wdr", "magic")
    boot = [k for k, (name, _) in names.items() if interval == "bootstrap" or name in refit]
    n = ep.s.shape[0]
    if boot and n > 1 and n_bootstrap > 0:
        rng = make_rng(seed)
        assert data.episode is not None
        starts, lengths = episode_runs(data.episode)
        values: dict[str, list[float]] = {k: [] for k in boot}
        for _ in range(n_bootstrap):
            pick = np.asarray(rng.integers(0, n, n), dtype=np.int64)
            lens = lengths[pick]
            first = np.repeat(np.cumsum(lens) - lens, lens)
            rows = np.repeat(starts[pick], lens) + np.arange(int(lens.sum())) - first
            sub = data[rows]
            sub = Transitions(
                sub.s, sub.a, sub.r, sub.s_next, sub.terminated, sub.truncated,
                np.repeat(np.arange(n), lens), sub.propensity,
            )  # fmt: skip
            inner = replace(context, n_bootstrap=0)  # no bootstrap inside the bootstrap
            again = _point_estimates(ep.take(pick), sub, {k: names[k] for k in boot}, inner, support=False)
            for k in boot:
                values[k].append(again[k].value)
        for k in boot:
            if np.isnan(out[k].value):  # refused for want of support: no interval either
                continue
            finite = np.asarray(values[k])[np.isfinite(values[k])]
            if finite.size < n_bootstrap:
                warnings.warn(
                    f"estimator {k!r}: {n_bootstrap - finite.size} of {n_bootstrap} bootstrap resamples "
                    "had no episode the target policy could have produced; the interval is of the "
                    "others",
                    RuntimeWarning,
                    stacklevel=2,
                )
            if finite.size == 0 or (model is None and float(np.ptp(finite)) == 0.0):
                # No resample to go on, or every refit gave the same value (every logged reward
                # equal, say): the bootstrap sees no variation, which is not a certainty the data
                # give. (A given model's values are the model's, and may agree by right.)
                if finite.size:
                    warnings.warn(
                        f"estimator {k!r}: all {finite.size} bootstrap resamples gave {finite[0]:.6g}; "
                        "the data show no variation to build an interval from, so it is NaN",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                out[k] = Estimate(out[k].value, float("nan"), float("nan"), k)
                continue
            low, high = np.quantile(finite, [0.025, 0.975])
            out[k] = Estimate(out[k].value, float(low), float(high), k)
    return out


@dataclass(frozen=True)
class _Context:
    """What every estimate shares: the policy, the discount, the horizon, the sizes, a given model."""

    pi: FloatArray
    gamma: float
    horizon: int | None
    S: int
    A: int
    model: FiniteMDP | None
    n_bootstrap: int = 0
    """MAGIC's bootstrap of WDR (0: its CLT interval instead)."""
    seed: Seed = None


def _point_estimates(
    ep: Episodes, data: Transitions, names: dict[str, tuple[str, Any]], c: _Context, support: bool = True
) -> dict[str, Estimate]:
    """Each estimate, with the CLT interval of its per-episode terms (NaN for FQE and model-based).

    ``support``: refuse (NaN, with a warning) an importance-sampling estimate the data cannot
    support; a bootstrap replicate skips the check (its resample's value is what it is).
    """
    pi, gamma = c.pi, c.gamma
    n, L = ep.s.shape  # L: the padded length, at most the horizon
    disc: FloatArray = np.asarray(gamma ** np.arange(L), dtype=np.float64)
    # The running products in logs: their normalised forms stay exact where the products overflow.
    with np.errstate(divide="ignore", over="ignore"):
        log_w = np.cumsum(np.log(ep.rho), axis=1)
        log_prev = np.hstack([np.zeros((n, 1)), log_w[:, :-1]])
        w: FloatArray = np.exp(log_w)
        w_prev: FloatArray = np.exp(log_prev)
    W, W_prev = _normalise(log_w), _normalise(log_prev)
    r = np.where(ep.mask, ep.r, 0.0)
    models: dict[str, FloatArray] = {}

    def q_of(kind: str, laplace: float = 1.0) -> FloatArray:
        key = f"{kind}:{laplace}"
        if key not in models:
            if c.model is not None:
                models[key] = _q_of_model(c.model.replace(gamma=gamma), pi, c.horizon, L)
            elif kind == "fqe":
                models[key] = _fqe(data, pi, c.S, c.A, gamma, c.horizon, L)
            else:
                models[key] = _model_q(data, pi, c.S, c.A, gamma, c.horizon, laplace, L)
        return models[key]

    out: dict[str, Estimate] = {}
    # Episodes the target policy could have produced whole (a positive full-trajectory weight).
    supported = int(np.count_nonzero(log_w[:, -1] > -np.inf))
    G = (disc * r).sum(axis=1)
    for key, (name, arg) in names.items():
        if support and name in ("is", "wis", "pdis", "pdwis"):
            # Every weighted term the same while some episodes weigh nothing (no episode at all, or
            # only ones whose weighted returns are all equal): the data say nothing the interval
            # could be built from, and a zero-width interval would claim certainty.
            terms = {
                "is": lambda: w[:, -1] * G,
                "wis": lambda: W[:, -1] * G,
                "pdis": lambda: (disc * w * r).sum(axis=1),
                "pdwis": lambda: (disc * W * r).sum(axis=1),
            }[name]()
            if supported < n and float(np.ptp(terms)) == 0.0:
                warnings.warn(
                    f"estimator {key!r}: {supported} of {n} logged episodes could come from the target "
                    "policy, and their weighted returns are all equal; there is no support to "
                    "estimate from, so the estimate is NaN",
                    RuntimeWarning,
                    stacklevel=3,
                )
                out[key] = Estimate(float("nan"), float("nan"), float("nan"), key)
                continue
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            if name in ("is", "wis"):
                # WIS from the normalised weights: the ratio does not change, and it stays finite
                est = _mean(w[:, -1] * G, key) if name == "is" else _ratio(W[:, -1] * G, W[:, -1], key)
            elif name == "pdis":
                est = _mean((disc * w * r).sum(axis=1), key)
            elif name == "pdwis":
                est = _weighted(n * (disc * W * r).sum(axis=1), key)
            elif name in ("dr", "wdr", "magic"):
                Q = q_of(arg)
                q_sa = np.where(ep.mask, _at_steps(Q, ep.s, ep.a, pi), 0.0)
                v_s = np.where(ep.mask, _at_steps(Q, ep.s, None, pi), 0.0)
                if name == "magic":
                    est = _magic(disc, W, W_prev, log_w, log_prev, r, q_sa, v_s, c, key)
                elif name == "dr":
                    terms = (disc * (w * (r - q_sa) + w_prev * v_s)).sum(axis=1)
                    est = _mean(terms, key)
                else:
                    terms = n * (disc * (W * (r - q_sa) + W_prev * v_s)).sum(axis=1)
                    est = _weighted(terms, key)
            else:
                Q = q_of("fqe") if name == "fqe" else q_of("model-based", arg)
                V0 = (pi * (Q[0] if Q.ndim == 3 else Q)).sum(axis=1)
                value = float(V0[ep.s[:, 0]].mean())
                est = Estimate(value, float("nan"), float("nan"), key)
        if not support and np.isnan(est.value):
            pass  # a resample with no support for this estimate: the bootstrap leaves it out
        elif not np.isfinite(est.value):
            top = float(np.max(log_w)) / np.log(10.0)
            raise ValueError(
                f"estimator {key!r} overflowed: the importance weights reach about 1e{top:.0f}; the "
                "weighted ones (wis, pdwis, wdr, magic) and the models (fqe, model-based) stay finite"
            )
        out[key] = est
    return out


def partial_returns(
    disc: FloatArray, W: FloatArray, W_prev: FloatArray, r: FloatArray, q_sa: FloatArray, v_s: FloatArray
) -> FloatArray:
    """MAGIC's off-policy ``j``-step returns, episode by episode: ``(n, L + 1)``, column ``j + 1``.

    ``g^(j) = sum_i [sum_{t<=j} gamma^t (W_t (r_t - Q_t) + W_{t-1} V_t) + gamma^{j+1} W_j V_{j+1}]``
    with the weighted (normalised) importance weights ``W`` and ``W_prev`` (``W_{t-1}``, whose first
    column is ``1/n``): importance sampling up to step ``j``, the model after it. Column 0
    (``j = -1``) sums to the model's estimate, the last (``j = L - 1``) to WDR.
    """
    n = r.shape[0]
    steps = disc * (W * (r - q_sa) + W_prev * v_s)
    head = np.hstack([np.zeros((n, 1)), np.cumsum(steps, axis=1)])
    W_ext = np.hstack([np.full((n, 1), 1.0 / n), W])
    V_next = np.hstack([v_s, np.zeros((n, 1))])
    disc_ext = np.r_[disc, 0.0]  # gamma^(j+1) for j = -1..L-1; after the last step V is 0 anyway
    return np.asarray(head + disc_ext * W_ext * V_next)


def _magic(
    disc: FloatArray,
    W: FloatArray,
    W_prev: FloatArray,
    log_w: FloatArray,
    log_prev: FloatArray,
    r: FloatArray,
    q_sa: FloatArray,
    v_s: FloatArray,
    c: _Context,
    key: str,
) -> Estimate:
    """MAGIC (Thomas and Brunskill 2016, Algorithm 1): the blend of ``j``-step returns of least MSE.

    The MSE of a blend ``x`` (on the simplex) is estimated as ``x' (Omega + b b') x``: ``Omega``
    the covariance of the returns' means, ``b_j`` the distance from ``g^(j)`` to WDR's 90%
    interval (bootstrap over episodes, each resample's weights normalised again, or the CLT's
    with ``n_bootstrap = 0``). The returns used are ``j = -1, 0, 1, 3, 7, ...`` and the last.
    """
    from scipy.optimize import minimize

    n, L = r.shape
    G = partial_returns(disc, W, W_prev, r, q_sa, v_s)
    cols = sorted({0, L, *(k for k in (2**i for i in range(L.bit_length() + 1)) if k <= L)})
    Z = n * G[:, cols]  # per-episode terms: g^(j) is their mean
    g = Z.mean(axis=0)
    wdr = g[-1]
    if c.n_bootstrap > 0 and n > 1:
        rng = make_rng(c.seed)
        values = np.empty(c.n_bootstrap)
        for b in range(c.n_bootstrap):
            p = rng.integers(0, n, n)
            Wb, Wb_prev = _normalise(log_w[p]), _normalise(log_prev[p])
            values[b] = partial_returns(disc, Wb, Wb_prev, r[p], q_sa[p], v_s[p])[:, -1].sum()
        lo, hi = np.quantile(values, [0.05, 0.95])
    else:
        half = float(mean_interval(Z[:, -1], confidence=0.90, method="normal")[1]) if n > 1 else 0.0
        lo, hi = wdr - half, wdr + half
    bias = np.maximum(0.0, np.maximum(lo - g, g - hi))
    omega = np.cov(Z, rowvar=False) / n if n > 1 else np.zeros((g.size, g.size))
    M = np.atleast_2d(omega) + np.outer(bias, bias)
    k = g.size
    res = minimize(
        lambda x: float(x @ M @ x),
        np.full(k, 1.0 / k),
        jac=lambda x: 2.0 * M @ x,
        bounds=[(0.0, 1.0)] * k,
        constraints=({"type": "eq", "fun": lambda x: float(x.sum() - 1.0)},),
        method="SLSQP",
    )
    x = np.clip(res.x, 0.0, None)
    x = x / x.sum()
    return _weighted(Z @ x, key)


def _normalise(log_w: FloatArray) -> FloatArray:
    """``w_{0:t} / sum_j w_{0:t}`` over episodes, step by step, from the logs ``log w_{0:t}``.

    Computed as ``exp(log w - max)`` so that weights past ``1e308`` normalise exactly; 0 at a step
    where every weight is 0 (``log w = -inf``).
    """
    top = log_w.max(axis=0, keepdims=True)
    with np.errstate(invalid="ignore"):
        e = np.where(np.isfinite(top), np.exp(log_w - np.where(np.isfinite(top), top, 0.0)), 0.0)
    total = e.sum(axis=0, keepdims=True)
    return np.asarray(np.divide(e, total, out=np.zeros_like(e), where=total > 0))


def _cut(data: Transitions, horizon: int) -> Transitions:
    """The first ``horizon`` transitions of each episode."""
    assert data.episode is not None
    starts, lengths = episode_runs(data.episode)
    pos = np.arange(len(data)) - np.repeat(starts, lengths)
    return data[pos < horizon]


def _mean(terms: FloatArray, method: str) -> Estimate:
    """The mean of per-episode terms with its normal 95% interval."""
    return _weighted(terms, method)


def _ratio(numer: FloatArray, denom: FloatArray, method: str) -> Estimate:
    if denom.sum() <= 0:  # no episode the evaluation policy could have produced: 0 / 0 is no number
        return Estimate(float("nan"), float("nan"), float("nan"), method)
    value = float(numer.sum() / denom.sum())
    return _weighted(numer / denom.mean() - value * denom / denom.mean() + value, method, value)


def _weighted(terms: FloatArray, method: str, value: float | None = None) -> Estimate:
    """An estimate whose per-episode terms average to it (the delta method's for weighted ones)."""
    v = float(terms.mean()) if value is None else value
    half = float(mean_interval(terms, method="normal")[1])
    return Estimate(v, v - half, v + half, method)
