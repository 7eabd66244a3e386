"""Retired in 0.2.0: the comparison is ``bellkit explore`` and ``bellkit.exploration.steps_to_optimal``."""

from bellkit._moved import forward

__getattr__ = forward(
    __name__,
    {"median_interval": "bellkit.stats"},
    {
        "compare_exploration": "run each agent with bellkit.exploration.run(mdp, spec, steps, seeds, seed, "
        "checkpoints=100) ('ce:0.1', 'rmax:20', 'q-learning:0.1') and score it with "
        "bellkit.exploration.steps_to_optimal(result, mdp); bellkit explore does both",
        "ExplorationComparison": "bellkit.exploration.run returns an ExplorationResult per agent",
        "METHODS": "the agents are bellkit.exploration.AGENTS' specs",
    },
)
