"""Point-based value iteration: exact backups at a set of reachable beliefs (Pineau, Gordon and Thrun 2003).

The beliefs are gathered as Perseus does (Spaan and Vlassis 2005): random walks from ``b0``,
each step a uniformly random action and the observation drawn from the model. At a belief ``b``
the backup is exact:

``alpha_b = max_a [R_a + gamma sum_o argmax_{alpha in Gamma} b . (M_ao alpha)]``, ``M_ao[s, s']
= T(s'|s, a) Z(o|s', a)``,

and each such vector is the value of a policy tree, so from the blind vectors every ``Gamma`` stays
below ``V*``: ``lower = max_alpha alpha . b0`` is proven. The upper bound is the fast informed
bound's, so ``upper - lower`` is a gap both ends of which are certificates.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.pomdp.bounds import Backups, blind, dynamics, fast_informed_bound
from bellkit.pomdp.exact import prune
from bellkit.pomdp.model import FinitePOMDP, check_belief
from bellkit.pomdp.policy import AlphaVectorPolicy
from bellkit.seeding import make_rng
from bellkit.specs import check_count, check_number

__all__ = ["point_based", "reachable_beliefs"]


def reachable_beliefs(pomdp: FinitePOMDP, n: int = 500, depth: int = 30, seed: Seed = None) -> FloatArray:
    """``n`` beliefs met on random walks from ``b0`` (Perseus's belief set): ``(n, S)``, ``b0`` first.

    Each walk restarts from ``b0`` after ``depth`` steps or at a terminal state.
    """
    n = check_count("n", n)
    depth = check_count("depth", depth)
    rng = make_rng(seed)
    Ts, _ = dynamics(pomdp)
    out = [pomdp.initial]
    b, s, steps = pomdp.initial, int(rng.choice(pomdp.n_states, p=pomdp.initial)), 0
    while len(out) < n:
        if steps >= depth or pomdp.terminal[s]:
            b, s, steps = pomdp.initial, int(rng.choice(pomdp.n_states, p=pomdp.initial)), 0
        a = int(rng.integers(pomdp.n_actions))
        s = int(rng.choice(pomdp.n_states, p=Ts[a][s] / Ts[a][s].sum())) if Ts[a][s].sum() > 0 else s
        o = int(rng.choice(pomdp.n_observations, p=pomdp.Z[a, s]))
        b = pomdp.belief_update(b, a, o)
        out.append(b)
        steps += 1
    return np.array(out)


def point_based(
    pomdp: FinitePOMDP,
    beliefs: FloatArray | None = None,
    n_beliefs: int = 500,
    tol: float = 1e-6,
    max_iterations: int = 1000,
    time_limit: float | None = None,
    seed: Seed = None,
    callback: Callable[[int, float, float, float, int], None] | None = None,
) -> AlphaVectorPolicy:
    """Point-based value iteration at ``beliefs`` (default :func:`reachable_beliefs`), from the blind vectors.

    Args:
        pomdp: The model (``gamma < 1``).
        beliefs: The belief points ``(n, S)``; ``None``: ``n_beliefs`` gathered from ``b0``.
        n_beliefs: How many to gather when ``beliefs`` is ``None``.
        tol: Stop when the value rises by no more than this in an iteration at any point and
            any corner (a belief certain of one state).
        max_iterations: Iterations at most.
        time_limit: Seconds at most (checked between iterations).
        seed: Seed of the belief walks.
        callback: Called after each iteration with ``(iteration, seconds, lower, upper, vectors)``.

    Returns:
        The vectors (each the best at some point), ``lower`` their value at ``b0`` (proven),
        ``upper`` the fast informed bound's at ``b0``.
    """
    check_number("tol", tol, low=0.0, low_open=True, finite=True, allowed="a positive number")
    check_count("max_iterations", max_iterations)
    start = time.perf_counter()
    floor = blind(pomdp)
    upper = fast_informed_bound(pomdp).upper
    if beliefs is None:
        B = reachable_beliefs(pomdp, n_beliefs, seed=seed)
    else:
        given = np.atleast_2d(np.asarray(beliefs, dtype=np.float64))
        if given.ndim != 2 or given.shape[1] != pomdp.n_states:
            raise ValueError(
                f"beliefs must be rows of {pomdp.n_states} probabilities, got shape {given.shape}"
            )
        B = np.array([check_belief(b, pomdp.n_states) for b in given])  # each row named if it is not one
    backups = Backups(pomdp)
    Gamma, acts = floor.vectors, floor.actions
    values, corners = (B @ Gamma.T).max(axis=1), Gamma.max(axis=0)
    log: list[tuple[float, ...]] = []
    converged, it = False, 0
    while it < max_iterations:
        it += 1
        cand, cand_acts = backups.at(B, Gamma)
        # Each new vector's successors are vectors of this Gamma; keeping them (but those whose
        # surface the others cover) keeps V_Gamma <= H V_Gamma at every belief, so acting greedily
        # on the vectors earns at least V_Gamma(b0): the proven lower bound is what the policy earns.
        # A backup as good as the old vectors at its point may be better elsewhere: it is kept
        # unless the others cover it, so improvements that take several steps can build up.
        better = np.einsum("ns,ns->n", B, cand) >= values - 1e-12
        Gamma, acts = np.vstack([Gamma, cand[better]]), np.concatenate([acts, cand_acts[better]])
        keep = prune(Gamma)
        Gamma, acts = Gamma[keep], acts[keep]
        new_values, new_corners = (B @ Gamma.T).max(axis=1), Gamma.max(axis=0)
        # the rise at the points and at the corners (the surface away from the points)
        change = max(float((new_values - values).max()), float((new_corners - corners).max()))
        values, corners = new_values, new_corners
        lower = float((Gamma @ pomdp.initial).max())
        seconds = time.perf_counter() - start
        log.append((float(it), seconds, lower, upper, float(len(Gamma))))
        if callback is not None:
            callback(it, seconds, lower, upper, len(Gamma))
        if change <= tol:
            converged = True
            break
        if time_limit is not None and seconds >= time_limit:
            break
    lower = float((Gamma @ pomdp.initial).max())
    return AlphaVectorPolicy(
        Gamma, acts, "pbvi", lower=lower, upper=upper, iterations=it, converged=converged, log=tuple(log)
    )
