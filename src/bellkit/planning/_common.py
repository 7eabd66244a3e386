"""What the planners share: the final certified backup, the stopping test, argument checks.

One internal module, so that no planner imports another's private helpers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal, ParamSpec, TypeVar

import numpy as np

from bellkit._types import FloatArray
from bellkit.choice import greedy
from bellkit.mdp.model import FiniteMDP
from bellkit.planning.bellman import q_backup, state_values
from bellkit.planning.solution import Solution
from bellkit.specs import check_count, check_number

Stopping = Literal["span", "sup"]

_P = ParamSpec("_P")
_T = TypeVar("_T")

#: The planners that take a ShardedMDP (rows on Ray workers); every other planner needs a FiniteMDP.
SHARDED_PLANNERS = ("value_iteration (backend='ray')",)


def finite_mdp_only(planner: Callable[_P, _T]) -> Callable[_P, _T]:
    """The planner, refusing by name a first argument that is not a FiniteMDP.

    A ShardedMDP is told which planners take one.
    """

    @functools.wraps(planner)
    def checked(*args: _P.args, **kwargs: _P.kwargs) -> _T:
        mdp: Any = args[0] if args else kwargs.get("mdp")
        if not isinstance(mdp, FiniteMDP):
            kind = type(mdp).__name__
            hint = (
                f"; a ShardedMDP is planned by {', '.join(SHARDED_PLANNERS)} only"
                if kind == "ShardedMDP"
                else ""
            )
            raise TypeError(f"{planner.__name__} takes a FiniteMDP, got {kind}{hint}")
        return planner(*args, **kwargs)

    return checked


#: Sparse models with at least this many stored probabilities use the compiled sweep by default.
COMPILED_MIN_NNZ = 200_000


def finish(
    mdp: FiniteMDP,
    V_cert: FloatArray,
    bound: float,
    iterations: int,
    converged: bool,
    residuals: list[float],
    rule: str,
    method: str,
    history: list[FloatArray] | None,
) -> Solution:
    """One last backup of certified values ``V_cert`` (``||V_cert - V*|| <= bound``) into a Solution."""
    Q = q_backup(mdp, V_cert)
    args = (V_cert, bound, iterations, converged, residuals, rule, method, history)
    return certified_solution(mdp.gamma, mdp.terminal, Q, *args)


def certified_solution(
    gamma: float,
    terminal: np.ndarray,
    Q: FloatArray,
    V_cert: FloatArray,
    bound: float,
    iterations: int,
    converged: bool,
    residuals: list[float],
    rule: str,
    method: str,
    history: list[FloatArray] | None,
) -> Solution:
    """The Solution from ``Q = R + gamma T V_cert`` (computed wherever the rows live)."""
    V = state_values(Q)
    if gamma < 1:
        c = gamma / (1 - gamma)
        gap = V - V_cert
        floor = rounding_floor(V, gamma)
        error_bound = max(gamma * bound, floor) if converged else float("nan")
        policy_gap = max(c * float(gap.max() - gap.min()), floor)
    else:
        error_bound = policy_gap = float("nan")
    return Solution(
        V=V,
        Q=Q,
        policy=greedy(Q),
        iterations=iterations,
        converged=converged,
        residuals=np.asarray(residuals, dtype=np.float64),
        stopping_rule=rule,
        method=method,
        error_bound=error_bound,
        policy_gap_bound=policy_gap,
        history=np.stack(history) if history is not None else None,
    )


def rounding_floor(V: FloatArray, gamma: float) -> float:
    """The smallest bound on ``||V - V*||`` that floating point can guarantee for values ``V``.

    A backup's computed residual carries a rounding error of a few ulps of ``||V||_inf``, and the
    bound divides it by ``1 - gamma``; so no certificate is below ``16 eps max(||V||_inf, 1) / (1 - gamma)``
    (never exactly 0).
    """
    scale = max(float(np.abs(V).max(initial=0.0)), 1.0)
    return 16 * float(np.finfo(np.float64).eps) * scale / max(1.0 - gamma, np.finfo(np.float64).eps)


def stopping_test(d: FloatArray, gamma: float, stopping: Stopping) -> tuple[float, float, float]:
    """``(residual, bound on ||V_next + shift - V*||, shift)`` for the change ``d`` of one sweep."""
    if gamma >= 1:
        r = float(np.abs(d).max())
        return r, r, 0.0
    c = gamma / (1 - gamma)
    hi, lo = float(d.max()), float(d.min())
    if stopping == "span":
        return hi - lo, c * (hi - lo) / 2, c * (hi + lo) / 2
    r = max(hi, -lo)
    return r, c * r, 0.0


def uniform_or_empty(mdp: FiniteMDP) -> FloatArray:
    """The model's uniform row weights for the kernels (an empty array when it has none)."""
    return np.zeros(0) if mdp.uniform is None else np.ascontiguousarray(mdp.uniform)


def check_args(tol: float, max_iterations: int, stopping: str) -> None:
    """Refuse a non-positive ``tol``, a non-integer ``max_iterations`` or an unknown stopping rule."""
    check_number("tol", tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    check_count("max_iterations", max_iterations)
    if stopping not in ("span", "sup"):
        raise ValueError(f"stopping must be 'span' or 'sup', got {stopping!r}")
