"""Exploration in MDPs: certainty equivalence, R-MAX, MBIE, MBIE-EB, UCBVI, PSRL, UCRL2, scored exactly.

``bk.exploration.run(mdp, "mbie", 5000, seeds=100)`` runs an agent from its spec on a known model
(the agent only samples it) and returns its rewards and its exact regret;
``bk.exploration.optimal_total_reward(mdp, steps)`` is the ceiling and
``bk.exploration.steps_to_optimal(result, mdp)`` the first step at which each run's policy was
optimal. See ``docs/exploration.md``.
"""

from bellkit.exploration.agents import AGENTS, Agent, parse_agent
from bellkit.exploration.metrics import steps_to_optimal
from bellkit.exploration.run import ExplorationResult, optimal_gain, optimal_total_reward, policy_gains, run

__all__ = [
    "AGENTS",
    "Agent",
    "ExplorationResult",
    "optimal_gain",
    "optimal_total_reward",
    "parse_agent",
    "policy_gains",
    "run",
    "steps_to_optimal",
]
