"""Partially observable MDPs: the model, the ``.pomdp`` format, beliefs, bounds and exact solvers.

The state is hidden; the agent acts on a belief. :class:`FinitePOMDP` is built on
:class:`~bellkit.mdp.FiniteMDP` (its hidden dynamics), so every planner solves
:meth:`FinitePOMDP.underlying_mdp`.
"""

from bellkit.pomdp.bounds import blind, fast_informed_bound, qmdp
from bellkit.pomdp.exact import incremental_pruning, prune
from bellkit.pomdp.examples import MODELS, NAMED, baby, resolve, tiger
from bellkit.pomdp.fileformat import parse_pomdp, read_pomdp, write_pomdp
from bellkit.pomdp.hsvi import hsvi
from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.point_based import point_based, reachable_beliefs
from bellkit.pomdp.policy import AlphaVectorPolicy
from bellkit.pomdp.simulate import Simulation, simulate
from bellkit.pomdp.solve import SOLVERS, solve
from bellkit.pomdp.testbeds import ROCK_SAMPLES, RockSampleLayout, four_by_three, rock_sample, tag

__all__ = [
    "MODELS",
    "NAMED",
    "ROCK_SAMPLES",
    "SOLVERS",
    "AlphaVectorPolicy",
    "FinitePOMDP",
    "RockSampleLayout",
    "Simulation",
    "baby",
    "blind",
    "fast_informed_bound",
    "four_by_three",
    "hsvi",
    "incremental_pruning",
    "parse_pomdp",
    "point_based",
    "prune",
    "qmdp",
    "reachable_beliefs",
    "read_pomdp",
    "resolve",
    "rock_sample",
    "simulate",
    "solve",
    "tag",
    "tiger",
    "write_pomdp",
]
