"""Learning the model: transitions data, collecting it, Minari, the lecture's estimate of T and R.

Off-policy evaluation of logged episodes is :mod:`bellkit.ope`'s.
"""

import importlib
from typing import Any

from bellkit.estimation.collect import EpsilonGreedyPolicy, collect
from bellkit.estimation.estimate import ModelEstimate, ModelEstimator, estimate_mdp
from bellkit.estimation.transitions import Transitions

__all__ = [
    "EpsilonGreedyPolicy",
    "ModelEstimate",
    "ModelEstimator",
    "Transitions",
    "collect",
    "estimate_mdp",
]


def __getattr__(name: str) -> Any:
    if name == "ope":  # moved to bellkit.ope: each of the old module's names says where it went
        return importlib.import_module("bellkit.estimation.ope")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
