"""The POMDP solvers by name, as ``bellkit pomdp solve --method`` takes them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from bellkit._types import Seed
from bellkit.pomdp.bounds import blind, fast_informed_bound, qmdp
from bellkit.pomdp.exact import incremental_pruning
from bellkit.pomdp.hsvi import hsvi
from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.point_based import point_based
from bellkit.pomdp.policy import AlphaVectorPolicy

__all__ = ["SOLVERS", "solve"]

SOLVERS: dict[str, tuple[str, Callable[..., AlphaVectorPolicy]]] = {
    "hsvi": ("heuristic search value iteration (HSVI2: lower and upper bounds to a target gap)", hsvi),
    "ip": ("exact value iteration by incremental pruning (lower and upper bounds)", incremental_pruning),
    "pbvi": ("point-based value iteration at reachable beliefs (a lower bound; FIB's upper)", point_based),
    "fib": ("the fast informed bound (an upper bound)", fast_informed_bound),
    "qmdp": ("QMDP (an upper bound)", qmdp),
    "blind": ("the blind policies (a lower bound)", blind),
}
"""``name -> (description, solver)``."""


def solve(
    pomdp: FinitePOMDP,
    method: str = "ip",
    tol: float | None = None,
    time_limit: float | None = None,
    callback: Callable[[int, float, float, float, int], None] | None = None,
    gap: float | None = None,
    seed: Seed = 0,
) -> AlphaVectorPolicy:
    """Solve ``pomdp`` with the solver named ``method`` (a key of :data:`SOLVERS`).

    ``tol`` is the solver's own (the certified gap of ``ip``, the change at which ``pbvi``,
    ``fib`` and ``qmdp`` stop; ``None``: its default); ``gap`` is ``hsvi``'s target gap at ``b0``;
    ``time_limit`` and ``callback`` are those of ``ip``, ``pbvi`` and ``hsvi``; ``seed`` is
    ``pbvi``'s, of the walks that gather its beliefs (the others draw nothing).

    Raises:
        ValueError: For an unknown method, naming the known ones.
    """
    if method not in SOLVERS:
        raise ValueError(f"unknown POMDP method {method!r}; known: {', '.join(SOLVERS)}")
    solver = SOLVERS[method][1]
    kwargs: dict[str, Any] = {} if tol is None or method in ("blind", "hsvi") else {"tol": tol}
    if method in ("ip", "pbvi", "hsvi"):
        kwargs.update(time_limit=time_limit, callback=callback)
    if method == "hsvi" and gap is not None:
        kwargs["gap"] = gap
    if method == "pbvi":
        kwargs["seed"] = seed
    return solver(pomdp, **kwargs)
