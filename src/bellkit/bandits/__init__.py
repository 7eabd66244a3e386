"""k-armed bandits: problems, explore/exploit policies, and vectorised simulation with regret."""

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
from bellkit.bandits.ope import LoggedBandit, doubly_robust, ips, snips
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
    "LoggedBandit",
    "PerState",
    "SupervisedBandit",
    "TabularContextual",
    "Testbed",
    "ThompsonSampling",
    "digits_bandit",
    "doubly_robust",
    "ips",
    "lai_robbins_constant",
    "parse_contextual_policy",
    "parse_policy",
    "run_contextual",
    "simulate",
    "snips",
]
