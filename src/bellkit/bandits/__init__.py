"""k-armed bandits and contextual bandits: problems, explore/exploit policies, vectorised simulation.

Off-policy evaluation of logged rounds is :mod:`bellkit.ope`'s.
"""

import importlib
from typing import Any

from bellkit._moved import forward
from bellkit.bandits.contextual import (
    EpsilonGreedyRegressor,
    FullInformationRidge,
    LinearPayoff,
    LinearThompson,
    LinUCB,
    PerState,
    SupervisedBandit,
    TabularContextual,
    digits_bandit,
    parse_contextual_policy,
    run_contextual,
)
from bellkit.bandits.policies import (
    EXP3,
    KLUCB,
    POLICIES,
    UCB1,
    DiscountedUCB,
    EpsilonGreedy,
    GradientBandit,
    ThompsonSampling,
    parse_policy,
)
from bellkit.bandits.problems import BernoulliBandit, GaussianBandit, Testbed
from bellkit.bandits.simulate import BanditResult, lai_robbins_constant, simulate

__all__ = [
    "EXP3",
    "KLUCB",
    "POLICIES",
    "UCB1",
    "BanditResult",
    "BernoulliBandit",
    "DiscountedUCB",
    "EpsilonGreedy",
    "EpsilonGreedyRegressor",
    "FullInformationRidge",
    "GaussianBandit",
    "GradientBandit",
    "LinUCB",
    "LinearPayoff",
    "LinearThompson",
    "PerState",
    "SupervisedBandit",
    "TabularContextual",
    "Testbed",
    "ThompsonSampling",
    "digits_bandit",
    "lai_robbins_constant",
    "parse_contextual_policy",
    "parse_policy",
    "run_contextual",
    "simulate",
]

_MOVED = dict.fromkeys(
    (
        "BanditLog",
        "Estimate",
        "RidgeRewardModel",
        "SyntheticBanditProblem",
        "ipw_learner",
        "multiclass_logged_data",
        "relative_error",
        "synthetic_logged_data",
    ),
    "bellkit.ope",
)
_forward = forward(__name__, _MOVED, importlib.import_module("bellkit.bandits.ope")._RETIRED, stacklevel=3)


def __getattr__(name: str) -> Any:
    if name == "ope":  # the old module: each of its names says where it went
        return importlib.import_module("bellkit.bandits.ope")
    return _forward(name)
