"""bellkit: classic reinforcement learning, correct to the last digit.

The common names are importable from the top level (``bk.FiniteMDP``, ``bk.value_iteration``,
``bk.examples.robot_line()``). Submodules load on first use, so ``import bellkit`` stays fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from bellkit import _cache, _gym_registration
from bellkit._version import __version__

_cache.configure_matplotlib()  # a writable config folder when the home folder is not writable
_gym_registration.install()  # gym.make("bellkit/DeepSea-v0") works once bellkit is imported

_EXPORTS = {
    "FiniteMDP": "bellkit.mdp.model",
    "Solution": "bellkit.planning.solution",
    "evaluate_policy": "bellkit.planning.evaluation",
    "iterative_policy_evaluation": "bellkit.planning.evaluation",
    "inexact_policy_iteration": "bellkit.planning.policy_iteration",
    "value_iteration": "bellkit.planning.value_iteration",
    "gauss_seidel_value_iteration": "bellkit.planning.value_iteration",
    "policy_iteration": "bellkit.planning.policy_iteration",
    "modified_policy_iteration": "bellkit.planning.policy_iteration",
    "linear_programming": "bellkit.planning.linear_programming",
    "relative_value_iteration": "bellkit.planning.average_reward",
    "backward_induction": "bellkit.planning.backward_induction",
    "q_backup": "bellkit.planning.bellman",
    "greedy": "bellkit.planning.bellman",
    "q_learning": "bellkit.tabular.q_learning",
    "sarsa": "bellkit.tabular.q_learning",
    "expected_sarsa": "bellkit.tabular.q_learning",
    "double_q_learning": "bellkit.tabular.q_learning",
    "TabularConfig": "bellkit.tabular.config",
    "Transitions": "bellkit.estimation.transitions",
    "collect": "bellkit.estimation.collect",
    "estimate_mdp": "bellkit.estimation.estimate",
    "DQN": "bellkit.deep",
    "DQNConfig": "bellkit.deep",
}
_SUBMODULES = {
    "examples": "bellkit.mdp.examples",
    "mdp": "bellkit.mdp",
    "planning": "bellkit.planning",
    "tabular": "bellkit.tabular",
    "estimation": "bellkit.estimation",
    "exploration": "bellkit.exploration",
    "bandits": "bellkit.bandits",
    "ope": "bellkit.ope",
    "pomdp": "bellkit.pomdp",
    "experiments": "bellkit.experiments",
    "deep": "bellkit.deep",
    "stats": "bellkit.stats",
    "plot": "bellkit.plot",
}

__all__ = [*sorted(_EXPORTS), *sorted(_SUBMODULES), "__version__"]

if TYPE_CHECKING:
    from bellkit import bandits as bandits
    from bellkit import deep as deep
    from bellkit import estimation as estimation
    from bellkit import experiments as experiments
    from bellkit import exploration as exploration
    from bellkit import ope as ope
    from bellkit import planning as planning
    from bellkit import plot as plot
    from bellkit import pomdp as pomdp
    from bellkit import stats as stats
    from bellkit import tabular as tabular
    from bellkit.deep import DQN as DQN
    from bellkit.deep import DQNConfig as DQNConfig
    from bellkit.estimation import (
        Transitions as Transitions,
    )
    from bellkit.estimation import (
        collect as collect,
    )
    from bellkit.estimation import (
        estimate_mdp as estimate_mdp,
    )
    from bellkit.mdp import examples as examples
    from bellkit.mdp.model import FiniteMDP as FiniteMDP
    from bellkit.planning import (
        Solution as Solution,
    )
    from bellkit.planning import (
        backward_induction as backward_induction,
    )
    from bellkit.planning import (
        evaluate_policy as evaluate_policy,
    )
    from bellkit.planning import (
        gauss_seidel_value_iteration as gauss_seidel_value_iteration,
    )
    from bellkit.planning import (
        greedy as greedy,
    )
    from bellkit.planning import (
        inexact_policy_iteration as inexact_policy_iteration,
    )
    from bellkit.planning import (
        iterative_policy_evaluation as iterative_policy_evaluation,
    )
    from bellkit.planning import (
        linear_programming as linear_programming,
    )
    from bellkit.planning import (
        modified_policy_iteration as modified_policy_iteration,
    )
    from bellkit.planning import (
        policy_iteration as policy_iteration,
    )
    from bellkit.planning import (
        q_backup as q_backup,
    )
    from bellkit.planning import (
        relative_value_iteration as relative_value_iteration,
    )
    from bellkit.planning import (
        value_iteration as value_iteration,
    )
    from bellkit.tabular import (
        TabularConfig as TabularConfig,
    )
    from bellkit.tabular import (
        double_q_learning as double_q_learning,
    )
    from bellkit.tabular import (
        expected_sarsa as expected_sarsa,
    )
    from bellkit.tabular import (
        q_learning as q_learning,
    )
    from bellkit.tabular import (
        sarsa as sarsa,
    )


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(_SUBMODULES[name])
    else:
        raise AttributeError(f"module 'bellkit' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
