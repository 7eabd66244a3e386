"""Logged bandit data with a known truth: OBP's synthetic protocol and the multi-class reduction.

:class:`SyntheticBanditProblem` follows Open Bandit Pipeline's ``SyntheticBanditDataset`` with its
``logistic_reward_function``:

- contexts ``x ~ N(0, I_d)``;
- ``q(x, a) = sigmoid(x~' M a~ + theta_x' x~ + theta_a' a~)`` with ``x~ = [1, x]``,
  ``a~ = [1, one_hot(a)]`` and every coefficient ``U(-1, 1)``, drawn once per problem;
- binary rewards ``r ~ Bernoulli(q(x, a))``;
- the logging policy ``softmax(beta q(x, .))`` (``beta < 0`` prefers the worse actions).

One difference, on purpose: OBP shifts the logits by ``mean / std`` of each batch (its z-score line
lacks parentheses), so its reward function moves slightly from batch to batch; here it is fixed,
so the truth is the same function for every sample.

:func:`multiclass_logged_data` is OBP's ``MultiClassToBanditReduction``: a labelled dataset, reward
1 for the right label, a logging policy that mixes a weak classifier's argmax with uniform, and an
evaluation policy from a stronger one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from bellkit._extras import import_extra
from bellkit._types import FloatArray, IntArray, Seed
from bellkit.choice import sample_rows
from bellkit.ope.logs import BanditLog
from bellkit.seeding import children, make_rng
from bellkit.specs import check_count, check_number

__all__ = [
    "SyntheticBanditProblem",
    "ipw_learner",
    "multiclass_logged_data",
    "softmax",
    "synthetic_logged_data",
]


def softmax(logits: FloatArray, axis: int = -1) -> FloatArray:
    """``exp(z) / sum exp(z)`` along ``axis``, shifted by the maximum for stability."""
    z = logits - logits.max(axis=axis, keepdims=True)
    e = np.exp(z)
    return np.asarray(e / e.sum(axis=axis, keepdims=True))


@dataclass(frozen=True, eq=False)
class SyntheticBanditProblem:
    """OBP's synthetic contextual bandit: a fixed logistic reward model and a softmax logger.

    Attributes:
        n_actions: ``A >= 2``.
        dim_context: ``d >= 1``.
        beta: Inverse temperature of the logging policy ``softmax(beta q(x, .))``.
        seed: Seed of the coefficients.
    """

    n_actions: int
    dim_context: int = 5
    beta: float = 1.0
    seed: Seed = None

    def __post_init__(self) -> None:
        A = check_count("n_actions", self.n_actions, low=2)
        d = check_count("dim_context", self.dim_context)
        check_number("beta", self.beta, finite=True)
        rng = make_rng(children(self.seed, 1)[0])
        object.__setattr__(self, "_theta_x", rng.uniform(-1, 1, size=d + 1))
        object.__setattr__(self, "_theta_a", rng.uniform(-1, 1, size=A + 1))
        object.__setattr__(self, "_M", rng.uniform(-1, 1, size=(d + 1, A + 1)))

    def expected_reward(self, context: FloatArray) -> FloatArray:
        """``q(x, a)`` for every row and action ``(n, A)``."""
        A = self.n_actions
        x = np.hstack([np.ones((context.shape[0], 1)), context])
        a = np.hstack([np.ones((A, 1)), np.eye(A)])
        theta_x: FloatArray = self._theta_x  # type: ignore[attr-defined]
        theta_a: FloatArray = self._theta_a  # type: ignore[attr-defined]
        M: FloatArray = self._M  # type: ignore[attr-defined]
        logits = x @ M @ a.T + (x @ theta_x)[:, None] + (a @ theta_a)[None, :]
        return np.asarray(1.0 / (1.0 + np.exp(-logits)))

    def sample(self, n_rounds: int, seed: Seed = None) -> BanditLog:
        """``n_rounds`` logged rounds: contexts, the logger's actions, rewards and the truth.

        Raises:
            ValueError: For ``n_rounds < 1``.
        """
        n = check_count("n_rounds", n_rounds)
        rng = make_rng(seed)
        context = rng.standard_normal((n, self.dim_context))
        q = self.expected_reward(context)
        pi_b = softmax(self.beta * q)
        action = sample_rows(pi_b, rng)
        reward = (rng.random(n) < q[np.arange(n), action]).astype(np.float64)
        return BanditLog(action, reward, pi_b[np.arange(n), action], context, self.n_actions, pi_b, q)


def synthetic_logged_data(
    n_rounds: int, n_actions: int, dim_context: int = 5, beta: float = 1.0, seed: Seed = None
) -> BanditLog:
    """Logged data from a :class:`SyntheticBanditProblem`; the problem and the draws from ``seed``.

    Returns:
        A :class:`BanditLog` with ``context``, ``action``, ``reward``, ``pscore``, ``action_dist``
        (the logging policy ``(n, A)``) and ``expected_reward`` (``(n, A)``, the truth).
    """
    problem_seed, draw_seed = children(seed, 2)
    return SyntheticBanditProblem(n_actions, dim_context, beta, problem_seed).sample(n_rounds, draw_seed)


def ipw_learner(train: BanditLog, context: FloatArray, tau: float = 1.0, C: float = 100.0) -> FloatArray:
    """OBP's ``IPWLearner``: an evaluation policy learned from logged data, ``(m, A)``.

    A multinomial logistic regression predicts the logged action from the context with sample
    weights ``r / pscore`` (learning to imitate the actions that paid, corrected for how often the
    logger chose them); the policy is ``softmax(P(a | x) / tau)`` of its class probabilities, as
    OBP's ``predict_proba``. Needs scikit-learn (``bellkit[datasets]``).

    Args:
        train: Logged data to learn from (rewards >= 0).
        context: Contexts to give the policy's probabilities for ``(m, d)``.
        tau: Softmax temperature ``> 0``.
        C: Inverse L2 strength of the logistic regression (OBP's example: 100).
    """
    LogisticRegression = import_extra("sklearn.linear_model", "ipw_learner").LogisticRegression
    check_number("tau", tau, low=0.0, low_open=True)
    if train.context is None:
        raise ValueError("ipw_learner needs contexts")
    if train.reward.min() < 0:
        raise ValueError("ipw_learner needs non-negative rewards")
    A = int(train.n_actions or 0)
    keep = train.reward > 0
    clf = LogisticRegression(C=C, max_iter=10000, random_state=12345)
    clf.fit(train.context[keep], train.action[keep], sample_weight=(train.reward / train.pscore)[keep])
    proba = np.zeros((context.shape[0], A))
    proba[:, clf.classes_] = clf.predict_proba(context)
    return softmax(proba / tau)


def multiclass_logged_data(
    X: Any,
    y: Any,
    alpha_b: float = 0.8,
    alpha_e: float = 0.9,
    eval_size: float = 0.7,
    seed: Seed = None,
) -> tuple[BanditLog, FloatArray, float]:
    """A labelled dataset as logged bandit data (OBP's ``MultiClassToBanditReduction``).

    The rows are split: a logistic regression fitted on the first ``1 - eval_size`` part gives
    the logging policy ``alpha_b * one_hot(argmax) + (1 - alpha_b) / A`` (on its first half of
    features only, so it is weak, as OBP's example makes it by its choice of classifier) and the
    evaluation policy ``alpha_e * one_hot(argmax) + (1 - alpha_e) / A`` (on every feature); the
    log is the remaining rows, action drawn from the logger, reward 1 when it is the label.

    Returns:
        ``(log, action_dist, truth)``: the log (``expected_reward`` = the label's one-hot), the
        evaluation policy on its rows, and its exact value on them.
    """
    LogisticRegression = import_extra("sklearn.linear_model", "multiclass_logged_data").LogisticRegression
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y)
    if X.ndim != 2 or y.shape != (X.shape[0],):
        raise ValueError(f"need X (n, d) and y (n,); got {X.shape} and {y.shape}")
    for name, value in (("alpha_b", alpha_b), ("alpha_e", alpha_e)):
        check_number(name, value, low=0.0, high=1.0)
    check_number("eval_size", eval_size, low=0.0, high=1.0, low_open=True, high_open=True)
    classes, labels = np.unique(y, return_inverse=True)
    A = classes.size
    rng = make_rng(seed)
    order = rng.permutation(X.shape[0])
    n_train = round((1 - eval_size) * X.shape[0])
    tr, ev = order[:n_train], order[n_train:]
    half = max(1, X.shape[1] // 2)
    weak = LogisticRegression(max_iter=2000).fit(X[tr, :half], labels[tr])
    strong = LogisticRegression(max_iter=2000).fit(X[tr], labels[tr])

    def mix(pred: IntArray, alpha: float) -> FloatArray:
        return alpha * np.eye(A)[pred] + (1 - alpha) / A

    pi_b = mix(weak.predict(X[ev, :half]), alpha_b)
    pi_e = mix(strong.predict(X[ev]), alpha_e)
    action = sample_rows(pi_b, rng)
    truth_q = np.eye(A)[labels[ev]]
    n = ev.size
    reward = truth_q[np.arange(n), action]
    log = BanditLog(action, reward, pi_b[np.arange(n), action], X[ev], A, pi_b, truth_q)
    return log, pi_e, log.truth(pi_e)
