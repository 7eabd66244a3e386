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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.specs import Form, Param, Registry, check_count, check_number

__all__ = [
    "ESTIMATORS",
    "BanditLog",
    "Estimate",
    "Estimator",
    "LoggedBandit",
    "doubly_robust",
    "evaluate",
    "ips",
    "relative_error",
    "slope",
    "snips",
]

_GRID = (10.0, 50.0, 100.0, 500.0, 1000.0, 5000.0, 10000.0, float("inf"))
"""Hyperparameters SLOPE chooses from for clipping, Switch and DRos (OBP's synthetic example)."""
_SG_GRID = (0.0, 0.001, 0.01, 0.05, 0.1, 0.2, 0.5)
"""lambda for the sub-Gaussian (lambda-shrinkage) weights."""
_FORMAT, _VERSION = "bellkit.BanditLog", 1


# ---------------------------------------------------------------------- data
@dataclass(frozen=True, eq=False)
class BanditLog:
    """Logged bandit feedback (OBP's names), with the truth where it is known (synthetic data).

    Attributes:
        action: Logged actions ``(n,)`` in ``0..n_actions-1``.
        reward: Observed rewards ``(n,)``.
        pscore: ``pi_b(a_i | x_i)`` of the logged actions, in ``(0, 1]``.
        context: Contexts ``(n, d)``, or ``None``.
        n_actions: ``A`` (default: the largest logged action + 1, or ``action_dist``'s width).
        action_dist: The logging policy ``pi_b(. | x_i)`` ``(n, A)``, when known.
        expected_reward: ``q(x_i, a)`` ``(n, A)``, when known.

    Raises:
        ValueError: For mismatched lengths, a non-finite reward or context, a propensity outside
            ``(0, 1]``, or an action out of range; the first bad row is named.
    """

    action: IntArray
    reward: FloatArray
    pscore: FloatArray
    context: FloatArray | None = None
    n_actions: int | None = None
    action_dist: FloatArray | None = None
    expected_reward: FloatArray | None = None

    def __post_init__(self) -> None:
        log = LoggedBandit(self.action, self.reward, self.pscore, self.context)
        n = log.actions.size
        A = self.n_actions
        if A is None:
            A = (
                self.action_dist.shape[1]
                if self.action_dist is not None
                else int(log.actions.max(initial=-1)) + 1
            )
        A = check_count("n_actions", A)
        if n and log.actions.max() >= A:
            row = int(np.argmax(log.actions >= A))
            raise ValueError(f"row {row}: action {log.actions[row]} is out of range 0..{A - 1}")
        if log.contexts is not None and (log.contexts.ndim != 2 or not np.isfinite(log.contexts).all()):
            raise ValueError(f"context must be a finite (n, d) array, got shape {log.contexts.shape}")
        for name in ("action_dist", "expected_reward"):
            value = getattr(self, name)
            if value is not None:
                arr = np.asarray(value, dtype=np.float64)
                if arr.shape != (n, A) or not np.isfinite(arr).all():
                    raise ValueError(f"{name} must be a finite ({n}, {A}) array, got shape {arr.shape}")
                object.__setattr__(self, name, arr)
        object.__setattr__(self, "action", log.actions)
        object.__setattr__(self, "reward", log.rewards)
        object.__setattr__(self, "pscore", log.propensities)
        object.__setattr__(self, "context", log.contexts)
        object.__setattr__(self, "n_actions", A)

    @property
    def n_rounds(self) -> int:
        """Number of logged rounds."""
        return int(self.action.size)

    def __len__(self) -> int:
        return self.n_rounds

    def __repr__(self) -> str:
        d = "-" if self.context is None else str(self.context.shape[1])
        return f"BanditLog(n_rounds={self.n_rounds}, n_actions={self.n_actions}, dim_context={d})"

    def truth(self, action_dist: Any) -> float:
        """``mean_i sum_a pi_e(a|x_i) q(x_i, a)``: the evaluation policy's value on these contexts.

        Raises:
            ValueError: Without ``expected_reward`` (real logs have no truth) or for a bad shape.
        """
        if self.expected_reward is None:
            raise ValueError("this log has no expected_reward, so the truth is unknown")
        pi = _policy(action_dist, self.n_rounds, int(self.n_actions or 0))
        return float(np.mean(np.sum(pi * self.expected_reward, axis=1)))

    @classmethod
    def from_any(cls, data: Any) -> BanditLog:
        """A :class:`BanditLog` from itself, a :class:`LoggedBandit`, or a mapping with OBP's keys.

        Raises:
            ValueError: For anything else, or a mapping without ``action``, ``reward``, ``pscore``.
        """
        if isinstance(data, BanditLog):
            return data
        if isinstance(data, LoggedBandit):
            return cls(data.actions, data.rewards, data.propensities, data.contexts)
        if isinstance(data, Mapping):
            missing = [k for k in ("action", "reward", "pscore") if data.get(k) is None]
            if missing:
                raise ValueError(f"logged data is missing {missing}; it needs action, reward and pscore")
            return cls(
                data["action"],
                data["reward"],
                data["pscore"],
                data.get("context"),
                data.get("n_actions"),
                data.get("action_dist"),
                data.get("expected_reward"),
            )
        raise ValueError(
            "logged data must be a BanditLog, a LoggedBandit or a mapping of columns, "
            f"got {type(data).__name__}"
        )

    def save(self, path: str | Path) -> None:
        """Write a ``.npz`` (arrays only; loading never runs code).

        Raises:
            ValueError: For another suffix.
        """
        from bellkit._files import atomic_output

        p = Path(path)
        if p.suffix != ".npz":
            raise ValueError(f"a bandit log is saved as .npz, got {p.suffix!r}")
        cols = {
            k: getattr(self, k)
            for k in ("action", "reward", "pscore", "context", "action_dist", "expected_reward")
            if getattr(self, k) is not None
        }
        with atomic_output(p) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                format=np.array(_FORMAT),
                version=np.array(_VERSION),
                n_actions=np.array(self.n_actions),
                **cols,
            )

    @classmethod
    def load(cls, path: str | Path) -> BanditLog:
        """Read a log written by :meth:`save` (validated whole before it is returned).

        Raises:
            ValueError: For a malformed file or an invalid row.
        """
        from bellkit.mdp.io import read_npz

        data: dict[str, Any] = read_npz(Path(path), _FORMAT, _VERSION)
        try:
            return cls.from_any({**data, "n_actions": int(data["n_actions"])})
        except (KeyError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None


@dataclass(frozen=True, eq=False)
class LoggedBandit:
    """Logged bandit feedback (the first interface; :class:`BanditLog` is the full one).

    Attributes:
        actions: Logged actions ``(n,)``.
        rewards: Observed rewards ``(n,)``.
        propensities: ``mu(a_i | x_i)`` of the logged actions, in ``(0, 1]``.
        contexts: Optional contexts ``(n, d)``.

    Raises:
        ValueError: For mismatched lengths, a missing column, a non-finite reward, or a propensity
            outside ``(0, 1]`` (the first bad row is named).
    """

    actions: IntArray
    rewards: FloatArray
    propensities: FloatArray
    contexts: FloatArray | None = None

    def __post_init__(self) -> None:
        for name in ("actions", "rewards", "propensities"):
            if getattr(self, name) is None:
                raise ValueError(f"logged data is missing the column {name!r}")
        a = np.asarray(self.actions)
        r = np.asarray(self.rewards, dtype=np.float64)
        p = np.asarray(self.propensities, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"actions must be one-dimensional, got shape {a.shape}")
        n = a.shape[0]
        for name, arr in (("rewards", r), ("propensities", p)):
            if arr.shape != (n,):
                raise ValueError(f"column {name!r} has shape {arr.shape}, expected ({n},) like 'actions'")
        if n and (not np.issubdtype(a.dtype, np.integer) or a.min() < 0):
            raise ValueError("actions must be non-negative integers")
        bad = np.flatnonzero(~np.isfinite(r))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: reward {r[bad[0]]} is not finite")
        bad = np.flatnonzero(~((p > 0) & (p <= 1)))
        if bad.size:
            raise ValueError(f"row {int(bad[0])}: propensity {p[bad[0]]} is outside (0, 1]")
        object.__setattr__(self, "actions", a.astype(np.int64))
        object.__setattr__(self, "rewards", r)
        object.__setattr__(self, "propensities", p)
        if self.contexts is not None:
            X = np.asarray(self.contexts, dtype=np.float64)
            if X.ndim == 1:
                X = X[:, None]
            if X.shape[0] != n:
                raise ValueError(f"contexts have {X.shape[0]} rows, actions {n}")
            object.__setattr__(self, "contexts", X)


@dataclass(frozen=True)
class Estimate:
    """An off-policy estimate with its interval."""

    value: float
    """The estimated value of the evaluation policy."""
    low: float
    """Lower end of the interval."""
    high: float
    """Upper end of the interval."""
    method: str
    """Which estimator (its spec)."""
    parameter: float | None = None
    """The hyperparameter used (the one SLOPE chose, for ``...:slope``); ``None`` if it has none."""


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


def _terms(est: Estimator, x: _Inputs, lam: float) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """``(direct, numer, denom)``: the estimate is ``mean(direct) + sum(numer) / sum(denom)``."""
    zero = np.zeros_like(x.reward)
    name = est.name
    if name == "dm":
        assert x.direct is not None
        return x.direct, zero, None
    if name == "snipw":
        return zero, x.w * x.reward, x.w
    if name == "ipw" or name == "sg-ipw":
        return zero, _shrink(name, x.w, lam) * x.reward, None
    if name == "bipw":
        assert x.w_balanced is not None
        return zero, _shrink(name, x.w_balanced, lam) * x.reward, None
    assert x.direct is not None and x.q_factual is not None
    resid = x.reward - x.q_factual
    if name == "sndr":
        return x.direct, x.w * resid, x.w
    return x.direct, _shrink(name, x.w, lam) * resid, None


def _value(direct: FloatArray, numer: FloatArray, denom: FloatArray | None) -> float:
    n = direct.size
    return float(direct.mean() + (numer.sum() / denom.sum() if denom is not None else numer.sum() / n))


def _influence(direct: FloatArray, numer: FloatArray, denom: FloatArray | None) -> FloatArray:
    """Per-round terms whose mean's CLT interval is the estimator's (delta method for a ratio)."""
    if denom is None:
        return direct + numer
    ratio = numer.sum() / denom.sum()
    return np.asarray(direct + (numer - ratio * denom) / denom.mean())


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
        rounds = _influence(*_terms(est, x, lam))
        # the one-sided Student t bound at 1 - delta is the two-sided interval at 1 - 2 delta
        mean, half = mean_interval(rounds, confidence=1.0 - 2.0 * delta, method="t")
        values.append(float(mean))
        widths.append(float(half))
    return est.grid[slope(values, widths)]


def _policy(action_dist: Any, n: int, A: int, name: str = "action_dist") -> FloatArray:
    pi = np.asarray(action_dist, dtype=np.float64)
    if pi.ndim == 3 and pi.shape[2] == 1:  # OBP's (n, A, 1)
        pi = pi[:, :, 0]
    if pi.shape != (n, A):
        raise ValueError(f"{name} must have shape ({n}, {A}) (rounds, actions), got {pi.shape}")
    # Row sums by a matrix-vector product (one fast pass; a NaN or an infinity makes its sum fail too).
    bad = ~(np.abs(pi @ np.ones(A) - 1.0) <= 1e-6)
    if bad.any() or pi.min() < 0:
        row = int(np.argmax(bad | (pi.min(axis=1) < 0)))
        raise ValueError(f"{name} row {row} is not a probability distribution over the {A} actions")
    return pi


def evaluate(
    data: Any,
    action_dist: Any,
    estimators: Sequence[str | Estimator] = DEFAULT_ESTIMATORS,
    seed: Seed = None,
    *,
    reward_model: Any = None,
    folds: int = 1,
    interval: Literal["clt", "bootstrap"] = "clt",
    confidence: float = 0.95,
    n_bootstrap: int = 1000,
    slope_delta: float = 0.1,
) -> dict[str, Estimate]:
    """Estimate the evaluation policy's value from logged data with each estimator.

    Args:
        data: A :class:`BanditLog` (``synthetic_logged_data`` gives one), a :class:`LoggedBandit`,
            or a mapping with OBP's keys (``action``, ``reward``, ``pscore``, ``context``).
        action_dist: The evaluation policy ``pi_e(a | x_i)`` ``(n, A)`` (OBP's ``(n, A, 1)`` too).
        estimators: Specs of :data:`ESTIMATORS` (``"dm"``, ``"ipw:100"``, ``"switch-dr:slope"``...)
            or :class:`Estimator` objects.
        seed: Seed of the fold split, the balancing classifier's draws and the bootstrap.
        reward_model: ``q_hat`` for the model-based estimators: ``None`` (per-action ridge),
            an ``(n, A)`` array of predictions, or a model with ``fit``/``predict`` (see
            :func:`bellkit.bandits._regression.predict_rewards`).
        folds: Cross-fitting folds for a fitted reward model (1: fit and predict on all rounds).
        interval: ``"clt"`` (normal, delta method for the self-normalised ones) or ``"bootstrap"``
            (percentile, rounds resampled).
        confidence: Coverage of the intervals.
        n_bootstrap: Bootstrap resamples.
        slope_delta: SLOPE's confidence parameter in ``(0, 0.5)``: its widths are one-sided
            Student t bounds at ``1 - slope_delta`` (0.1, OBP 0.5.7's default; 0.5.2 used 0.05).

    Returns:
        ``{spec: Estimate}`` in the order given.

    Raises:
        ValueError: For an unknown spec or bad hyperparameter (naming the allowed forms), a bad
            shape, a policy whose rows are not distributions, or a duplicate spec.
    """
    from bellkit.bandits._regression import balancing_weights, predict_rewards
    from bellkit.seeding import children

    log = BanditLog.from_any(data)
    n, A = log.n_rounds, int(log.n_actions or 0)
    if n < 2:
        raise ValueError(f"off-policy evaluation needs at least 2 logged rounds, got {n}")
    pi = _policy(action_dist, n, A)
    if isinstance(estimators, str):
        estimators = [estimators]
    parsed: dict[str, Estimator] = {}
    for spec in estimators:
        key = spec.strip() if isinstance(spec, str) else _spec_of(spec)
        if key in parsed:
            raise ValueError(f"estimator {key!r} is listed twice")
        parsed[key] = ESTIMATORS.parse(spec) if isinstance(spec, str) else spec
    if not parsed:
        raise ValueError(f"no estimator given; use some of {ESTIMATORS.allowed()}")
    check_number("confidence", confidence, low=0.0, high=1.0, low_open=True, high_open=True)
    check_number("slope_delta", slope_delta, low=0.0, high=0.5, low_open=True, high_open=True)
    if interval not in ("clt", "bootstrap"):
        raise ValueError(f"interval must be 'clt' or 'bootstrap', got {interval!r}")
    n_bootstrap = check_count("n_bootstrap", n_bootstrap)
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
            parts = _terms(est, x, lam)
            value = _value(*parts)
        if not np.isfinite(value):
            raise ValueError(
                f"estimator {key!r} overflowed: the importance weights reach {float(x.w.max()):.3g} "
                f"(the smallest pscore is {float(log.pscore.min()):.3g}), the rewards "
                f"{float(np.abs(log.reward).max()):.3g}; clip the weights (ipw:LAMBDA)"
            )
        if interval == "clt":
            half = _half_width(_influence(*parts), confidence)
            low, high = value - half, value + half
        else:
            low, high = _bootstrap(parts, confidence, n_bootstrap, boot_seed)
        out[key] = Estimate(value, low, high, key, None if p is None else lam)
    return out


def _spec_of(est: Estimator) -> str:
    if not isinstance(est, Estimator):
        raise ValueError(
            f"an estimator must be a spec or an Estimator, got {est!r}; use {ESTIMATORS.allowed()}"
        )
    return est.name if est.parameter is None else f"{est.name}:{est.parameter}"


def _bootstrap(
    parts: tuple[FloatArray, FloatArray, FloatArray | None], confidence: float, reps: int, seed: Seed
) -> tuple[float, float]:
    """Percentile interval of the estimate over rounds resampled with replacement."""
    from bellkit.seeding import make_rng

    direct, numer, denom = parts
    n = direct.size
    rng = make_rng(seed)
    values = np.empty(reps)
    chunk = max(1, 2**22 // n)
    for start in range(0, reps, chunk):
        k = min(chunk, reps - start)
        idx = rng.integers(0, n, size=(k, n))
        d = direct[idx].mean(axis=1)
        num = numer[idx].sum(axis=1)
        den = denom[idx].sum(axis=1) if denom is not None else np.full(k, float(n))
        values[start : start + k] = d + num / den
    tail = (1.0 - confidence) / 2
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)


def relative_error(estimate: float | Estimate, truth: float) -> float:
    """``|estimate - truth| / |truth|``: OBP's relative estimation error.

    Raises:
        ValueError: When the truth is 0.
    """
    if truth == 0:
        raise ValueError("the relative error of an estimate of 0 is undefined")
    value = estimate.value if isinstance(estimate, Estimate) else float(estimate)
    return abs(value - truth) / abs(truth)


# ---------------------------------------------------------------------- the first interface
def _target(log: LoggedBandit, target: Any) -> tuple[FloatArray, FloatArray | None]:
    """Target probabilities of the logged actions, and of every action when given ``(n, k)``."""
    t = np.asarray(target, dtype=np.float64)
    n = log.actions.size
    if t.shape == (n,):
        bad = ~((t >= 0.0) & (t <= 1.0))  # NaN fails both
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"target probability {i} must lie in [0, 1], got {t[i]!r}")
        return t, None
    if t.ndim == 2 and t.shape[0] == n:
        if log.actions.max() >= t.shape[1]:
            raise ValueError(
                f"a logged action is {int(log.actions.max())} but the target has {t.shape[1]} actions"
            )
        t = _policy(t, n, t.shape[1], "target")  # rows are distributions, as evaluate checks
        return t[np.arange(n), log.actions], t
    raise ValueError(f"target probabilities must have shape ({n},) or ({n}, k), got {t.shape}")


