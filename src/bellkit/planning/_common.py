"""What the planners share: the final certified backup, the stopping test, argument checks.

One internal module, so that no planner imports another's private helpers.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, ParamSpec, TypeVar

import numpy as np

from bellkit._types import FloatArray
from bellkit.choice import greedy
from bellkit.mdp.display import Layout, layout_of
from bellkit.mdp.model import FiniteMDP
from bellkit.planning.bellman import q_backup, state_values
from bellkit.planning.checks import DIVERGENCE_CHECKS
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


#: One step of a planner: ``V -> (V_next, d)``, where ``d = V_next - V`` (as the step computes it).
Step = Callable[[FloatArray], tuple[FloatArray, FloatArray]]


@dataclass(frozen=True)
class Iterates:
    """Where a certified value-iteration loop stopped (:func:`certified_iteration`).

    Attributes:
        V: The last iterate ``V_t``.
        bound: The stopping test's bound on ``||V_t + shift - V*||_inf``.
        shift: MacQueen's constant shift (0 under the sup-norm rule).
        iterations: Steps taken.
        converged: Whether ``bound <= tol``.
        residuals: The residual of each step.
        rule: The stopping rule that fired: ``span``, ``sup`` or ``max-iterations``.
    """

    V: FloatArray
    bound: float
    shift: float
    iterations: int
    converged: bool
    residuals: list[float]
    rule: str

    def certified(self, terminal: np.ndarray) -> FloatArray:
        """``V_t + shift``, with ``V*(terminal) = 0`` exactly: the values the bound is about."""
        return np.where(terminal, 0.0, self.V + self.shift) if self.shift else self.V


def certified_iteration(
    step: Step,
    V: FloatArray,
    gamma: float,
    tol: float,
    max_iterations: int,
    stopping: Stopping,
    callback: Callable[[int, float], None] | None,
    *,
    between: Callable[[FloatArray, FloatArray], FloatArray] | None = None,
    diverging: Callable[[FloatArray, int], None] | None = None,
) -> Iterates:
    """The one loop of every planner that iterates a Bellman operator towards ``V*``, with its certificate.

    Each step ``V_next, d = step(V)`` is tested by :func:`stopping_test` (the sup-norm rule, or
    MacQueen's span rule with its shift) until the bound is at most ``tol``. Between steps,
    ``between(V_next, d)`` may move the iterate on (modified policy iteration's partial evaluation,
    inexact policy iteration's solve); the test of the next step holds for any ``V``. At
    ``gamma = 1``, ``diverging(V, t)`` runs at the steps :data:`DIVERGENCE_CHECKS` names.

    Returns:
        The :class:`Iterates`; :func:`finish` (or :func:`certified_solution` where the rows live
        elsewhere) makes the Solution from ``Iterates.certified``.
    """
    residuals: list[float] = []
    bound, shift, converged, t = np.inf, 0.0, False, 0
    for t in range(1, max_iterations + 1):
        V_next, d = step(V)
        residual, bound, shift = stopping_test(d, gamma, stopping)
        residuals.append(residual)
        V = V_next
        if callback is not None:
            callback(t, residual)
        if bound <= tol:
            converged = True
            break
        if diverging is not None and gamma >= 1 and t in DIVERGENCE_CHECKS:
            diverging(V, t)
        if between is not None:
            V = between(V, d)
    rule = ("span" if stopping == "span" and gamma < 1 else "sup") if converged else "max-iterations"
    return Iterates(V, bound, shift, t, converged, residuals, rule)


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
    return certified_solution(mdp.gamma, mdp.terminal, Q, *args, layout=layout_of(mdp))


def finish_iterates(
    mdp: FiniteMDP, it: Iterates, method: str, history: list[FloatArray] | None = None
) -> Solution:
    """:func:`finish` of where :func:`certified_iteration` stopped."""
    V_cert = it.certified(mdp.terminal)
    return finish(mdp, V_cert, it.bound, it.iterations, it.converged, it.residuals, it.rule, method, history)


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
    layout: Layout | None = None,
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
        layout=layout,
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
