"""Estimating ``T`` and ``R`` from experience, with the lecture's Laplace correction.

The lecture (section "Estimating T and R")::

    T_hat(s, a, s') = #(s, a, s') / #(s, a)          R_hat(s, a) = sum(r | s, a) / #(s, a)
    T_hat(s, a, s') = (#(s, a, s') + 1) / (#(s, a) + |S|)     (Laplace correction)

bellkit generalises the correction to a pseudo-count ``lambda`` (``laplace=``):
``T_hat = (#(s,a,s') + lambda) / (#(s,a) + lambda |S|)``. The ``lambda`` term is the same for
every ``s'``, so ``T_hat`` is stored exactly as sparse counts plus a uniform part
(:attr:`FiniteMDP.uniform`): ``#(s,a,s') / (#(s,a) + lambda S)`` explicitly and the mass
``lambda S / (#(s,a) + lambda S)`` spread evenly. No ``S x A x S`` array is ever formed: memory is
12 bytes per distinct observed ``(s, a, s')`` plus 8 bytes per pair, and every planner handles the
uniform part exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from bellkit._types import BoolArray, FloatArray, IntArray
from bellkit.estimation.transitions import Transitions
from bellkit.mdp.model import FiniteMDP
from bellkit.specs import check_count

__all__ = ["ModelEstimate", "ModelEstimator", "estimate_mdp"]

Unvisited = Literal["uniform", "self-loop"]


@dataclass(frozen=True, eq=False)
class ModelEstimate:
    """An estimated model and the counts behind it.

    Attributes:
        mdp: The estimated :class:`FiniteMDP` (sparse counts plus a uniform part when ``laplace > 0``).
        counts: ``#(s, a, s')`` as a ``csr_array`` of shape ``(S*A, S)`` (row ``s*A + a``).
        visits: ``#(s, a)``, shape ``(S, A)``.
        reward_sum: Sum of the rewards observed after each ``(s, a)``, shape ``(S, A)``.
        laplace: The pseudo-count ``lambda`` used.
    """

    mdp: FiniteMDP
    counts: Any
    visits: IntArray
    reward_sum: FloatArray
    laplace: float

    @property
    def visited(self) -> BoolArray:
        """Mask ``(S, A)`` of pairs seen at least once."""
        return np.asarray(self.visits > 0)

    @property
    def n_transitions(self) -> int:
        """Number of transitions the estimate is built from."""
        return int(self.visits.sum())


def estimate_mdp(
    data: Transitions,
    n_states: int,
    n_actions: int,
    gamma: float,
    laplace: float = 1.0,
    unvisited: Unvisited = "uniform",
    default_reward: float = 0.0,
    terminal: Any = "infer",
) -> ModelEstimate:
    """The lecture's estimate of ``T`` and ``R`` from transitions, as a FiniteMDP.

    Args:
        data: The transitions (validated against ``n_states`` and ``n_actions`` first; nothing is
            used if any row is bad).
        n_states: ``|S|``.
        n_actions: ``|A|``.
        gamma: Discount of the estimated model.
        laplace: Pseudo-count ``lambda >= 0``; 1 is the lecture's Laplace correction, 0 the plain
            ratio of counts.
        unvisited: With ``laplace = 0``, what an unvisited pair does: ``"uniform"`` (next state
            uniform over all states, the ``lambda -> 0`` limit of the correction) or
            ``"self-loop"`` (stays put). With ``laplace > 0`` the formula covers them (uniform).
        default_reward: ``R_hat`` of an unvisited pair.
        terminal: ``"infer"`` (states entered with ``terminated=True`` in the data), ``None`` (none),
            or a mask / index list passed to :class:`FiniteMDP`.

    Returns:
        A :class:`ModelEstimate`.

    Raises:
        ValueError: For a bad argument or a row of ``data`` out of range (named).
    """
    estimator = ModelEstimator(n_states, n_actions)
    estimator.update_batch(data)
    return estimator.estimate(
        gamma, laplace=laplace, unvisited=unvisited, default_reward=default_reward, terminal=terminal
    )


class ModelEstimator:
    """The counts ``#(s, a, s')``, ``#(s, a)`` and reward sums, updated online.

    ``update`` adds one transition, ``update_batch`` a :class:`Transitions` batch; ``estimate``
    returns the current :class:`ModelEstimate` at any time.

    Args:
        n_states: ``|S|``.
        n_actions: ``|A|``.
    """

    def __init__(self, n_states: int, n_actions: int) -> None:
        self.n_states, self.n_actions = check_count("n_states", n_states), check_count("n_actions", n_actions)
        self._counts = sp.csr_array((self.n_states * self.n_actions, self.n_states), dtype=np.int64)
        self._pending: tuple[list[int], list[int]] = ([], [])
        self.visits = np.zeros((self.n_states, self.n_actions), dtype=np.int64)
        self.reward_sum = np.zeros((self.n_states, self.n_actions))
        self.ends_episode = np.zeros(self.n_states, dtype=bool)

    def update(self, s: int, a: int, r: float, s_next: int, terminated: bool = False) -> None:
        """Count one transition.

        Raises:
            ValueError: If an index is out of range or the reward is not finite.
        """
        S, A = self.n_states, self.n_actions
        for name, v, limit in (("s", s, S), ("a", a, A), ("s_next", s_next, S)):
            if not isinstance(v, (int, np.integer)) or not 0 <= v < limit:
                raise ValueError(f"{name} = {v!r} is not an index in 0..{limit - 1}")
        if not np.isfinite(r):
            raise ValueError(f"reward r = {r} is not finite")
        self._pending[0].append(int(s) * A + int(a))
        self._pending[1].append(int(s_next))
        self.visits[s, a] += 1
        self.reward_sum[s, a] += float(r)
        if terminated:
            self.ends_episode[s_next] = True

    def update_batch(self, data: Transitions) -> None:
        """Count a batch (validated first: a bad row leaves the counts unchanged)."""
        data.validate(self.n_states, self.n_actions)
        S, A = self.n_states, self.n_actions
        rows = data.s * A + data.a
        self._add(rows, data.s_next)
        self.visits += np.bincount(rows, minlength=S * A).reshape(S, A)
        self.reward_sum += np.bincount(rows, weights=data.r, minlength=S * A).reshape(S, A)
        self.ends_episode[data.s_next[data.terminated]] = True

    @property
    def counts(self) -> Any:
        """``#(s, a, s')`` as a ``csr_array`` ``(S*A, S)``."""
        if self._pending[0]:
            rows, cols = (np.asarray(x, dtype=np.int64) for x in self._pending)
            self._pending = ([], [])
            self._add(rows, cols)
        return self._counts

    def _add(self, rows: IntArray, cols: IntArray) -> None:
        shape = (self.n_states * self.n_actions, self.n_states)
        batch = sp.coo_array((np.ones(rows.size, dtype=np.int64), (rows, cols)), shape=shape).tocsr()
        self._counts = sp.csr_array(self._counts + batch)

    def estimate(
        self,
        gamma: float,
        laplace: float = 1.0,
        unvisited: Unvisited = "uniform",
        default_reward: float = 0.0,
        terminal: Any = "infer",
    ) -> ModelEstimate:
        """The current estimate; arguments as :func:`estimate_mdp`."""
        if not (np.isfinite(laplace) and laplace >= 0):
            raise ValueError(f"laplace must be a finite number >= 0, got {laplace!r}")
        if unvisited not in ("uniform", "self-loop"):
            raise ValueError(f"unvisited must be 'uniform' or 'self-loop', got {unvisited!r}")
        if not np.isfinite(default_reward):
            raise ValueError(f"default_reward must be finite, got {default_reward!r}")
        S, A = self.n_states, self.n_actions
        counts = self.counts
        n = self.visits.ravel().astype(np.float64)
        denom = n + laplace * S
        seen = n > 0
        # Explicit part: #(s,a,s') / (#(s,a) + lambda S); uniform part: lambda S / (#(s,a) + lambda S).
        scale = np.divide(1.0, denom, out=np.zeros_like(denom), where=denom > 0)
        explicit = sp.csr_array(sp.diags_array(scale) @ counts.astype(np.float64))
        uniform = np.divide(laplace * S, denom, out=np.zeros_like(denom), where=denom > 0)
        if laplace == 0 and not seen.all():
            rows = np.flatnonzero(~seen)
            if unvisited == "uniform":
                uniform[rows] = 1.0
            else:
                loops = sp.csr_array((np.ones(rows.size), (rows, rows // A)), shape=(S * A, S))
                explicit = sp.csr_array(explicit + loops)
        R = np.where(self.visits > 0, self.reward_sum / np.maximum(self.visits, 1), default_reward)
        if isinstance(terminal, str):
            if terminal != "infer":
                raise ValueError(f"terminal must be 'infer', None, a mask or indices, got {terminal!r}")
            terminal = self.ends_episode.copy()
        mdp = FiniteMDP(explicit, R, gamma, terminal=terminal, uniform=uniform if uniform.any() else None)
        return ModelEstimate(mdp, counts.copy(), self.visits.copy(), self.reward_sum.copy(), float(laplace))