def _half_width(terms: FloatArray, confidence: float = 0.95) -> float:
    """Half-width of the normal interval of the mean of ``terms`` (``stats.mean_interval``'s)."""
    from bellkit.stats import mean_interval

    with np.errstate(over="ignore"):  # terms near the largest float: an infinite width, said as such
        return float(mean_interval(terms, confidence=confidence, method="normal")[1])


def _clt(parts: tuple[FloatArray, FloatArray, FloatArray | None], method: str) -> Estimate:
    value = _value(*parts)
    half = _half_width(_influence(*parts))
    return Estimate(value, value - half, value + half, method)


def ips(log: LoggedBandit, target: Any) -> Estimate:
    """Inverse propensity scoring: ``mean(pi(a|x) / mu(a|x) * r)``; unbiased, interval from the CLT.

    The ``ipw`` rule of :func:`evaluate`, taking the target's probabilities of the logged actions.

    References:
        Horvitz and Thompson, JASA 47 (1952); Dudik, Langford and Li, "Doubly robust policy
        evaluation and learning", ICML 2011.
    """
    pi, _ = _target(log, target)
    x = _Inputs(pi / log.propensities, log.rewards, None, None, None)
    return _clt(_terms(Estimator("ipw", float("inf")), x, float("inf")), "ips")


