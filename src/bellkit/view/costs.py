"""What an explorer request costs, estimated from the request alone before anything is built.

A request is refused (:func:`check_budget`) when its estimate passes :data:`WORK_BUDGET_S` seconds of
one core, :data:`MAX_ANSWER_BYTES` of answer or the memory limit; an iterative planner is given as
many iterations as the budget pays for (:func:`plan_cost`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = [
    "CURVE_POINTS",
    "HISTORY_LIMIT",
    "MAX_ITERATIONS",
    "MAX_PAIRS",
    "MAX_PULLS",
    "PYTHON_STEPS",
    "Cost",
    "RequestError",
    "Size",
    "bandit_cost",
    "check_budget",
    "learn_cost",
    "plan_cost",
    "record_limit",
]

#: At most this many value-iteration iterates ``Q^0, Q^1, ...`` are sent with ``record``.
HISTORY_LIMIT = 500


#: The largest model the explorer plans on (states times actions).
MAX_PAIRS = 20_000


#: Iteration limit of the planners the explorer runs.
MAX_ITERATIONS = 100_000


#: The most pulls a bandit request may simulate (runs x steps x policies).
MAX_PULLS = 20_000_000


class RequestError(ValueError):
    """A bad request: ``field`` names the offending field (``None`` for the body as a whole)."""

    def __init__(self, field: str | None, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class Size:
    """A model's size, known from its name: states, actions and stored transition probabilities."""

    n_states: int
    n_actions: int
    nnz: int
    build_seconds: float = 0.0

    @property
    def pairs(self) -> int:
        """States times actions."""
        return self.n_states * self.n_actions


#: Up to this many steps the explorer runs the Python driver (no compilation wait); the compiled
#: driver gives the same numbers bit for bit.
PYTHON_STEPS = 50_000


#: Curves longer than this are sent as block means of equal windows.
CURVE_POINTS = 1000


#: The most work one request may ask for: seconds of one core of a laptop, estimated from the
#: request alone before anything is built (docs/view.md states it).
WORK_BUDGET_S = 10.0


#: The largest answer one request may produce (JSON bytes, estimated the same way).
MAX_ANSWER_BYTES = 50_000_000


#: The most memory one request's model and planner may take.
MAX_REQUEST_MEMORY = 2_000_000_000


#: Bytes of one number in an answer (JSON text, with its comma).
_NUMBER_BYTES = 20


@dataclass(frozen=True)
class Cost:
    """A request's estimated work: ``seconds`` of one core, ``answer_bytes`` and ``memory_bytes``."""

    seconds: float
    answer_bytes: int
    memory_bytes: int = 0

    def __add__(self, other: Cost) -> Cost:
        return Cost(
            self.seconds + other.seconds,
            self.answer_bytes + other.answer_bytes,
            max(self.memory_bytes, other.memory_bytes),
        )


def _sweep_seconds(size: Size) -> float:
    """One Bellman backup of every pair (numpy sparse products)."""
    return 2e-5 + 1e-8 * size.nnz + 3e-8 * size.pairs


def _solve_seconds(size: Size) -> float:
    """One exact policy evaluation: dense LAPACK up to 2000 states, a sparse LU beyond."""
    S = size.n_states
    return 1e-4 + (2e-10 * S**3 / 3 if S <= 2000 else 1e-6 * size.nnz)


def _evaluation_seconds(size: Size) -> float:
    """Policy iteration's step: an exact evaluation and a sweep."""
    return _solve_seconds(size) + _sweep_seconds(size)


def _partial_seconds(size: Size) -> float:
    """Modified and inexact policy iteration's step: partial evaluations and a sweep."""
    return 5 * _sweep_seconds(size) + _solve_seconds(size) / 5


_WORK_SECONDS: dict[str, Callable[[Size], float]] = {
    "sweep": _sweep_seconds,
    "evaluation": _evaluation_seconds,
    "partial": _partial_seconds,
}
"""Seconds of one iteration, by the work the planner's record says an iteration does."""


def _step_seconds(size: Size, method: str) -> float:
    """One iteration of the planner ``method`` (a code of ``PLANNERS``), by its record's ``work``."""
    from bellkit.planning.registry import PLANNERS

    return _WORK_SECONDS[PLANNERS[method].work](size)


#: Fewer affordable iterations than this and a plan is refused rather than cut short.
MIN_ITERATIONS = 20


