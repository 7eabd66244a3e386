"""The models behind model-based off-policy estimators: reward regression and balancing weights.

- :class:`RidgeRewardModel`: ``q_hat(x, a) = theta_a . [1, x]``, one ridge regression per action
  in closed form (the default of DM, DR and their family; fast at 10^6 rounds).
- :func:`predict_rewards`: any model with ``fit``/``predict`` (scikit-learn's included, fitted on
  ``[context, one_hot(action)]`` as Open Bandit Pipeline's ``RegressionModel`` does), with K-fold
  cross-fitting.
- :func:`balancing_weights`: the density ratio ``pi_e(a|x) / pi_b(a|x)`` estimated by a classifier
  that tells ``(x, a ~ pi_e)`` from the logged ``(x, a)`` (Sondhi, Arbour and Dimmery 2020).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.choice import sample_rows
from bellkit.seeding import make_rng
from bellkit.specs import check_count, check_number

__all__ = ["RidgeRewardModel", "balancing_weights", "predict_rewards"]


def _design(context: FloatArray | None, n: int) -> FloatArray:
    """``[1, x]`` for every round (just ``[1]`` without contexts)."""
    ones = np.ones((n, 1))
    return ones if context is None else np.hstack([ones, context])


@dataclass(frozen=True)
class RidgeRewardModel:
    """One ridge regression per action on ``[1, x]``: ``theta_a = (X_a'X_a + alpha I)^-1 X_a'r_a``.

    The intercept is penalised like the rest, so an action never taken predicts 0.
    """

    alpha: float = 1.0
    """Ridge penalty ``> 0``."""

    def __post_init__(self) -> None:
        check_number("ridge alpha", self.alpha, low=0.0, low_open=True)

    def fit_predict(
        self,
        context: FloatArray | None,
        action: IntArray,
        reward: FloatArray,
        n_actions: int,
        predict_context: FloatArray | None,
        n_predict: int,
    ) -> FloatArray:
        """Fit on the logged rounds and predict every action's reward on others ``(m, A)``."""
        X = _design(context, action.size)
        d = X.shape[1]
        # The normal equations of every action at once: (A, d, d) and (A, d).
        gram = np.zeros((n_actions, d, d))
        _gram(gram, X, action)
        rhs = np.zeros((n_actions, d))
        for j in range(d):
            rhs[:, j] = np.bincount(action, weights=X[:, j] * reward, minlength=n_actions)
        theta = np.linalg.solve(gram + self.alpha * np.eye(d), rhs[:, :, None])[:, :, 0]
        return np.asarray(_design(predict_context, n_predict) @ theta.T)


def _gram(gram: FloatArray, X: FloatArray, action: IntArray) -> None:
    """``sum_i x_i x_i'`` per action by bincount, column pair by column pair (large n)."""
    d = X.shape[1]
    A = gram.shape[0]
    for j in range(d):
        for k in range(j, d):
            gram[:, j, k] = gram[:, k, j] = np.bincount(action, weights=X[:, j] * X[:, k], minlength=A)


def _folds(n: int, folds: int, seed: Seed) -> list[IntArray]:
    """``folds`` disjoint index sets covering ``0..n-1``, in a random order from ``seed``."""
    order = make_rng(seed).permutation(n)
    return [np.sort(part) for part in np.array_split(order, folds)]


def predict_rewards(
    model: Any,
    context: FloatArray | None,
    action: IntArray,
    reward: FloatArray,
    n_actions: int,
    folds: int = 1,
    seed: Seed = None,
) -> FloatArray:
    """``q_hat(x_i, a)`` for every logged round and action ``(n, A)``, cross-fitted over ``folds``.

    Args:
        model: ``None`` (a :class:`RidgeRewardModel`), a :class:`RidgeRewardModel`, or any object
            with ``fit(X, y)`` and ``predict(X)`` (or ``predict_proba(X)``, whose class-1 column is
            used for 0/1 rewards) on ``X = [context, one_hot(action)]``; it is copied per fold
            (``sklearn.base.clone`` when scikit-learn is there), never fitted in place.
        context: Contexts ``(n, d)`` or ``None``.
        action: Logged actions ``(n,)``.
        reward: Logged rewards ``(n,)``.
        n_actions: ``A``.
        folds: 1 fits on every round and predicts on the same rounds; ``K > 1`` predicts each fold
            from a model fitted on the other ``K - 1`` (cross-fitting).
        seed: Seed of the fold split.

    Raises:
        ValueError: For ``folds`` outside ``1..n`` or a model without ``fit`` and ``predict``.
    """
    n = action.size
    folds = check_count("folds", folds)
    if folds > n:
        raise ValueError(f"folds = {folds} is more than the {n} logged rounds")
    if model is None:
        model = RidgeRewardModel()
    if not isinstance(model, RidgeRewardModel) and not (
        hasattr(model, "fit") and (hasattr(model, "predict") or hasattr(model, "predict_proba"))
    ):
        raise ValueError(
            f"reward_model {model!r} has no fit/predict; pass None (ridge), an (n, A) array, "
            "or an object with fit(X, y) and predict(X)"
        )
    out = np.zeros((n, n_actions))
    parts = [np.arange(n)] if folds == 1 else _folds(n, folds, seed)
    for part in parts:
        train = np.arange(n) if folds == 1 else np.setdiff1d(np.arange(n), part, assume_unique=True)
        ctx = None if context is None else context[train]
        pctx = None if context is None else context[part]
        if isinstance(model, RidgeRewardModel):
            out[part] = model.fit_predict(ctx, action[train], reward[train], n_actions, pctx, part.size)
        else:
            out[part] = _fit_predict_external(
                model, ctx, action[train], reward[train], n_actions, pctx, part.size
            )
    return out


def _one_hot(action: IntArray, n_actions: int) -> FloatArray:
    return np.eye(n_actions)[action]


def _fit_predict_external(
    model: Any,
    context: FloatArray | None,
    action: IntArray,
    reward: FloatArray,
    n_actions: int,
    predict_context: FloatArray | None,
    n_predict: int,
) -> FloatArray:
    try:
        from sklearn.base import clone

        fresh = clone(model)
    except (ImportError, TypeError):
        fresh = copy.deepcopy(model)
    ctx = np.zeros((action.size, 0)) if context is None else context
    fresh.fit(np.hstack([ctx, _one_hot(action, n_actions)]), reward)
    pctx = np.zeros((n_predict, 0)) if predict_context is None else predict_context
    out = np.zeros((n_predict, n_actions))
    for a in range(n_actions):
        X = np.hstack([pctx, np.tile(_one_hot(np.array([a]), n_actions), (n_predict, 1))])
        if hasattr(fresh, "predict_proba"):
            proba = np.asarray(fresh.predict_proba(X))
            classes = list(getattr(fresh, "classes_", range(proba.shape[1])))
            out[:, a] = proba[:, classes.index(1)] if 1 in classes else 0.0
        else:
            out[:, a] = np.asarray(fresh.predict(X), dtype=np.float64).reshape(-1)
    if not np.isfinite(out).all():
        raise ValueError("the reward model predicted a non-finite reward")
    return out


def _features(context: FloatArray | None, action: IntArray, n_actions: int) -> Any:
    """The sparse design ``one_hot(a) (x) [1, x]``: one linear logit per action."""
    import scipy.sparse as sp

    X = _design(context, action.size)
    n, d = X.shape
    cols = action[:, None] * d + np.arange(d)[None, :]
    rows = np.repeat(np.arange(n), d)
    return sp.csr_array((X.reshape(-1), (rows, cols.reshape(-1))), shape=(n, n_actions * d))


def balancing_weights(
    context: FloatArray | None,
    action: IntArray,
    action_dist: FloatArray,
    seed: Seed = None,
    penalty: float = 1.0,
) -> FloatArray:
    """Estimated importance weights ``w_hat(x_i, a_i)`` by probabilistic classification.

    Each logged round gives a sample labelled 0, ``(x_i, a_i)``, and one labelled 1, ``(x_i, a'_i)``
    with ``a'_i ~ pi_e(. | x_i)``; a logistic regression with one linear logit per action (L2
    ``penalty``, L-BFGS) estimates ``P(1 | x, a)``, and ``w_hat = P / (1 - P)`` at the logged pairs
    (the classes are equally large). Needs no logging propensities.

    References:
        Sondhi, Arbour and Dimmery, "Balanced off-policy evaluation in general action spaces",
        AISTATS 2020.
    """
    from scipy.optimize import minimize

    n, A = action_dist.shape
    rng = make_rng(seed)
    drawn = sample_rows(action_dist, rng)
    ctx = None if context is None else np.vstack([context, context])
    Phi = _features(ctx, np.concatenate([action, drawn]), A)
    y = np.concatenate([np.zeros(n), np.ones(n)])

    def loss(theta: FloatArray) -> tuple[float, FloatArray]:
        z = Phi @ theta
        # log(1 + e^z) - y z, stably; its gradient is (sigmoid(z) - y).
        value = float(np.sum(np.logaddexp(0.0, z) - y * z)) / (2 * n) + 0.5 * penalty * theta @ theta / (
            2 * n
        )
        grad = Phi.T @ (1.0 / (1.0 + np.exp(-z)) - y) / (2 * n) + penalty * theta / (2 * n)
        return value, grad

    res = minimize(loss, np.zeros(Phi.shape[1]), jac=True, method="L-BFGS-B")
    z = _features(context, action, A) @ res.x
    return np.asarray(np.exp(np.clip(z, -50.0, 50.0)))
