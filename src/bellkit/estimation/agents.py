"""Retired in 0.2.0: certainty equivalence and R-MAX are exploration agents (``ce``, ``rmax:M``)."""

from bellkit._moved import forward

_RUN = "bellkit.exploration.run(mdp, {spec}, steps, seeds, seed, checkpoints=100)"
_STEPS = "bellkit.exploration.steps_to_optimal(result, mdp)"

__getattr__ = forward(
    __name__,
    {},
    {
        "certainty_equivalence": f"use {_RUN.format(spec=repr('ce:EPS:LAPLACE'))} and {_STEPS}",
        "rmax": f"use {_RUN.format(spec=repr('rmax:M'))} and {_STEPS}",
        "rmax_values": "R-MAX's plan is the exploration kernels' (bellkit.exploration.kernels.plan)",
        "optimistic_model": "R-MAX's plan is the exploration kernels' (bellkit.exploration.kernels.plan)",
        "ModelBasedResult": "bellkit.exploration.run returns an ExplorationResult",
    },
)
