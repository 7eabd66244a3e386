"""Tabular learners: Q-learning (the lecture's Algorithm 2), SARSA, Expected SARSA, Double Q.

Importing the package does not load numba: the step's rules (:mod:`bellkit.tabular.step`) load
when a learner first runs.
"""

from bellkit.tabular.config import TabularConfig
from bellkit.tabular.exploration import UCB, EpsilonGreedy, Softmax
from bellkit.tabular.io import QTable, load_q_table, save_q_table
from bellkit.tabular.q_learning import (
    TabularResult,
    double_q_learning,
    expected_sarsa,
    learn,
    q_learning,
    sarsa,
)
from bellkit.tabular.schedules import Constant, Exponential, Linear, parse_schedule
from bellkit.tabular.step_sizes import ConstantStep, CountStep

__all__ = [
    "UCB",
    "Constant",
    "ConstantStep",
    "CountStep",
    "EpsilonGreedy",
    "Exponential",
    "Linear",
    "QTable",
    "Softmax",
    "TabularConfig",
    "TabularResult",
    "double_q_learning",
    "expected_sarsa",
    "learn",
    "load_q_table",
    "parse_schedule",
    "q_learning",
    "sarsa",
    "save_q_table",
]
