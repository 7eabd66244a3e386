"""Learning the model: transitions data, collecting it, the lecture's estimate of T and R, and OPE."""

from bellkit.estimation import ope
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
    "ope",
]
