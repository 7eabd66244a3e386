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

Each estimator is one function of the episodes returning its per-episode
:class:`~bellkit.ope.core.Terms`, as the bandit estimators return per-round ones; the estimate,
its CLT interval and the bootstrap are :mod:`bellkit.ope.core`'s.

Episodes of unequal length are padded with an absorbing state of reward 0 and ratio 1, as in
Thomas and Brunskill. With ``horizon=H`` the target is the ``H``-step value (episodes cut at
``H``; the models plan ``H - t`` steps ahead at step ``t``, so DR is exact when the model is);
without it the target is the infinite-horizon value, which the logged episodes must reach (by
terminating) for the importance-sampling estimators to be unbiased.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.estimation.transitions import Transitions, episode_runs
from bellkit.mdp.model import FiniteMDP
from bellkit.ope.action_values import at_steps, fqe_q, laplace_model_q, model_q
from bellkit.ope.core import (
    Estimate,
    Terms,
    bootstrap_values,
    check_interval,
    parse_estimators,
    percentile_interval,
    warn_caller,
)
from bellkit.ope.episodes import Episodes, cut_episodes, policy_matrix
from bellkit.specs import Form, Param, Registry, check_count, check_number

__all__ = ["DEFAULT_ESTIMATORS", "ESTIMATORS", "evaluate", "partial_returns"]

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


# ---------------------------------------------------------------------- what the estimators read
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


@dataclass
class _Inputs:
    """The episodes' weights and returns, computed once; the models' action values, on demand."""

    ep: Episodes
    data: Transitions
    c: _Context
    disc: FloatArray = field(init=False)
    log_w: FloatArray = field(init=False)
    log_prev: FloatArray = field(init=False)
    w: FloatArray = field(init=False)
    w_prev: FloatArray = field(init=False)
    W: FloatArray = field(init=False)
    W_prev: FloatArray = field(init=False)
    r: FloatArray = field(init=False)
    G: FloatArray = field(init=False)
    models: dict[str, FloatArray] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        n, L = self.ep.s.shape  # L: the padded length, at most the horizon
        self.disc = np.asarray(self.c.gamma ** np.arange(L), dtype=np.float64)
        # The running products in logs: their normalised forms stay exact where the products overflow.
        with np.errstate(divide="ignore", over="ignore"):
            self.log_w = np.cumsum(np.log(self.ep.rho), axis=1)
            self.log_prev = np.hstack([np.zeros((n, 1)), self.log_w[:, :-1]])
            self.w = np.exp(self.log_w)
            self.w_prev = np.exp(self.log_prev)
        self.W, self.W_prev = _normalise(self.log_w), _normalise(self.log_prev)
        self.r = np.where(self.ep.mask, self.ep.r, 0.0)
        self.G = (self.disc * self.r).sum(axis=1)

    @property
    def n(self) -> int:
        """How many episodes."""
        return int(self.ep.s.shape[0])

    def q(self, kind: str, laplace: float = 1.0) -> FloatArray:
        """The action values of ``fqe`` or ``model-based`` (a given model's, if there is one)."""
        key = f"{kind}:{laplace}"
        if key not in self.models:
            c, L = self.c, self.ep.horizon
            if c.model is not None:
                self.models[key] = model_q(c.model.replace(gamma=c.gamma), c.pi, c.horizon, L)
            elif kind == "fqe":
                self.models[key] = fqe_q(self.data, c.pi, c.S, c.A, c.gamma, c.horizon, L)
            else:
                self.models[key] = laplace_model_q(self.data, c.pi, c.S, c.A, c.gamma, c.horizon, laplace, L)
        return self.models[key]

    def corrections(self, kind: str) -> tuple[FloatArray, FloatArray]:
        """``Q_t(s_t, a_t)`` and ``V_t(s_t)`` at every logged step (0 on padding), of model ``kind``."""
        Q, ep, pi = self.q(kind), self.ep, self.c.pi
        return (
            np.where(ep.mask, at_steps(Q, ep.s, ep.a, pi), 0.0),
            np.where(ep.mask, at_steps(Q, ep.s, None, pi), 0.0),
        )

    def start_values(self, Q: FloatArray) -> Terms:
        """``V(s_0)`` of each episode under ``Q`` (the model's estimate, episode by episode)."""
        V0 = (self.c.pi * (Q[0] if Q.ndim == 3 else Q)).sum(axis=1)
        return Terms(V0[self.ep.s[:, 0]])


# ---------------------------------------------------------------------- the estimators
def _is(x: _Inputs, arg: Any) -> Terms:
    return Terms(x.w[:, -1] * x.G)


