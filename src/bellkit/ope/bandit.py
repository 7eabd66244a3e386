"""Off-policy evaluation of logged bandit data, at Open Bandit Pipeline's breadth.

A log records, for each round, the context ``x_i``, the action ``a_i`` the logging policy took, its
reward ``r_i`` and the logging propensity ``pi_b(a_i | x_i)``. Given the evaluation policy's
probabilities ``pi_e(. | x_i)`` (``action_dist``, ``(n, A)``), :func:`evaluate` estimates its value
``V(pi_e) = E_x[sum_a pi_e(a|x) q(x, a)]`` with any of these estimators, each with an interval:

====================  ==========================================================================
spec                  estimate (``w = pi_e(a_i|x_i) / pi_b(a_i|x_i)``, ``q_hat`` a reward model)
====================  ==========================================================================
``dm``                ``mean(sum_a pi_e(a|x) q_hat(x, a))`` (Beygelzimer and Langford 2009)
``ipw[:LAMBDA]``      ``mean(min(w, LAMBDA) r)``; alias ``ips`` (Horvitz-Thompson; clipping)
``snipw``             ``sum(w r) / sum(w)``; alias ``snips`` (Swaminathan and Joachims 2015)
``dr[:LAMBDA]``       ``dm + mean(min(w, LAMBDA) (r - q_hat(x, a)))`` (Dudik et al. 2014)
``sndr``              ``dm + sum(w (r - q_hat)) / sum(w)``
``switch-dr[:TAU]``   ``dm + mean(w 1[w <= TAU] (r - q_hat))`` (Wang et al. 2017, OBP's form)
``dros[:LAMBDA]``     ``dm + mean(LAMBDA w / (w^2 + LAMBDA) (r - q_hat))`` (Su et al. 2020)
``sg-ipw[:LAMBDA]``   ``mean(w / (1 - LAMBDA + LAMBDA w) r)``, ``0 <= LAMBDA <= 1`` (Metelli et al. 2021)
``sg-dr[:LAMBDA]``    ``dm + mean(w / (1 - LAMBDA + LAMBDA w) (r - q_hat))``
``bipw[:LAMBDA]``     ``mean(min(w_hat, LAMBDA) r)``, ``w_hat`` from a classifier (Sondhi et al. 2020)
====================  ==========================================================================

A hyperparameter written ``slope`` (the default of ``switch-dr``, ``dros``, ``sg-ipw`` and
``sg-dr``) is chosen from a grid by SLOPE (Su, Srinath and Krishnamurthy 2020, in Tucker and Lee's
form that OBP implements): candidates are taken from the widest interval down, and the last one
whose estimate stays within ``cnf_i + (sqrt 6 - 1) cnf_j`` of every wider one is kept; ``cnf`` is
the one-sided Student t bound at ``1 - slope_delta`` (0.1, OBP's default). On the same arrays every
estimator here gives OBP's value (``benchmarks/ope.py``).

Every estimate is ``mean(direct_i) + sum(numer_i) / sum(denom_i)`` of per-round terms (``denom =
1`` for the unnormalised ones); intervals are the CLT on the estimator's influence terms (the delta
method for the self-normalised ones) or a percentile bootstrap over rounds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.ope.core import (
    Estimate,
    Terms,
    bootstrap_values,
    check_interval,
    parse_estimators,
    percentile_interval,
)
from bellkit.ope.logs import BanditLog, policy_rows
from bellkit.specs import Form, Param, Registry, check_number

__all__ = ["DEFAULT_ESTIMATORS", "ESTIMATORS", "Estimator", "evaluate", "slope"]

_GRID = (10.0, 50.0, 100.0, 500.0, 1000.0, 5000.0, 10000.0, float("inf"))
"""Hyperparameters SLOPE chooses from for clipping, Switch and DRos (OBP's synthetic example)."""
_SG_GRID = (0.0, 0.001, 0.01, 0.05, 0.1, 0.2, 0.5)
"""lambda for the sub-Gaussian (lambda-shrinkage) weights."""


# ---------------------------------------------------------------------- the estimators
@dataclass(frozen=True)
class Estimator:
    """One estimator of the spec grammar: its rule's name and hyperparameter.

    Attributes:
        name: ``dm``, ``ipw``, ``snipw``, ``dr``, ``sndr``, ``switch-dr``, ``dros``, ``sg-ipw``,
            ``sg-dr`` or ``bipw``.
        parameter: The clipping threshold, Switch's tau, DRos' or the shrinkage's lambda; ``"slope"``
            to tune it; ``None`` for the estimators without one.
    """

    name: str
    parameter: float | str | None = None

    @property
    def uses_model(self) -> bool:
        """Whether it needs the reward model ``q_hat``."""
        return self.name in ("dm", "dr", "sndr", "switch-dr", "dros", "sg-dr")

    @property
    def grid(self) -> tuple[float, ...]:
        """The candidates SLOPE chooses from."""
        return _SG_GRID if self.name.startswith("sg-") else _GRID


def _hyper(low: float, high: float) -> Any:
    def convert(text: str) -> float | str:
        if text.strip().lower() == "slope":
            return "slope"
        value = float(text)  # "inf" reads as infinity; a bad number raises ValueError
        return float(check_number("the hyperparameter", value, low=low, high=high))

    return convert


def _form(
    name: str,
    *,
    default: Any = float("inf"),
    low: float = 0.0,
    high: float = float("inf"),
    aliases: tuple[str, ...] = (),
    note: str = "",
) -> Form:
    if default is None:
        return Form(name, (), lambda: Estimator(name), aliases=aliases)
    param = Param("LAMBDA" if name != "switch-dr" else "TAU", _hyper(low, high), default=default)
    return Form(name, (param,), lambda p: Estimator(name, p), aliases=aliases, note=note)


ESTIMATORS = Registry(
    "OPE estimator",
    (
        _form("dm", default=None),
        _form("ipw", aliases=("ips",), note="LAMBDA >= 0 or slope"),
        _form("snipw", default=None, aliases=("snips",)),
        _form("dr", note="LAMBDA >= 0 or slope"),
        _form("sndr", default=None),
        _form("switch-dr", default="slope", note="TAU >= 0 or slope"),
        _form("dros", default="slope", note="LAMBDA >= 0 or slope"),
        _form("sg-ipw", default="slope", high=1.0, note="0 <= LAMBDA <= 1 or slope"),
        _form("sg-dr", default="slope", high=1.0, note="0 <= LAMBDA <= 1 or slope"),
        _form("bipw", note="LAMBDA >= 0 or slope"),
    ),
)
"""The estimator specs :func:`evaluate` reads (``ESTIMATORS.allowed()`` lists them)."""

DEFAULT_ESTIMATORS = ("dm", "ipw", "snipw", "dr", "sndr", "switch-dr", "dros")
"""OBP's synthetic example's set."""


@dataclass(frozen=True)
class _Inputs:
    """What every estimator reads, computed once per :func:`evaluate` call."""

    w: FloatArray
    """``pi_e(a_i|x_i) / pi_b(a_i|x_i)``."""
    reward: FloatArray
    direct: FloatArray | None
    """``sum_a pi_e(a|x_i) q_hat(x_i, a)``."""
    q_factual: FloatArray | None
    """``q_hat(x_i, a_i)``."""
    w_balanced: FloatArray | None


def _shrink(name: str, w: FloatArray, lam: float) -> FloatArray:
    """The weight each rule puts on a round: the one place a clipping or shrinkage rule lives."""
    if name in ("ipw", "dr", "bipw"):
        return np.minimum(w, lam)
    if name == "switch-dr":
        return np.where(w <= lam, w, 0.0)
    if name == "dros":
        if lam == np.inf:
            return w
        return lam * w / (w**2 + lam) if lam > 0 else np.zeros_like(w)
    if name in ("sg-ipw", "sg-dr"):
        return w / (1.0 - lam + lam * w)
    return w


def _terms(est: Estimator, x: _Inputs, lam: float) -> Terms:
    """The estimator's per-round terms (:class:`~bellkit.ope.core.Terms`)."""
    zero = np.zeros_like(x.reward)
    name = est.name
    if name == "dm":
        assert x.direct is not None
        return Terms(x.direct)
    if name == "snipw":
        return Terms(zero, x.w * x.reward, x.w)
    if name == "ipw" or name == "sg-ipw":
        return Terms(zero, _shrink(name, x.w, lam) * x.reward)
    if name == "bipw":
        assert x.w_balanced is not None
        return Terms(zero, _shrink(name, x.w_balanced, lam) * x.reward)
    assert x.direct is not None and x.q_factual is not None
    resid = x.reward - x.q_factual
    if name == "sndr":
        return Terms(x.direct, x.w * resid, x.w)
    return Terms(x.direct, _shrink(name, x.w, lam) * resid)


def slope(values: Sequence[float], widths: Sequence[float]) -> int:
    """SLOPE's choice among candidate estimates: the index of the one kept.

    Candidates are visited from the widest interval down; each is accepted while
    ``|theta_i - theta_j| <= cnf_i + (sqrt(6) - 1) cnf_j`` for every accepted wider ``j``, and the
    last accepted is returned.

    References:
        Su, Srinath and Krishnamurthy, "Adaptive estimator selection for off-policy evaluation",
        ICML 2020; Tucker and Lee, "Improved estimator selection for off-policy evaluation", 2021.
    """
    C = np.sqrt(6.0) - 1.0
    order = np.argsort(-np.asarray(widths, dtype=np.float64), kind="stable")
    kept: list[int] = []
    for i in order:
        if kept and not all(abs(values[i] - values[j]) <= widths[i] + C * widths[j] for j in kept):
            break
        kept.append(int(i))
    return kept[-1]


def _tune(est: Estimator, x: _Inputs, delta: float) -> float:
    from bellkit.stats import mean_interval

    values, widths = [], []
    for lam in est.grid:
        rounds = _terms(est, x, lam).influence()
        # the one-sided Student t bound at 1 - delta is the two-sided interval at 1 - 2 delta
        mean, half = mean_interval(rounds, confidence=1.0 - 2.0 * delta, method="t")
        values.append(float(mean))
        widths.append(float(half))
    return est.grid[slope(values, widths)]


def evaluate(
    data: Any,
    action_dist: Any,
    estimators: str | Sequence[str | Estimator] = DEFAULT_ESTIMATORS,
    *,
    reward_model: Any = None,
    folds: int = 1,
    slope_delta: float = 0.1,
    interval: Literal["clt", "bootstrap"] = "clt",
    confidence: float = 0.95,
    n_bootstrap: int = 200,
    seed: Seed = None,
) -> dict[str, Estimate]:
    """Estimate the evaluation policy's value from logged data with each estimator.

    Args:
        data: A :class:`~bellkit.ope.BanditLog` (``synthetic_logged_data`` gives one) or a
            mapping with OBP's keys (``action``, ``reward``, ``pscore``, ``context``).
        action_dist: The evaluation policy ``pi_e(a | x_i)`` ``(n, A)`` (OBP's ``(n, A, 1)`` too).
        estimators: Specs of :data:`ESTIMATORS` (``"dm"``, ``"ipw:100"``, ``"switch-dr:slope"``...)
            or :class:`Estimator` objects.
        reward_model: ``q_hat`` for the model-based estimators: ``None`` (per-action ridge),
            an ``(n, A)`` array of predictions, or a model with ``fit``/``predict`` (see
            :func:`bellkit.ope.models.predict_rewards`).
        folds: Cross-fitting folds for a fitted reward model (1: fit and predict on all rounds).
        slope_delta: SLOPE's confidence parameter in ``(0, 0.5)``: its widths are one-sided
            Student t bounds at ``1 - slope_delta`` (0.1, OBP 0.5.7's default; 0.5.2 used 0.05).
        interval: ``"clt"`` (normal, delta method for the self-normalised ones) or ``"bootstrap"``
            (percentile, rounds resampled).
        confidence: Coverage of the intervals.
        n_bootstrap: Bootstrap resamples (the MDP ``evaluate``'s default too).
        seed: Seed of the fold split, the balancing classifier's draws and the bootstrap.

    Returns:
        ``{spec: Estimate}`` in the order given.

    Raises:
        ValueError: For an unknown spec or bad hyperparameter (naming the allowed forms), a bad
            shape, a policy whose rows are not distributions, or a duplicate spec.
    """
    from bellkit.ope.models import balancing_weights, predict_rewards
    from bellkit.seeding import children

    log = BanditLog.from_any(data)
    n, A = log.n_rounds, int(log.n_actions or 0)
    if n < 2:
        raise ValueError(f"off-policy evaluation needs at least 2 logged rounds, got {n}")
    pi = policy_rows(action_dist, n, A)
    parsed: dict[str, Estimator] = parse_estimators(estimators, ESTIMATORS, _spec_of)
    check_number("slope_delta", slope_delta, low=0.0, high=0.5, low_open=True, high_open=True)
    n_bootstrap = check_interval(interval, confidence, n_bootstrap)
    fold_seed, class_seed, boot_seed = children(seed, 3)

    rows = np.arange(n)
    direct = q_factual = w_bal = None
    if any(e.uses_model for e in parsed.values()):
        if reward_model is None or hasattr(reward_model, "fit") or hasattr(reward_model, "fit_predict"):
            q_hat = predict_rewards(reward_model, log.context, log.action, log.reward, A, folds, fold_seed)
        else:
            try:
                q_hat = np.asarray(reward_model, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"reward_model {reward_model!r} has no fit/predict; pass None (ridge), an (n, A) "
                    "array, or an object with fit(X, y) and predict(X)"
                ) from None
            if q_hat.shape != (n, A) or not np.isfinite(q_hat).all():
                raise ValueError(
                    f"reward_model predictions must be a finite ({n}, {A}) array, got shape {q_hat.shape}"
                )
        direct = np.einsum("ij,ij->i", pi, q_hat)
        q_factual = q_hat[rows, log.action]
    if any(e.name == "bipw" for e in parsed.values()):
        w_bal = balancing_weights(log.context, log.action, pi, class_seed)
    x = _Inputs(pi[rows, log.action] / log.pscore, log.reward, direct, q_factual, w_bal)

    out: dict[str, Estimate] = {}
    for key, est in parsed.items():
        p = est.parameter
        lam = _tune(est, x, slope_delta) if p == "slope" else (float(p) if p is not None else float("inf"))
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
            terms = _terms(est, x, lam)
            value = terms.value()
        if terms.denom is not None and not terms.denom.sum() > 0:
            raise ValueError(
                f"estimator {key!r}: the evaluation policy gives every logged action probability 0, "
                "so the self-normalised estimate is 0 / 0"
            )
        if not np.isfinite(value):
            raise ValueError(
                f"estimator {key!r} overflowed: the importance weights reach {float(x.w.max()):.3g} "
                f"(the smallest pscore is {float(log.pscore.min()):.3g}), the rewards "
                f"{float(np.abs(log.reward).max()):.3g}; clip the weights (ipw:LAMBDA)"
            )
        parameter = None if p is None else lam
        if interval == "clt":
            out[key] = terms.clt(key, confidence, parameter)
        else:
            values = bootstrap_values(n, terms.values_of, n_bootstrap, boot_seed, chunk=max(1, 2**22 // n))
            low, high = percentile_interval(values, confidence, key, unit="round")
            out[key] = Estimate(value, low, high, confidence, key, parameter)
    return out


def _spec_of(est: Estimator) -> str:
    if not isinstance(est, Estimator):
        raise ValueError(
            f"an estimator must be a spec or an Estimator, got {est!r}; use {ESTIMATORS.allowed()}"
        )
    return est.name if est.parameter is None else f"{est.name}:{est.parameter}"
