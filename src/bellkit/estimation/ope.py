"""Moved to :mod:`bellkit.ope` (:mod:`bellkit.ope.mdp`); this path works until bellkit 0.3.0."""

from bellkit._moved import forward

__getattr__ = forward(
    __name__,
    {
        **dict.fromkeys(
            ("evaluate", "ESTIMATORS", "DEFAULT_ESTIMATORS", "partial_returns"), "bellkit.ope.mdp"
        ),
        **dict.fromkeys(
            ("Episodes", "policy_matrix", "sample_episodes", "true_value"), "bellkit.ope.episodes"
        ),
        "MDPEstimate": "bellkit.ope:Estimate",
    },
)