def plan_cost(size: Size, method: str, record: bool) -> tuple[Cost, int]:
    """The work of ``/api/plan`` on a model of ``size``, and the iteration limit that keeps it in budget.

    An iterative planner gets as many iterations as :data:`WORK_BUDGET_S` pays for (at most
    :data:`MAX_ITERATIONS`), so its work is bounded by construction and an unfinished plan says
    ``converged: false``; the estimate is the cost of those iterations (at least
    :data:`MIN_ITERATIONS`). Linear programming (HiGHS) is one solve, estimated from the number of
    stored probabilities.
    """
    from bellkit._memory import model_bytes
    from bellkit.planning.registry import PLANNERS

    one_solve = PLANNERS[method].work == "solve"
    memory = model_bytes(size.n_states, size.n_actions, size.nnz) * (20 if one_solve else 2)
    build = size.build_seconds
    if one_solve:
        seconds, limit = 1e-3 + 1e-6 * size.nnz**1.5, MAX_ITERATIONS
    else:
        step = _step_seconds(size, method)
        limit = int(min(MAX_ITERATIONS, max(WORK_BUDGET_S - build, 0.0) // step))
        seconds = max(limit, MIN_ITERATIONS) * step
    numbers = 5 * size.pairs + (record_limit(size) * (size.pairs + 2 * size.n_states) if record else 0)
    return Cost(build + seconds, numbers * _NUMBER_BYTES, memory), max(limit, 1)


def record_limit(size: Size) -> int:
    """How many iterates ``record`` sends: :data:`HISTORY_LIMIT`, fewer where they would not fit the answer.

    Each iterate is ``Q`` and its greedy ``V`` and policy; ``history_complete`` tells the page whether
    the last one sent is the converged plan.
    """
    room = MAX_ANSWER_BYTES // _NUMBER_BYTES - 5 * size.pairs
    return int(max(2, min(HISTORY_LIMIT, room // (size.pairs + 2 * size.n_states))))


def learn_cost(size: Size, steps: int, frames: int, evaluate: bool) -> Cost:
    """The work of ``/api/learn``: the steps, each frame (and its exact evaluation), and Q*."""
    per_step = 4e-6 if steps <= PYTHON_STEPS else 2e-7
    frame = 5e-7 * size.pairs + (_solve_seconds(size) if evaluate else 0.0)
    star = Cost(30 * _step_seconds(size, "pi"), 0) if evaluate else Cost(0.0, 0)
    return star + Cost(
        size.build_seconds + steps * per_step + frames * frame, frames * 4 * size.pairs * _NUMBER_BYTES
    )


#: Seconds per pull of a bandit policy that declares none (``pull_seconds``): a fixed part and a
#: part per arm, measured on one core of this project's machine and rounded up.
_PULL_SECONDS_DEFAULT = (1e-6, 5e-8)


def bandit_cost(k: int, runs: int, steps: int, policies: list[str]) -> Cost:
    """The work of ``/api/bandit``: every policy on ``runs`` x ``steps`` pulls of ``k`` arms.

    A policy whose pulls cost more than most declares it (``KLUCB.pull_seconds``: a root per arm).
    """
    from bellkit.bandits import parse_policy

    seconds = 0.0
    for spec in policies:
        fixed, per_arm = getattr(parse_policy(spec), "pull_seconds", _PULL_SECONDS_DEFAULT)
        seconds += steps * (5e-5 + runs * (fixed + k * per_arm))
    points = min(steps, CURVE_POINTS)
    return Cost(seconds, len(policies) * 3 * points * _NUMBER_BYTES + points * _NUMBER_BYTES)


def check_budget(cost: Cost, field: str, what: str) -> None:
    """Refuse a request whose estimate is over the budget, naming the estimate, the budget and ``field``.

    Raises:
        RequestError: Over :data:`WORK_BUDGET_S`, :data:`MAX_ANSWER_BYTES` or the memory limit.
    """
    from bellkit._memory import available_bytes, fmt_bytes

    if cost.seconds > WORK_BUDGET_S:
        raise RequestError(
            field,
            f"{what} is estimated at {cost.seconds:.3g} s of work; the explorer does at most "
            f"{WORK_BUDGET_S:g} s per request (docs/view.md; the bellkit command line has no such limit)",
        )
    if cost.answer_bytes > MAX_ANSWER_BYTES:
        raise RequestError(
            field,
            f"{what} would answer about {fmt_bytes(cost.answer_bytes)}; the explorer sends at most "
            f"{fmt_bytes(MAX_ANSWER_BYTES)} per request",
        )
    room = min(MAX_REQUEST_MEMORY, available_bytes())
    if cost.memory_bytes > room:
        raise RequestError(
            field,
            f"{what} needs about {fmt_bytes(cost.memory_bytes)} of memory; the explorer allows "
            f"{fmt_bytes(room)} per request",
        )