def _wis(x: _Inputs, arg: Any) -> Terms:
    # from the normalised weights: the ratio does not change, and it stays finite
    return Terms(np.zeros(x.n), x.W[:, -1] * x.G, x.W[:, -1])


def _pdis(x: _Inputs, arg: Any) -> Terms:
    return Terms((x.disc * x.w * x.r).sum(axis=1))


def _pdwis(x: _Inputs, arg: Any) -> Terms:
    return Terms(x.n * (x.disc * x.W * x.r).sum(axis=1))


def _dr(x: _Inputs, arg: Any) -> Terms:
    q_sa, v_s = x.corrections(arg)
    return Terms((x.disc * (x.w * (x.r - q_sa) + x.w_prev * v_s)).sum(axis=1))


def _wdr(x: _Inputs, arg: Any) -> Terms:
    q_sa, v_s = x.corrections(arg)
    return Terms(x.n * (x.disc * (x.W * (x.r - q_sa) + x.W_prev * v_s)).sum(axis=1))


def _fqe(x: _Inputs, arg: Any) -> Terms:
    return x.start_values(x.q("fqe"))


def _model_based(x: _Inputs, arg: Any) -> Terms:
    return x.start_values(x.q("model-based", arg))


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


def _magic(x: _Inputs, arg: Any) -> Terms:
    """MAGIC (Thomas and Brunskill 2016, Algorithm 1): the blend of ``j``-step returns of least MSE.

    The MSE of a blend ``b`` (on the simplex) is estimated as ``b' (Omega + e e') b``: ``Omega``
    the covariance of the returns' means, ``e_j`` the distance from ``g^(j)`` to WDR's 90%
    interval (bootstrap over episodes, each resample's weights normalised again, or the CLT's
    with ``n_bootstrap = 0``). The returns used are ``j = -1, 0, 1, 3, 7, ...`` and the last.
    """
    from scipy.optimize import minimize

    q_sa, v_s = x.corrections(arg)
    n, L = x.r.shape
    G = partial_returns(x.disc, x.W, x.W_prev, x.r, q_sa, v_s)
    cols = sorted({0, L, *(k for k in (2**i for i in range(L.bit_length() + 1)) if k <= L)})
    Z = n * G[:, cols]  # per-episode terms: g^(j) is their mean
    g = Z.mean(axis=0)
    wdr = g[-1]
    if x.c.n_bootstrap > 0 and n > 1:

        def wdr_of(idx: IntArray) -> FloatArray:
            p = idx[0]
            Wb, Wb_prev = _normalise(x.log_w[p]), _normalise(x.log_prev[p])
            return np.asarray(
                partial_returns(x.disc, Wb, Wb_prev, x.r[p], q_sa[p], v_s[p])[:, -1].sum(keepdims=True)
            )

        lo, hi = percentile_interval(bootstrap_values(n, wdr_of, x.c.n_bootstrap, x.c.seed), 0.90, "magic")
    else:
        half = Terms(Z[:, -1]).half_width(0.90) if n > 1 else 0.0
        lo, hi = wdr - half, wdr + half
    bias = np.maximum(0.0, np.maximum(lo - g, g - hi))
    omega = np.cov(Z, rowvar=False) / n if n > 1 else np.zeros((g.size, g.size))
    M = np.atleast_2d(omega) + np.outer(bias, bias)
    k = g.size
    res = minimize(
        lambda b: float(b @ M @ b),
        np.full(k, 1.0 / k),
        jac=lambda b: 2.0 * M @ b,
        bounds=[(0.0, 1.0)] * k,
        constraints=({"type": "eq", "fun": lambda b: float(b.sum() - 1.0)},),
        method="SLSQP",
    )
    blend = np.clip(res.x, 0.0, None)
    return Terms(Z @ (blend / blend.sum()))


@dataclass(frozen=True)
class _Rule:
    terms: Callable[[_Inputs, Any], Terms]
    weighted: bool = False
    """An importance-sampling estimate only: refused (NaN) where the data cannot support it."""
    fitted: str = "no"
    """``"no"``; ``"corrects"``: a model fitted on the episodes corrects the weights (DR's terms
    hold it fixed, so without a given model the interval refits it); ``"is"``: the estimate is
    the model's (no per-episode terms to build a CLT from: the bootstrap's interval only)."""


