"""Exact planning: evaluation, value and policy iteration and their variants, LP, backward induction."""

from bellkit.choice import greedy
from bellkit.planning.average_reward import relative_value_iteration
from bellkit.planning.backward_induction import backward_induction
from bellkit.planning.bellman import bellman_optimality, q_backup
from bellkit.planning.evaluation import evaluate_policy, iterative_policy_evaluation
from bellkit.planning.linear_programming import linear_programming
from bellkit.planning.policy_iteration import (
    inexact_policy_iteration,
    modified_policy_iteration,
    policy_iteration,
)
from bellkit.planning.sharded import ShardedMDP
from bellkit.planning.solution import Solution
from bellkit.planning.value_iteration import gauss_seidel_value_iteration, value_iteration

__all__ = [
    "ShardedMDP",
    "Solution",
    "backward_induction",
    "bellman_optimality",
    "evaluate_policy",
    "gauss_seidel_value_iteration",
    "greedy",
    "inexact_policy_iteration",
    "iterative_policy_evaluation",
    "linear_programming",
    "modified_policy_iteration",
    "policy_iteration",
    "q_backup",
    "relative_value_iteration",
    "value_iteration",
]
