"""k-armed bandits: problems, explore/exploit policies, vectorised simulation, off-policy evaluation."""

from bellkit.bandits import ope
from bellkit.bandits._regression import RidgeRewardModel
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
from bellkit.bandits.ope import BanditLog, Estimate, LoggedBandit, doubly_robust, ips, relative_error, snips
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
from bellkit.bandits.synthetic import (
    SyntheticBanditProblem,
    ipw_learner,
    multiclass_logged_data,
    synthetic_logged_data,
)

__all__ = [
    "EXP3",
    "KLUCB",
    "POLICIES",
    "UCB1",
    "BanditLog",
    "BanditResult",
    "BernoulliBandit",
    "DiscountedUCB",
    "EpsilonGreedy",
    "EpsilonGreedyRegressor",
    "Estimate",
    "FullInformationRidge",
    "GaussianBandit",
    "GradientBandit",
    "LinUCB",
    "LinearPayoff",
    "LinearThompson",
    "LoggedBandit",
    "PerState",
    "RidgeRewardModel",
    "SupervisedBandit",
    "SyntheticBanditProblem",
    "TabularContextual",
    "Testbed",
    "ThompsonSampling",
    "digits_bandit",
    "doubly_robust",
    "ips",
    "ipw_learner",
    "lai_robbins_constant",
    "multiclass_logged_data",
    "ope",
    "parse_contextual_policy",
    "parse_policy",
    "relative_error",
    "run_contextual",
    "simulate",
    "snips",
    "synthetic_logged_data",
]