_RULES: dict[str, _Rule] = {
    "is": _Rule(_is, weighted=True),
    "wis": _Rule(_wis, weighted=True),
    "pdis": _Rule(_pdis, weighted=True),
    "pdwis": _Rule(_pdwis, weighted=True),
    "dr": _Rule(_dr, fitted="corrects"),
    "wdr": _Rule(_wdr, fitted="corrects"),
    "magic": _Rule(_magic, fitted="corrects"),
    "fqe": _Rule(_fqe, fitted="is"),
    "model-based": _Rule(_model_based, fitted="is"),
}


def _point_estimates(
    x: _Inputs, names: dict[str, tuple[str, Any]], confidence: float, support: bool = True
) -> dict[str, Estimate]:
    """Each estimate with the CLT interval of its per-episode terms (NaN ends for the models').

    ``support``: refuse (NaN, with a warning) an importance-sampling estimate the data cannot
    support; a bootstrap replicate skips the check (its resample's value is what it is).
    """
    out: dict[str, Estimate] = {}
    # Episodes the target policy could have produced whole (a positive full-trajectory weight).
    supported = int(np.count_nonzero(x.log_w[:, -1] > -np.inf))
    for key, (name, arg) in names.items():
        rule = _RULES[name]
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            terms = rule.terms(x, arg)
            weighted = terms.numer if terms.numer is not None else terms.direct
            if support and rule.weighted and supported < x.n and float(np.ptp(weighted)) == 0.0:
                # Every weighted term the same while some episodes weigh nothing: the data say
                # nothing an interval could be built from, and a zero-width one would claim certainty.
                warn_caller(
                    f"estimator {key!r}: {supported} of {x.n} logged episodes could come from the target "
                    "policy, and their weighted returns are all equal; there is no support to "
                    "estimate from, so the estimate is NaN"
                )
                out[key] = Estimate.unknown(key, confidence)
                continue
            est = (
                Estimate.unknown(key, confidence, terms.value())
                if rule.fitted == "is"
                else terms.clt(key, confidence)
            )
        if not support and np.isnan(est.value):
            pass  # a resample with no support for this estimate: the bootstrap leaves it out
        elif not np.isfinite(est.value):
            top = float(np.max(x.log_w)) / np.log(10.0)
            raise ValueError(
                f"estimator {key!r} overflowed: the importance weights reach about 1e{top:.0f}; the "
                "weighted ones (wis, pdwis, wdr, magic) and the models (fqe, model-based) stay finite"
            )
        out[key] = est
    return out


