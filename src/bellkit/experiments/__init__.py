"""Many seeds and configurations: sweeps on a process pool or Ray, a results store, statistics."""

from bellkit.experiments.grid import expand_grid, spawn_seeds
from bellkit.experiments.result import SweepResult
from bellkit.experiments.store import ResultStore, RunRecord
from bellkit.experiments.sweep import sweep
from bellkit.stats import (
    Interval,
    aggregate,
    iqm,
    performance_profile,
    probability_of_improvement,
)

__all__ = [
    "Interval",
    "ResultStore",
    "RunRecord",
    "SweepResult",
    "aggregate",
    "expand_grid",
    "iqm",
    "performance_profile",
    "probability_of_improvement",
    "spawn_seeds",
    "sweep",
]
