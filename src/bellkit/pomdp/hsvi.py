"""Heuristic search value iteration with both bounds (HSVI2: Smith and Simmons 2004, 2005).

Two bounds on ``V*`` are kept and only ever tightened:

* below, alpha-vectors (from the blind policies), each added by an exact point backup at a
  belief the search met, so each is a policy tree's value;
* above, the fast informed bound's value at the corners and a set of points ``(b_i, v_i)``, read by
  the *sawtooth* interpolation ``V(b) = min_i c.b + phi_i (v_i - c.b_i)``, ``phi_i = min_{s: b_i(s)
  > 0} b(s) / b_i(s)`` (``c`` the corners' values; convexity of ``V*`` makes it an upper bound),
  each point's value a Bellman backup of the upper bound.

A trial walks from ``b0`` taking the action best for the upper bound and the observation whose
successor's excess gap ``P(o | b, a) (width(b') - eps gamma^-(t+1))`` is largest, until the gap at a
belief is below ``eps gamma^-t``; both bounds are then backed up along the path, deepest first.
The solver stops when ``upper - lower`` at ``b0`` is at most the target gap, or at the time budget;
the gap it reports is the one its two certificates prove.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from bellkit._types import FloatArray
from bellkit.pomdp._kernels import sawtooth, upper_q
from bellkit.pomdp.bounds import Backups, blind, fast_informed_bound
from bellkit.pomdp.exact import prune
from bellkit.pomdp.model import FinitePOMDP
from bellkit.pomdp.policy import AlphaVectorPolicy
from bellkit.specs import check_count, check_number

__all__ = ["hsvi"]


class _Upper:
    """The sawtooth upper bound: corner values and points ``(b_i, v_i)``, each point by its support."""

    def __init__(self, corners: FloatArray) -> None:
        self.corners = corners
        self.indptr = np.zeros(1, dtype=np.int64)
        self.indices = np.zeros(0, dtype=np.int64)
        self.data = np.zeros(0)
        self.excess = np.zeros(0)  # v_i - c . b_i <= 0: each point lies below the corners' plane

    def __call__(self, B: FloatArray) -> FloatArray:
        """The bound at each row of ``B`` ``(m, S)``."""
        base = B @ self.corners
        if self.excess.size == 0:
            return np.asarray(base)
        return np.asarray(sawtooth(B, base, self.indptr, self.indices, self.data, self.excess))

    def add(self, b: FloatArray, v: float) -> None:
        """Record ``V(b) <= v`` where it tightens the bound."""
        if v < float(self(b[None])[0]) - 1e-12:
            support = np.flatnonzero(b > 0)
            self.indices = np.concatenate([self.indices, support])
            self.data = np.concatenate([self.data, b[support]])
            self.indptr = np.append(self.indptr, self.indices.size)
            self.excess = np.append(self.excess, v - float(b @ self.corners))


class _Model(Backups):
    """The backups, and the upper bound's action values at a belief."""

    def upper_q(self, b: FloatArray, upper: _Upper) -> FloatArray:
        """``Q_upper(b, a)`` for every action (compiled: :func:`bellkit.pomdp._kernels.upper_q`)."""
        return np.asarray(
            upper_q(
                b, self.n_actions, self.indptr, self.indices, self.data, self.Z, self.R, self.gamma,
                upper.corners, upper.indptr, upper.indices, upper.data, upper.excess,
            )
        )  # fmt: skip

    def lower_backup(self, b: FloatArray, Gamma: FloatArray) -> tuple[FloatArray, int]:
        """The exact point backup of the vectors ``Gamma`` at ``b``: a vector and its action."""
        vectors, actions = self.at(b, Gamma)
        return vectors[0], int(actions[0])


def hsvi(
    pomdp: FinitePOMDP,
    gap: float = 1e-3,
    time_limit: float | None = 60.0,
    max_trials: int = 100_000,
    callback: Callable[[int, float, float, float, int], None] | None = None,
) -> AlphaVectorPolicy:
    """HSVI2 to a proven ``upper - lower <= gap`` at ``b0``, or until the time budget.

    Args:
        pomdp: The model (``gamma < 1``).
        gap: The target gap at the initial belief.
        time_limit: Seconds at most (checked between trials); ``None``: no limit.
        max_trials: Trials at most.
        callback: Called after each trial with ``(trial, seconds, lower, upper, vectors)``, the
            rows of SARSOP's log.

    Returns:
        The lower bound's vectors, with ``lower`` and ``upper`` the two bounds at ``b0`` (both proven).
    """
    check_number("gap", gap, low=0.0, low_open=True, finite=True, allowed="a positive number")
    check_count("max_trials", max_trials)
    start = time.perf_counter()
    deadline = math.inf if time_limit is None else start + check_number("time_limit", time_limit, low=0.0)
    floor = blind(pomdp)
    model = _Model(pomdp)
    upper = _Upper(fast_informed_bound(pomdp).vectors.max(axis=0))
    Gamma, acts = floor.vectors.copy(), floor.actions.copy()
    b0, g = pomdp.initial, pomdp.gamma
    span = float(upper(b0[None])[0] - (Gamma @ b0).max())
    max_depth = max(1, math.ceil(math.log(gap * (1 - g) / max(span, gap)) / math.log(g))) if g > 0 else 1

    def lower_at(b: FloatArray) -> float:
        return float((Gamma @ b).max())

    log: list[tuple[float, ...]] = []
    trials, converged = 0, False
    while trials < max_trials:
        lo, hi = lower_at(b0), float(upper(b0[None])[0])
        if hi - lo <= gap:
            converged = True
            break
        if time.perf_counter() > deadline:
            break
        trials += 1
        path: list[FloatArray] = []
        b, t = b0, 0
        while t < max_depth:
            width = float(upper(b[None])[0]) - lower_at(b)
            if width <= gap * g ** (-t):
                break
            path.append(b)
            a = int(np.argmax(model.upper_q(b, upper)))
            p, nxt = model.successors(b, a)
            excess = p * (upper(nxt) - (nxt @ Gamma.T).max(axis=1) - gap * g ** (-(t + 1)))
            excess[p == 0] = -np.inf
            b, t = nxt[int(np.argmax(excess))], t + 1
        for b in reversed(path):  # deepest first
            vec, a = model.lower_backup(b, Gamma)
            if b @ vec > lower_at(b) + 1e-12:
                Gamma, acts = np.vstack([Gamma, vec]), np.append(acts, a)
            upper.add(b, float(model.upper_q(b, upper).max()))
        if trials % 10 == 0:
            keep = prune(Gamma, pointwise=True)  # HSVI2's pruning: no program to solve
            Gamma, acts = Gamma[keep], acts[keep]
        lo, hi = lower_at(b0), float(upper(b0[None])[0])
        seconds = time.perf_counter() - start
        log.append((float(trials), seconds, lo, hi, float(len(Gamma))))
        if callback is not None:
            callback(trials, seconds, lo, hi, len(Gamma))
    keep = prune(Gamma, pointwise=True)  # HSVI2's pruning: no program to solve
    Gamma, acts = Gamma[keep], acts[keep]
    lo, hi = lower_at(b0), float(upper(b0[None])[0])
    return AlphaVectorPolicy(
        Gamma, acts, "hsvi", lower=lo, upper=hi, iterations=trials, converged=converged, log=tuple(log)
    )
