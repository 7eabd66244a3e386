"""Off-policy evaluation: a policy's value from data another policy logged, with intervals.

Two kinds of log on one core (:mod:`bellkit.ope.core`: the estimate, per-unit terms, the CLT and
the bootstrap):

- bandit rounds, a :class:`BanditLog` (:mod:`bellkit.ope.bandit`: Open Bandit Pipeline's
  estimators, equal to OBP's on OBP's arrays; :mod:`bellkit.ope.synthetic` makes logs whose truth
  is known; :mod:`bellkit.ope.models` fits the reward models);
- MDP episodes, :class:`~bellkit.Transitions` with episode ids (:mod:`bellkit.ope.mdp`: IS, PDIS,
  DR, WDR, MAGIC, FQE, the model-based estimate; :mod:`bellkit.ope.episodes` samples episodes and
  gives the exact value).

:func:`evaluate` takes either and hands it to its module's ``evaluate``; both take the same
``estimators``, ``interval``, ``confidence``, ``n_bootstrap`` and ``seed``.
"""

from __future__ import annotations

from typing import Any

from bellkit.ope import bandit, core, episodes, mdp, models, synthetic
from bellkit.ope.bandit import slope
from bellkit.ope.core import Estimate, Terms, relative_error
from bellkit.ope.episodes import Episodes, policy_matrix, sample_episodes, true_value
from bellkit.ope.logs import BanditLog
from bellkit.ope.models import RidgeRewardModel
from bellkit.ope.synthetic import (
    SyntheticBanditProblem,
    ipw_learner,
    multiclass_logged_data,
    synthetic_logged_data,
)

__all__ = [
    "BanditLog",
    "Episodes",
    "Estimate",
    "RidgeRewardModel",
    "SyntheticBanditProblem",
    "Terms",
    "bandit",
    "core",
    "episodes",
    "evaluate",
    "ipw_learner",
    "mdp",
    "models",
    "multiclass_logged_data",
    "policy_matrix",
    "relative_error",
    "sample_episodes",
    "slope",
    "synthetic",
    "synthetic_logged_data",
    "true_value",
]


def evaluate(data: Any, policy: Any, *args: Any, **kwargs: Any) -> dict[str, Estimate]:
    """Estimate ``policy``'s value from ``data``, with each estimator and its interval.

    ``data`` a :class:`~bellkit.Transitions` with episode ids: :func:`bellkit.ope.mdp.evaluate`
    (``evaluate(transitions, policy, behavior=None, gamma=0.9, estimators=..., horizon=...)``).
    Otherwise a :class:`BanditLog` or a mapping of OBP's columns: :func:`bellkit.ope.bandit.evaluate`
    (``evaluate(log, action_dist, estimators=..., reward_model=..., folds=...)``). The arguments
    are that function's.
    """
    from bellkit.estimation.transitions import Transitions

    if isinstance(data, Transitions):
        return mdp.evaluate(data, policy, *args, **kwargs)
    return bandit.evaluate(data, policy, *args, **kwargs)
