"""The pure update functions of the Q-learning family, named after the math.

Every learner performs ``Q(s, a) <- (1 - alpha) Q(s, a) + alpha * target`` (the lecture's form of
the update); the algorithms differ only in the target. ``terminated`` means no bootstrap: the
value after a terminal transition is 0. A truncated episode (a time limit) still bootstraps.

The functions live in :mod:`bellkit.tabular.step`, beside the rest of the step both drivers call;
this module names them for readers of the math.
"""

from __future__ import annotations

from bellkit.tabular.step import (
    double_q_target,
    expected_sarsa_target,
    q_learning_target,
    sarsa_target,
    td_update,
)

__all__ = [
    "double_q_target",
    "expected_sarsa_target",
    "q_learning_target",
    "sarsa_target",
    "td_update",
]
