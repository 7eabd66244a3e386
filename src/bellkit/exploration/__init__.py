"""Exploration with guarantees in MDPs: MBIE, MBIE-EB, R-MAX, UCBVI, PSRL, UCRL2, scored exactly.

``bk.exploration.run(mdp, "mbie", 5000, seeds=100)`` runs an agent from its spec on a known model
(the agent only samples it) and returns its rewards and its exact regret;
``bk.exploration.optimal_total_reward(mdp, steps)`` is the ceiling. See ``docs/exploration.md``.
"""

from bellkit.exploration.agents import AGENTS, Agent, parse_agent
from bellkit.exploration.run import ExplorationResult, optimal_gain, optimal_total_reward, run

__all__ = [
    "AGENTS",
    "Agent",
    "ExplorationResult",
    "optimal_gain",
    "optimal_total_reward",
    "parse_agent",
    "run",
]
