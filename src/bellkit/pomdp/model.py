"""The finite partially observable MDP ``(S, A, O, T, Z, R, gamma)``, on :class:`~bellkit.mdp.FiniteMDP`.

The state is hidden: after action ``a`` the system moves to ``s' ~ T[s, a, :]`` and the agent sees
``o ~ Z[a, s', :]`` (Kaelbling, Littman and Cassandra 1998). What it knows is a *belief*, a
distribution over states, updated by Bayes' rule:

``b'(s') = Z[a, s', o] sum_s b(s) T[s, a, s'] / P(o | b, a)``.

``T``, ``R``, ``gamma``, the initial belief and the labels are a :class:`FiniteMDP`'s (validated
the same way, dense or sparse), so every planner solves :meth:`FinitePOMDP.underlying_mdp`.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray
from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.validation import ROW_SUM_TOLERANCE, check_labels

__all__ = ["FinitePOMDP", "check_belief"]

POMDP_FORMAT = "bellkit.FinitePOMDP"
POMDP_FORMAT_VERSION = 1


class FinitePOMDP:
    """A finite POMDP, validated on construction and immutable after.

    Args:
        T: Transition probabilities, as :class:`FiniteMDP` takes them: dense ``(S, A, S)`` or
            sparse ``(S*A, S)``.
        Z: Observation probabilities ``Z[a, s', o] = P(o | s', a)``, shape ``(A, S, O)``.
        R: Expected immediate reward ``R[s, a]`` ``(S, A)`` (a reward ``R(s, a, s', o)`` is reduced
            to this expectation by the builders and the ``.pomdp`` reader).
        gamma: Discount factor in ``[0, 1]``.
        initial: The initial belief ``(S,)`` (``None``: uniform over the non-terminal states).
        states: State labels.
        actions: Action labels.
        observations: Observation labels.
        terminal: Terminal states (worth 0 once entered), as :class:`FiniteMDP` takes them.

    Raises:
        ValueError: If a part is malformed; the message names the row, entry or value.
    """

    __slots__ = ("_Ta", "_Z", "_mdp", "_observations")
    _mdp: FiniteMDP
    _Z: FloatArray
    _Ta: tuple[Any, ...]
    _observations: tuple[Hashable, ...] | None

    def __init__(
        self,
        T: Any,
        Z: Any,
        R: Any,
        gamma: float,
        initial: Any = None,
        *,
        states: Sequence[Hashable] | None = None,
        actions: Sequence[Hashable] | None = None,
        observations: Sequence[Hashable] | None = None,
        terminal: Any = None,
    ) -> None:
        mdp = T if isinstance(T, FiniteMDP) else FiniteMDP(
            T, R, gamma, states=states, actions=actions, terminal=terminal, initial=initial
        )  # fmt: skip
        object.__setattr__(self, "_mdp", mdp)
        Z_arr = _check_Z(Z, mdp.n_actions, mdp.n_states)
        object.__setattr__(self, "_Z", Z_arr)
        object.__setattr__(self, "_observations", check_labels(observations, Z_arr.shape[2], "observations"))
        object.__setattr__(self, "_Ta", _per_action(mdp))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"FinitePOMDP is immutable; cannot set {name!r}")

    @classmethod
    def from_mdp(cls, mdp: FiniteMDP, Z: Any, observations: Sequence[Hashable] | None = None) -> FinitePOMDP:
        """The POMDP whose hidden dynamics are ``mdp`` and whose observations are ``Z``."""
        return cls(mdp, Z, None, mdp.gamma, observations=observations)

    # ------------------------------------------------------------------ the parts
    @property
    def T(self) -> Any:
        """Transition probabilities, as the underlying :class:`FiniteMDP` stores them."""
        return self._mdp.T

    @property
    def Z(self) -> FloatArray:
        """Observation probabilities ``Z[a, s', o]``, shape ``(A, S, O)``."""
        return self._Z

    @property
    def R(self) -> FloatArray:
        """Expected immediate reward ``R[s, a]``."""
        return self._mdp.R

    @property
    def gamma(self) -> float:
        """Discount factor."""
        return self._mdp.gamma

    @property
    def initial(self) -> FloatArray:
        """The initial belief ``b0``."""
        return self._mdp.initial

    @property
    def terminal(self) -> np.ndarray:
        """Terminal states, a boolean mask ``(S,)``."""
        return self._mdp.terminal

    @property
    def n_states(self) -> int:
        """``|S|``."""
        return self._mdp.n_states

    @property
    def n_actions(self) -> int:
        """``|A|``."""
        return self._mdp.n_actions

    @property
    def n_observations(self) -> int:
        """``|O|``."""
        return int(self._Z.shape[2])

    @property
    def states(self) -> tuple[Hashable, ...]:
        """State labels (indices when none were given)."""
        return self._mdp.states

    @property
    def actions(self) -> tuple[Hashable, ...]:
        """Action labels (indices when none were given)."""
        return self._mdp.actions

    @property
    def observations(self) -> tuple[Hashable, ...]:
        """Observation labels (indices when none were given)."""
        return self._observations if self._observations is not None else tuple(range(self.n_observations))

    def underlying_mdp(self) -> FiniteMDP:
        """The fully observed MDP ``(S, A, T, R, gamma)``, which every planner solves."""
        return self._mdp

    def transition(self, a: int) -> Any:
        """``T[:, a, :]`` as an ``(S, S)`` matrix (dense, or CSR for a sparse model)."""
        return self._Ta[self._action(a)]

    def replace(self, **changes: Any) -> FinitePOMDP:
        """A copy with some parts replaced (``gamma``, ``initial``, ``Z``, ...), validated again."""
        mdp_keys = {"T", "R", "gamma", "initial", "states", "actions", "terminal"}
        mdp = self._mdp.replace(**{k: v for k, v in changes.items() if k in mdp_keys})
        Z = changes.get("Z", self._Z)
        return FinitePOMDP(
            mdp, Z, None, mdp.gamma, observations=changes.get("observations", self._observations)
        )

    # ------------------------------------------------------------------ beliefs
    def observation_probabilities(self, belief: Any, a: int) -> FloatArray:
        """``P(o | b, a) = sum_s' Z[a, s', o] sum_s b(s) T[s, a, s']`` for every ``o`` ``(O,)``."""
        b = check_belief(belief, self.n_states)
        a = self._action(a)
        return np.asarray(self._predict(b, a) @ self._Z[a])

    def belief_update(self, belief: Any, a: int, o: int) -> FloatArray:
        """Bayes' rule: the belief after action ``a`` and observation ``o`` from ``belief``.

        Raises:
            ValueError: If ``o`` cannot be observed after ``a`` from ``belief`` (probability 0),
                naming both, or if ``belief`` is not a distribution over the states.
        """
        b = check_belief(belief, self.n_states)
        a = self._action(a)
        o = self._observation(o)
        joint = self._predict(b, a) * self._Z[a, :, o]
        total = float(joint.sum())
        if total <= 0.0:
            raise ValueError(
                f"observation {self.observations[o]!r} (index {o}) is impossible after action "
                f"{self.actions[a]!r} from this belief: P(o | b, a) = 0"
            )
        return np.asarray(joint / total)

    def _predict(self, b: FloatArray, a: int) -> FloatArray:
        """``sum_s b(s) T[s, a, :]``."""
        return np.asarray(self._Ta[a].T @ b)

    def _action(self, a: Any) -> int:
        return _index(a, self.n_actions, self._mdp._actions, "action")

    def _observation(self, o: Any) -> int:
        return _index(o, self.n_observations, self._observations, "observation")

    # ------------------------------------------------------------------ files and views
    def save(self, path: str | Path) -> None:
        """Write the model to ``.npz`` (no pickle): the underlying model's fields and ``Z``."""
        from bellkit.mdp.io import labels_array, model_arrays, write_npz

        arrays = model_arrays(self._mdp)
        arrays.update(format=np.array(POMDP_FORMAT), version=np.array(POMDP_FORMAT_VERSION), Z=self._Z)
        if self._observations is not None:
            arrays["observations"] = labels_array("observations", self._observations)
        write_npz(path, arrays)

    @classmethod
    def load(cls, path: str | Path) -> FinitePOMDP:
        """Read a model written by :meth:`save`; never executes code from the file."""
        from bellkit.mdp.io import model_from_arrays, read_labels, read_npz

        data = read_npz(path, POMDP_FORMAT, POMDP_FORMAT_VERSION)
        if "Z" not in data:
            raise ValueError(f"{path}: missing field 'Z' in the saved FinitePOMDP")
        mdp = model_from_arrays(data, path)
        return cls(mdp, data["Z"], None, mdp.gamma, observations=read_labels(data, "observations", path))

    def __repr__(self) -> str:
        storage = "sparse" if self._mdp.is_sparse else "dense"
        return (
            f"FinitePOMDP(states={self.n_states}, actions={self.n_actions}, "
            f"observations={self.n_observations}, gamma={self.gamma:g}, {storage})"
        )

    def _repr_html_(self) -> str:
        from bellkit._display import card

        return card(
            "FinitePOMDP",
            [
                ("states", f"{self.n_states:,}"),
                ("actions", f"{self.n_actions:,}"),
                ("observations", f"{self.n_observations:,}"),
                ("gamma", f"{self.gamma:g}"),
                ("storage", "sparse" if self._mdp.is_sparse else "dense"),
            ],
        )


def check_belief(belief: Any, n_states: int) -> FloatArray:
    """``belief`` as a float vector of ``n_states`` probabilities summing to 1 (within the model tolerance).

    Raises:
        ValueError: Naming the shape, the negative or non-finite entry, or the sum.
    """
    b = np.asarray(belief, dtype=np.float64)
    if b.shape != (n_states,):
        raise ValueError(f"a belief must have shape ({n_states},), got {b.shape}")
    bad = np.flatnonzero(~np.isfinite(b) | (b < 0))
    if bad.size:
        raise ValueError(f"belief[{int(bad[0])}] is {b[bad[0]]}; a belief's entries are probabilities")
    total = float(b.sum())
    if abs(total - 1.0) > ROW_SUM_TOLERANCE:
        raise ValueError(f"a belief must sum to 1, this one sums to {total!r}")
    return b


def _check_Z(Z: Any, A: int, S: int) -> FloatArray:
    from bellkit.mdp.validation import frozen

    try:
        arr = np.array(Z, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"Z must be an array of numbers: {exc}") from None
    if arr.ndim != 3 or arr.shape[:2] != (A, S) or arr.shape[2] == 0:
        raise ValueError(f"Z must have shape (A, S, O) = ({A}, {S}, O >= 1), got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr) | (arr < 0) | (arr > 1))
    if bad.size:
        a, s, o = (int(i) for i in bad[0])
        raise ValueError(f"Z[{a}, {s}, {o}] is {arr[a, s, o]}; observation probabilities lie in [0, 1]")
    sums = arr.sum(axis=2)
    off = np.argwhere(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
    if off.size:
        a, s = (int(i) for i in off[0])
        raise ValueError(
            f"Z[{a}, {s}, :] (action {a}, next state {s}) sums to {float(sums[a, s])!r}; "
            "each row must sum to 1"
        )
    return frozen(arr)  # type: ignore[no-any-return]


def _per_action(mdp: FiniteMDP) -> tuple[Any, ...]:
    """``T[:, a, :]`` for each action: views of a dense ``T``, CSR row slices of a sparse one."""
    A = mdp.n_actions
    if mdp.uniform is not None:
        raise ValueError("a POMDP's T has no uniform part; give T's rows in full")
    if mdp.is_sparse:
        T = mdp.csr()
        return tuple(sp.csr_array(T[a::A]) for a in range(A))
    return tuple(mdp.T[:, a, :] for a in range(A))


def _index(x: Any, n: int, labels: tuple[Hashable, ...] | None, what: str) -> int:
    """An index from an index or a label."""
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool) and 0 <= int(x) < n:
        return int(x)
    if labels is not None and x in labels:
        return labels.index(x)
    raise ValueError(f"unknown {what} {x!r}: give an index in 0..{n - 1} or one of the labels")