# ---------------------------------------------------------------------- evaluate
def evaluate(
    transitions: Transitions,
    policy: Any,
    behavior: Any = None,
    gamma: float = 0.9,
    estimators: str | Sequence[str] = _NAMES,
    *,
    n_states: int | None = None,
    n_actions: int | None = None,
    horizon: int | None = None,
    model: FiniteMDP | None = None,
    interval: Literal["clt", "bootstrap"] = "clt",
    confidence: float = 0.95,
    n_bootstrap: int = 200,
    seed: Seed = None,
) -> dict[str, Estimate]:
    """Estimate ``policy``'s discounted value from episodes logged under ``behavior``.

    Args:
        transitions: Logged transitions with episode ids (``bk.collect``,
            :func:`~bellkit.ope.episodes.sample_episodes`).
        policy: The evaluation policy, ``(S,)`` actions or ``(S, A)`` probabilities.
        behavior: The logging policy, the same forms; ``None`` uses the transitions' ``propensity``.
        gamma: Discount in ``[0, 1]``.
        estimators: Specs of :data:`ESTIMATORS` (``is``, ``wis``, ``pdis``, ``pdwis``, ``dr``,
            ``wdr``, ``magic``, ``fqe``, ``model-based``).
        n_states: ``S`` (default: the policy's rows).
        n_actions: ``A`` (default: the policy's columns, else the behaviour's, else the largest
            logged action + 1).
        horizon: Estimate the ``H``-step value (episodes cut at ``H``); ``None``: infinite horizon.
        model: A model whose ``Q^pi`` every model-based estimator (``dr``, ``wdr``, ``magic``,
            ``fqe``, ``model-based``) uses instead of the estimate from the data (the true model,
            to check an estimator, or one fitted on other episodes); its discount is replaced by
            ``gamma``.
        interval: ``"clt"``: the normal interval of the per-episode terms (the delta method for
            the weighted ones); for ``fqe`` and ``model-based``, which have no such terms, and for
            ``dr``, ``wdr`` and ``magic`` unless ``model`` is given (their terms hold the model
            fixed, but it was fitted on the same episodes), a percentile bootstrap over episodes
            in which each resample refits the model; ``"bootstrap"``: that bootstrap for every
            estimator. A bootstrap whose resamples all agree gives a NaN interval, with a warning.
        confidence: Coverage of the intervals.
        n_bootstrap: Resamples of the bootstrap (the bandit ``evaluate``'s default too); 0 skips
            it (``fqe`` and ``model-based`` then have NaN bounds: the point estimates alone, as a
            benchmark wants them).
        seed: Seed of the bootstrap's resamples.

    Returns:
        ``{spec: Estimate}`` in the order given.

    Raises:
        ValueError: For an unknown spec, a policy that does not fit, data without episode ids,
            or an action the behaviour never takes.
    """
    gamma = check_number("gamma", gamma, low=0.0, high=1.0)
    if horizon is not None:
        horizon = check_count("horizon", horizon)
    names: dict[str, tuple[str, Any]] = parse_estimators(estimators, ESTIMATORS)
    n_bootstrap = check_interval(interval, confidence, n_bootstrap)
    S, A = _sizes(transitions, policy, behavior, n_states, n_actions)
    transitions.validate(S, A)
    pi = policy_matrix(policy, S, A)
    mu = None if behavior is None else policy_matrix(behavior, S, A, "behavior")
    ep = Episodes.from_transitions(transitions, pi, mu, horizon)
    data = transitions if horizon is None else cut_episodes(transitions, horizon)
    if model is not None and (model.n_states, model.n_actions) != (S, A):
        raise ValueError(
            f"model has {model.n_states} states and {model.n_actions} actions, the data {S} and {A}"
        )
    context = _Context(pi, gamma, horizon, S, A, model, n_bootstrap, seed)
    out = _point_estimates(_Inputs(ep, data, context), names, confidence)
    # The models' estimates have no per-episode terms: their interval is always the bootstrap's.
    # The per-episode terms of DR, WDR and MAGIC hold the model fixed; fitted on these same
    # episodes, the model's own error is as large as theirs (all of it, where no episode could come
    # from the target policy), so their interval refits it in each resample unless ``model`` is given.
    refit = ("is",) if model is not None else ("is", "corrects")
    boot = [k for k, (name, _) in names.items() if interval == "bootstrap" or _RULES[name].fitted in refit]
    if not boot or ep.s.shape[0] < 2 or n_bootstrap == 0:
        return out
    values = bootstrap_values(
        ep.s.shape[0], _refit(ep, data, {k: names[k] for k in boot}, context), n_bootstrap, seed
    )
    for j, k in enumerate(boot):
        if np.isnan(out[k].value):  # refused for want of support: no interval either
            continue
        # A given model's values are the model's, and may agree by right.
        low, high = percentile_interval(values[:, j], confidence, k, agreement_is_unknown=model is None)
        out[k] = Estimate(out[k].value, low, high, confidence, k)
    return out


def _sizes(
    transitions: Transitions, policy: Any, behavior: Any, n_states: int | None, n_actions: int | None
) -> tuple[int, int]:
    """``(S, A)``: given, else from the policy's shape, the behaviour's, the largest logged action."""
    arr = np.asarray(policy)
    S = n_states if n_states is not None else int(arr.shape[0])
    mu_arr = None if behavior is None else np.asarray(behavior)
    if n_actions is not None:
        return S, n_actions
    if arr.ndim == 2:
        return S, int(arr.shape[1])
    if mu_arr is not None and mu_arr.ndim == 2:
        return S, int(mu_arr.shape[1])
    return S, int(transitions.a.max()) + 1


def _refit(
    ep: Episodes, data: Transitions, names: dict[str, tuple[str, Any]], context: _Context
) -> Callable[[IntArray], FloatArray]:
    """The bootstrap's statistic: every estimate in ``names`` on resampled episodes, models refitted."""
    assert data.episode is not None
    starts, lengths = episode_runs(data.episode)
    n = starts.size
    inner = replace(context, n_bootstrap=0)  # no bootstrap inside the bootstrap

    def statistic(idx: IntArray) -> FloatArray:
        pick = np.asarray(idx[0], dtype=np.int64)
        lens = lengths[pick]
        first = np.repeat(np.cumsum(lens) - lens, lens)
        rows = np.repeat(starts[pick], lens) + np.arange(int(lens.sum())) - first
        sub = data[rows]
        sub = Transitions(
            sub.s, sub.a, sub.r, sub.s_next, sub.terminated, sub.truncated,
            np.repeat(np.arange(n), lens), sub.propensity,
        )  # fmt: skip
        again = _point_estimates(_Inputs(ep.take(pick), sub, inner), names, 0.95, support=False)
        return np.array([[again[k].value for k in names]])

    return statistic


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