def snips(log: LoggedBandit, target: Any) -> Estimate:
    """Self-normalised IPS: ``sum(w r) / sum(w)``; consistent, bias O(1/n); delta-method interval.

    References:
        Swaminathan and Joachims, "The self-normalized estimator for counterfactual learning",
        NeurIPS 2015.
    """
    pi, _ = _target(log, target)
    x = _Inputs(pi / log.propensities, log.rewards, None, None, None)
    return _clt(_terms(Estimator("snipw"), x, float("inf")), "snips")


def doubly_robust(log: LoggedBandit, target: Any, reward_model: Any) -> Estimate:
    """Doubly robust: ``mean(sum_a pi(a|x) r_hat(x, a) + w (r - r_hat(x, a_i)))``.

    Unbiased when the propensities are right, whatever the reward model; low variance when the
    model is good. The ``dr`` rule of :func:`evaluate` with given predictions.

    Args:
        log: The logged data.
        target: Target probabilities of every action ``(n, k)``.
        reward_model: Predicted reward of every action ``(n, k)``.
    """
    pi_logged, pi_all = _target(log, target)
    if pi_all is None:
        raise ValueError("doubly_robust needs the target's probabilities of every action, shape (n, k)")
    r_hat = np.asarray(reward_model, dtype=np.float64)
    if r_hat.shape != pi_all.shape:
        raise ValueError(f"reward_model must have shape {pi_all.shape}, got {r_hat.shape}")
    n = log.actions.size
    x = _Inputs(
        pi_logged / log.propensities,
        log.rewards,
        (pi_all * r_hat).sum(axis=1),
        r_hat[np.arange(n), log.actions],
        None,
    )
    return _clt(_terms(Estimator("dr", float("inf")), x, float("inf")), "doubly_robust")
