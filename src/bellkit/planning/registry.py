"""The planners by their short names: one table the CLI, sweeps and the tour dispatch through.

Importing it is cheap (the planning modules load when a planner first runs), so the command line
can build its help from it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP
    from bellkit.planning.solution import Solution

__all__ = ["PLANNERS", "Planner", "plan", "planner_code"]


@dataclass(frozen=True)
class Planner:
    """One planner: its short code, the name its :class:`Solution` carries, and what it accepts."""

    code: str
    """Short name (``vi``, ``gs``, ``pi``, ``ipi``, ``mpi``, ``rvi``, ``lp``)."""
    method: str
    """``Solution.method`` of its results."""
    description: str
    """One line for help texts."""
    target: str
    """``module:function`` of the planning function."""
    options: tuple[str, ...]
    """Which of ``tol``, ``max_iterations``, ``record``, ``callback``, ``backend``, ``workers``,
    ``address`` it takes."""
    criteria: tuple[str, ...] = ("discounted",)
    """The optimality criteria it solves (``discounted``, ``average``); the first is its own."""
    work: str = "sweep"
    """What one iteration does, for whoever estimates a run's cost (the explorer): ``sweep`` (a
    backup of every pair), ``evaluation`` (an exact policy evaluation and a sweep), ``partial``
    (partial evaluations and a sweep) or ``solve`` (the whole plan in one solve)."""

    @property
    def function(self) -> Callable[..., Solution]:
        """The planning function (its module is imported on first use)."""
        module, name = self.target.split(":")
        fn: Callable[..., Solution] = getattr(importlib.import_module(module), name)
        return fn


_ITERATIVE = ("tol", "max_iterations", "callback")
_DISTRIBUTED = ("backend", "workers", "address")

PLANNERS: dict[str, Planner] = {
    p.code: p
    for p in (
        Planner(
            "vi", "value_iteration", "value iteration (the lecture's Algorithm 1)",
            "bellkit.planning.value_iteration:value_iteration", (*_ITERATIVE, "record", *_DISTRIBUTED),
        ),
        Planner(
            "gs", "gauss_seidel", "Gauss-Seidel value iteration",
            "bellkit.planning.value_iteration:gauss_seidel_value_iteration", _ITERATIVE,
        ),
        Planner(
            "pi", "policy_iteration", "policy iteration (Howard, exact evaluation)",
            "bellkit.planning.policy_iteration:policy_iteration", ("max_iterations", "callback"),
            ("discounted", "average"), "evaluation",
        ),
        Planner(
            "ipi", "inexact_policy_iteration", "inexact policy iteration (evaluations as accurate as needed)",
            "bellkit.planning.policy_iteration:inexact_policy_iteration", _ITERATIVE, work="partial",
        ),
        Planner(
            "mpi", "modified_policy_iteration", "modified policy iteration",
            "bellkit.planning.policy_iteration:modified_policy_iteration", _ITERATIVE, work="partial",
        ),
        Planner(
            "rvi", "relative_value_iteration", "relative value iteration (average reward)",
            "bellkit.planning.average_reward:relative_value_iteration", _ITERATIVE, ("average",),
        ),
        Planner(
            "lp", "linear_programming", "linear programming (HiGHS)",
            "bellkit.planning.linear_programming:linear_programming", (), work="solve",
        ),
    )
}  # fmt: skip


def plan(mdp: FiniteMDP, method: str = "vi", **options: Any) -> Solution:
    """Solve ``mdp`` with the planner ``method`` (a code of :data:`PLANNERS`).

    Options a planner does not take are dropped (``tol`` means nothing to exact policy iteration);
    ``None`` values leave the planner's default. ``criterion`` (``"discounted"`` or
    ``"average"``; default: the planner's own) must be one the planner solves.

    Raises:
        ValueError: For an unknown method, option name or criterion, or one the method does not solve.
    """
    if method not in PLANNERS:
        raise ValueError(f"unknown planning method {method!r}; known: {', '.join(PLANNERS)}")
    known = {"tol", "max_iterations", "record", "callback", "criterion", "backend", "workers", "address"}
    unknown = set(options) - known
    if unknown:
        raise ValueError(f"unknown planner option(s) {sorted(unknown)}; known: {sorted(known)}")
    planner = PLANNERS[method]
    criterion = options.pop("criterion", None) or planner.criteria[0]
    if criterion not in ("discounted", "average"):
        raise ValueError(f"criterion must be 'discounted' or 'average', got {criterion!r}")
    if criterion not in planner.criteria:
        able = ", ".join(p.code for p in PLANNERS.values() if criterion in p.criteria)
        raise ValueError(
            f"method {method!r} does not solve the {criterion} criterion; methods that do: {able}"
        )
    distributed = {k for k in ("backend", "workers", "address") if options.get(k) not in (None, "auto")}
    if distributed - set(planner.options):
        able = ", ".join(p.code for p in PLANNERS.values() if "backend" in p.options)
        raise ValueError(
            f"method {method!r} runs in this process only; {sorted(distributed)} apply to: {able}"
        )
    kwargs = {k: v for k, v in options.items() if k in planner.options and v is not None}
    if criterion != planner.criteria[0]:
        kwargs["criterion"] = criterion
    return planner.function(mdp, **kwargs)


def planner_code(method: str) -> str:
    """The short code of a ``Solution.method`` (the name itself when it is no planner's)."""
    return next((p.code for p in PLANNERS.values() if p.method == method), method)
