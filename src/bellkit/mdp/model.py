"""The finite Markov decision process ``(S, A, T, R, gamma)`` of the lecture.

``T[s, a, s'] = P(s' | s, a)`` and ``R[s, a]`` follow the lecture's notation. ``T`` is either a dense
array of shape ``(S, A, S)`` or a ``scipy.sparse.csr_array`` of shape ``(S*A, S)`` whose row
``s*A + a`` is ``T[s, a, :]``. A model is validated once, when it is built, and is immutable after.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import BoolArray, FloatArray, IntArray, Seed

if TYPE_CHECKING:
    import gymnasium as gym

    from bellkit.mdp.env import FiniteMDPEnv

__all__ = ["ROW_SUM_TOLERANCE", "FiniteMDP"]

#: Absolute tolerance on ``sum_s' T[s, a, s'] == 1``.
ROW_SUM_TOLERANCE = 1e-8

#: Models with at most this many dense entries ``S*A*S`` are stored dense by the builders.
_DENSE_LIMIT = 2_000_000

_FORMAT = "bellkit.FiniteMDP"
_FORMAT_VERSION = 1


class FiniteMDP:
    """A finite MDP ``(S, A, T, R, gamma)``, validated on construction and immutable after.

    Args:
        T: Transition probabilities. Dense ``(S, A, S)`` array with ``T[s, a, s'] = P(s'|s, a)``,
            or a scipy sparse matrix/array of shape ``(S*A, S)`` whose row ``s*A + a`` is
            ``T[s, a, :]`` (stored as ``csr_array``). The state comes first: pymdptoolbox's
            ``P[a, s, s']`` is another layout, which has the same shape when ``S == A`` and is then
            indistinguishable; convert it with :meth:`from_pymdptoolbox`.
        R: Expected immediate reward ``R[s, a]``, shape ``(S, A)``.
        gamma: Discount factor in ``[0, 1]``.
        states: Optional labels for the states (the names users wrote, e.g. positions -1..5).
        actions: Optional labels for the actions (e.g. ``"left"``, ``"right"``).
        terminal: Terminal states, as a boolean mask of shape ``(S,)`` or a sequence of state
            indices. Entering a terminal state ends the episode: solvers give terminal states value
            0 and ignore their rows of ``T`` and ``R``; ``to_env`` stops there.
        initial: Initial-state distribution of shape ``(S,)`` used by ``to_env``. ``None`` means
            uniform over the non-terminal states.
        allowed: Optional boolean mask ``(S, A)`` of the actions available in each state (``None``:
            all). Solvers never choose a disallowed action; its ``Q`` is ``-inf``. Rows of ``T``
            for disallowed pairs must still be valid distributions (they are never used).
        uniform: Optional weights ``(S*A,)``: row ``s*A + a`` of the full transition matrix is
            ``T[s, a, :] + uniform[s*A + a] / S``, i.e. ``T`` holds only part of each row's mass and
            the rest is spread evenly over all states. This keeps Laplace-corrected estimates
            (``estimate_mdp``) exact and sparse; every planner handles it exactly.

    Raises:
        ValueError: If any part of the model is malformed; the message names the offending
            state, action, row or value.
        TypeError: If an argument has an unusable type.
    """

    __slots__ = (
        "_R",
        "_T",
        "_actions",
        "_allowed",
        "_gamma",
        "_initial",
        "_n_actions",
        "_n_states",
        "_states",
        "_terminal",
        "_uniform",
    )
    _T: Any
    _uniform: FloatArray | None
    _R: FloatArray
    _gamma: float
    _n_states: int
    _n_actions: int
    _states: tuple[Hashable, ...] | None
    _actions: tuple[Hashable, ...] | None
    _terminal: BoolArray
    _allowed: BoolArray | None
    _initial: FloatArray

    def __init__(
        self,
        T: Any,
        R: Any,
        gamma: float,
        states: Sequence[Hashable] | None = None,
        actions: Sequence[Hashable] | None = None,
        terminal: Any = None,
        initial: Any = None,
        allowed: Any = None,
        uniform: Any = None,
    ) -> None:
        set_ = object.__setattr__
        R_arr = _as_float_array(R, "R")
        if R_arr.ndim != 2:
            raise ValueError(f"R must have shape (S, A); got an array of shape {R_arr.shape}")
        n_states, n_actions = R_arr.shape
        if n_states == 0 or n_actions == 0:
            raise ValueError(f"an MDP needs at least one state and one action; R has shape {R_arr.shape}")
        set_(self, "_n_states", int(n_states))
        set_(self, "_n_actions", int(n_actions))
        set_(self, "_gamma", _check_gamma(gamma))
        set_(self, "_states", _check_labels(states, n_states, "states"))
        set_(self, "_actions", _check_labels(actions, n_actions, "actions"))
        _check_finite(R_arr, "R", self)
        set_(self, "_R", _frozen(R_arr))
        set_(self, "_uniform", _frozen(self._check_uniform(uniform)))
        set_(self, "_T", self._validated_T(T))
        set_(self, "_terminal", _frozen(self._check_terminal(terminal)))
        set_(self, "_allowed", _frozen(self._check_allowed(allowed)))
        set_(self, "_initial", _frozen(self._check_initial(initial)))

    # ------------------------------------------------------------------ read-only attributes
    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"FiniteMDP is immutable; cannot set {name!r}")

    @property
    def T(self) -> FloatArray | sp.csr_array:
        """Transition probabilities: dense ``(S, A, S)`` or sparse CSR ``(S*A, S)``."""
        return self._T

    @property
    def R(self) -> FloatArray:
        """Expected immediate reward ``R[s, a]``, shape ``(S, A)``."""
        return self._R

    @property
    def gamma(self) -> float:
        """Discount factor."""
        return self._gamma

    @property
    def n_states(self) -> int:
        """Number of states ``S``."""
        return self._n_states

    @property
    def n_actions(self) -> int:
        """Number of actions ``A``."""
        return self._n_actions

    @property
    def states(self) -> tuple[Hashable, ...]:
        """State labels (``0..S-1`` when none were given)."""
        labels = self._states
        return labels if labels is not None else tuple(range(self.n_states))

    @property
    def actions(self) -> tuple[Hashable, ...]:
        """Action labels (``0..A-1`` when none were given)."""
        labels = self._actions
        return labels if labels is not None else tuple(range(self.n_actions))

    @property
    def has_labels(self) -> bool:
        """Whether state or action labels were given."""
        return self._states is not None or self._actions is not None

    @property
    def terminal(self) -> np.ndarray:
        """Boolean mask ``(S,)`` of terminal states."""
        return self._terminal

    @property
    def allowed(self) -> np.ndarray | None:
        """Boolean mask ``(S, A)`` of available actions, or ``None`` when every action is."""
        return self._allowed

    @property
    def uniform(self) -> FloatArray | None:
        """Weights ``(S*A,)`` of the uniform part of each row of ``T`` (``None``: no such part)."""
        return self._uniform

    def spreads_everywhere(self) -> BoolArray:
        """Mask ``(S,)``: states with an action whose next state can be any state (uniform part)."""
        if self._uniform is None:
            return np.zeros(self.n_states, dtype=bool)
        return np.asarray((self._uniform.reshape(self.n_states, self.n_actions) > 0).any(axis=1))

    @property
    def initial(self) -> FloatArray:
        """Initial-state distribution ``(S,)`` used by :meth:`to_env`."""
        return self._initial

    @property
    def is_sparse(self) -> bool:
        """Whether ``T`` is stored as a sparse CSR array."""
        return bool(sp.issparse(self._T))

    def csr(self) -> Any:
        """``T`` as a ``csr_array`` of shape ``(S*A, S)`` (the stored one when sparse, else a copy)."""
        return self._T if self.is_sparse else sp.csr_array(self.T_flat)

    @property
    def T_flat(self) -> FloatArray | sp.csr_array:
        """``T`` as a matrix of shape ``(S*A, S)`` (a view for dense models)."""
        if self.is_sparse:
            return self._T
        return self._T.reshape(self.n_states * self.n_actions, self.n_states)

    @property
    def nnz(self) -> int:
        """Number of stored transition probabilities."""
        return int(self._T.nnz) if self.is_sparse else int(self._T.size)

    def __repr__(self) -> str:
        kind = f"sparse, nnz={self.nnz}" if self.is_sparse else "dense"
        if self._uniform is not None:
            kind += ", uniform part"
        return (
            f"FiniteMDP(n_states={self.n_states}, n_actions={self.n_actions}, gamma={self.gamma}, "
            f"{kind}, terminal={int(self.terminal.sum())})"
        )

    # ------------------------------------------------------------------ labels
    def state_label(self, s: int) -> str:
        """A readable name for state index ``s`` (its label when labels exist)."""
        return f"{self.states[s]!r}" if self._states is not None else str(s)

    def action_label(self, a: int) -> str:
        """A readable name for action index ``a`` (its label when labels exist)."""
        return str(self.actions[a])

    def _where(self, s: int, a: int | None = None) -> str:
        where = f"state {s}" + (f" ({self.states[s]!r})" if self._states is not None else "")
        if a is not None:
            where += f", action {a}" + (f" ({self.actions[a]!r})" if self._actions is not None else "")
        return where

    def state_index(self, label: Hashable) -> int:
        """The index of the state with this label.

        Raises:
            KeyError: If no state has this label.
        """
        try:
            return self.states.index(label)
        except ValueError:
            raise KeyError(f"no state labelled {label!r}; states are {list(self.states)}") from None

    def action_index(self, label: Hashable) -> int:
        """The index of the action with this label.

        Raises:
            KeyError: If no action has this label.
        """
        try:
            return self.actions.index(label)
        except ValueError:
            raise KeyError(f"no action labelled {label!r}; actions are {list(self.actions)}") from None

    # ------------------------------------------------------------------ derived models
    def replace(self, **changes: Any) -> FiniteMDP:
        """A new model with some fields replaced (e.g. ``mdp.replace(gamma=0.99)``), validated."""
        fields = {
            "T": self._T,
            "R": self._R,
            "gamma": self._gamma,
            "states": self._states,
            "actions": self._actions,
            "terminal": self._terminal,
            "initial": self._initial,
            "allowed": self._allowed,
            "uniform": self._uniform,
        }
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f"unknown FiniteMDP field(s) {sorted(unknown)}; fields are {list(fields)}")
        fields.update(changes)
        return FiniteMDP(**fields)

    def to_sparse(self) -> FiniteMDP:
        """The same model with ``T`` stored as sparse CSR ``(S*A, S)``."""
        return self if self.is_sparse else self.replace(T=sp.csr_array(self.T_flat))

    def to_dense(self) -> FiniteMDP:
        """The same model with ``T`` stored dense ``(S, A, S)``, any uniform part folded in.

        Beware of the ``S*A*S`` memory.
        """
        if not self.is_sparse and self._uniform is None:
            return self
        flat = self._T.toarray() if self.is_sparse else np.array(self.T_flat)
        if self._uniform is not None:
            flat = flat + self._uniform[:, None] / self.n_states
        return self.replace(T=flat.reshape(self.n_states, self.n_actions, self.n_states), uniform=None)

    def expected_next(self, V: FloatArray) -> FloatArray:
        """``sum_s' T[s, a, s'] V[s']`` for every pair, shape ``(S, A)``."""
        out = np.asarray(self.T_flat @ V, dtype=np.float64)
        if self._uniform is not None:
            out = out + self._uniform * float(np.mean(V))
        return out.reshape(self.n_states, self.n_actions)

    def transition_row(self, s: int, a: int) -> tuple[IntArray, FloatArray]:
        """Successor states with non-zero probability in ``T[s, a, :]`` and their probabilities.

        With a uniform part (see ``uniform``) this is the explicit part only; its probabilities
        then sum to ``1 - uniform[s*A + a]``.
        """
        if self.is_sparse:
            T = self._T
            row = s * self.n_actions + a
            lo, hi = T.indptr[row], T.indptr[row + 1]
            idx, p = T.indices[lo:hi], T.data[lo:hi]
            keep = p > 0
            return idx[keep].astype(np.int64), p[keep]
        row_p = self._T[s, a]
        idx = np.flatnonzero(row_p)
        return idx, row_p[idx]

    def successor_graph(self) -> sp.csr_array:
        """Boolean adjacency ``(S, S)``: ``s -> s'`` when some action reaches ``s'`` from ``s``.

        Built from the non-zeros of ``T`` without forming a dense ``S x S`` matrix. A uniform
        part is not included (it would connect the states in :meth:`spreads_everywhere` to all).
        """
        coo = self.csr().tocoo()
        keep = coo.data > 0
        rows = coo.row[keep] // self.n_actions
        graph = sp.csr_array(
            (np.ones(int(keep.sum()), dtype=bool), (rows, coo.col[keep])),
            shape=(self.n_states, self.n_states),
        )
        return graph

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_function(
        cls,
        states: Sequence[Hashable],
        actions: Sequence[Hashable],
        transition: Callable[[Any, Any], Mapping[Any, float]],
        reward: Callable[[Any, Any], float],
        gamma: float,
        terminal: Iterable[Hashable] | None = None,
        initial: Mapping[Hashable, float] | Hashable | None = None,
        sparse: bool | None = None,
    ) -> FiniteMDP:
        """Build a model from functions written in the lecture's notation.

        Args:
            states: State labels, e.g. ``range(-1, 6)``.
            actions: Action labels, e.g. ``["left", "right"]``.
            transition: ``transition(s, a) -> {s_next: p}``, with labels, omitting zeros.
            reward: ``reward(s, a) -> float``.
            gamma: Discount factor.
            terminal: Labels of terminal states.
            initial: Initial state label, or ``{label: probability}``; default uniform.
            sparse: Store ``T`` sparse; ``None`` chooses by size.

        Returns:
            The validated model, labels kept.

        Raises:
            ValueError: If ``transition`` names an unknown state or gives a bad probability, or
                the resulting model is invalid (which state and action, and why).
        """
        state_list = list(states)
        action_list = list(actions)
        s_index = _label_index(state_list, "states")
        _label_index(action_list, "actions")
        n_s, n_a = len(state_list), len(action_list)
        rows: list[int] = []
        cols: list[int] = []
        probs: list[float] = []
        R = np.zeros((n_s, n_a))
        for i, s in enumerate(state_list):
            for j, a in enumerate(action_list):
                successors = transition(s, a)
                if not isinstance(successors, Mapping):
                    raise TypeError(
                        f"transition({s!r}, {a!r}) must return a mapping {{s_next: p}}, "
                        f"got {type(successors).__name__}"
                    )
                for s_next, p in successors.items():
                    if s_next not in s_index:
                        raise ValueError(
                            f"transition({s!r}, {a!r}) names unknown next state {s_next!r}; "
                            f"states are {state_list}"
                        )
                    rows.append(i * n_a + j)
                    cols.append(s_index[s_next])
                    probs.append(float(p))
                R[i, j] = float(reward(s, a))
        T = sp.coo_array((probs, (rows, cols)), shape=(n_s * n_a, n_s)).tocsr()
        T.sum_duplicates()
        use_sparse = sparse if sparse is not None else n_s * n_a * n_s > _DENSE_LIMIT
        T_model: Any = T if use_sparse else T.toarray().reshape(n_s, n_a, n_s)
        term = None
        if terminal is not None:
            term = [_lookup(s_index, t, "terminal") for t in terminal]
        init = None
        if initial is not None:
            init = np.zeros(n_s)
            if isinstance(initial, Mapping):
                for lab, p in initial.items():
                    init[_lookup(s_index, lab, "initial")] += float(p)
            else:
                init[_lookup(s_index, initial, "initial")] = 1.0
        return cls(T_model, R, gamma, states=state_list, actions=action_list, terminal=term, initial=init)

    @classmethod
    def from_gymnasium(
        cls, env_or_id: gym.Env[Any, Any] | str, gamma: float, **make_kwargs: Any
    ) -> FiniteMDP:
        """Build the model of a Gymnasium toy-text env from its ``env.unwrapped.P`` table.

        ``R[s, a]`` is the expected reward ``sum p * r`` over the listed outcomes. A state is
        terminal when some transition into it reports ``terminated``; the initial distribution
        is the env's ``initial_state_distrib`` when it has one.

        Args:
            env_or_id: An env exposing ``unwrapped.P`` (FrozenLake, CliffWalking, Taxi, ...),
                or a registered id such as ``"FrozenLake-v1"``.
            gamma: Discount factor.
            **make_kwargs: Passed to ``gymnasium.make`` when an id is given (``map_name``,
                ``is_slippery``, ...).

        Returns:
            The validated model.

        Raises:
            ValueError: If the env has no ``P`` table, non-discrete spaces, or a state that is
                entered both with and without termination from a non-terminal state.
        """
        from bellkit.mdp.gym_adapter import model_arrays_from_gymnasium

        arrays = model_arrays_from_gymnasium(env_or_id, **make_kwargs)
        return cls(gamma=gamma, **arrays)

    # ------------------------------------------------------------------ env and files
    def to_env(self, seed: Seed = None, max_steps: int | None = None, strict: bool = False) -> FiniteMDPEnv:
        """A Gymnasium env with ``Discrete`` spaces that samples from ``T``.

        ``info["action_mask"]`` (int8, 1 = allowed) comes with every reset and step. A disallowed
        action is a no-op (the state stays, reward 0, ``info["invalid_action"] = True``), or raises
        ``ValueError`` when ``strict``.

        Args:
            seed: Seed for the env's generator (``reset(seed=...)`` reseeds as usual).
            max_steps: Truncate episodes after this many steps (``None``: never).
            strict: Raise on a disallowed action instead of ignoring it.

        Returns:
            A :class:`bellkit.mdp.env.FiniteMDPEnv`.
        """
        from bellkit.mdp.env import FiniteMDPEnv

        return FiniteMDPEnv(self, seed=seed, max_steps=max_steps, strict=strict)

    @classmethod
    def from_pymdptoolbox(cls, P: Any, R: Any, gamma: float, **kwargs: Any) -> FiniteMDP:
        """A model from pymdptoolbox's layout (``P[a, s, s']``, rewards as it accepts them).

        See :func:`bellkit.mdp.interop.from_pymdptoolbox`; ``FiniteMDP(T, R, gamma)`` itself takes
        ``T[s, a, s']``, which has the same shape as ``P[a, s, s']`` when ``S == A``.
        """
        from bellkit.mdp.interop import from_pymdptoolbox

        mdp: FiniteMDP = from_pymdptoolbox(P, R, gamma, **kwargs)
        return mdp

    def save(self, path: str | Path) -> None:
        """Save to ``.npz`` (no pickle); labels must be JSON-serialisable.

        Raises:
            TypeError: If a label cannot be written as JSON.
        """
        arrays: dict[str, Any] = {
            "format": np.array(_FORMAT),
            "version": np.array(_FORMAT_VERSION),
            "R": self.R,
            "gamma": np.array(self.gamma),
            "terminal": self.terminal,
            "initial": self.initial,
        }
        if self.is_sparse:
            T = self._T
            arrays.update(T_data=T.data, T_indices=T.indices, T_indptr=T.indptr)
        else:
            arrays["T"] = self._T
        if self.allowed is not None:
            arrays["allowed"] = self.allowed
        if self._uniform is not None:
            arrays["uniform"] = self._uniform
        for name, labels in (("states", self._states), ("actions", self._actions)):
            if labels is not None:
                try:
                    arrays[name] = np.array(json.dumps(list(labels)))
                except TypeError as exc:
                    raise TypeError(f"{name} labels must be JSON-serialisable to save: {exc}") from None
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> FiniteMDP:
        """Load a model written by :meth:`save`; never executes code from the file.

        Raises:
            ValueError: If the file is not a bellkit model or a field is missing or malformed.
        """
        from bellkit.mdp.io import read_npz

        data = read_npz(path, _FORMAT, _FORMAT_VERSION)

        def need(key: str) -> np.ndarray:
            if key not in data:
                raise ValueError(f"{path}: missing field {key!r} in the saved FiniteMDP")
            return data[key]

        R = need("R")
        if "T" in data:
            T: Any = data["T"]
        else:
            if R.ndim != 2:
                raise ValueError(f"{path}: field 'R' must be 2-D, got shape {R.shape}")
            shape = (R.shape[0] * R.shape[1], R.shape[0])
            try:
                T = sp.csr_array((need("T_data"), need("T_indices"), need("T_indptr")), shape=shape)
            except ValueError as exc:
                raise ValueError(f"{path}: malformed sparse T: {exc}") from None
        labels: dict[str, Any] = {}
        for name in ("states", "actions"):
            if name in data:
                try:
                    labels[name] = [_hashable(x) for x in json.loads(str(data[name]))]
                except json.JSONDecodeError as exc:
                    raise ValueError(f"{path}: field {name!r} is not valid JSON: {exc}") from None
        return cls(
            T,
            R,
            float(need("gamma")),
            terminal=need("terminal"),
            initial=need("initial"),
            allowed=data.get("allowed"),
            uniform=data.get("uniform"),
            **labels,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FiniteMDP):
            return NotImplemented
        if (self.n_states, self.n_actions, self.gamma) != (
            other.n_states,
            other.n_actions,
            other.gamma,
        ):
            return False
        if self._states != other._states or self._actions != other._actions:
            return False
        same_allowed = (self.allowed is None and other.allowed is None) or (
            self.allowed is not None
            and other.allowed is not None
            and np.array_equal(self.allowed, other.allowed)
        )
        mine, theirs = self._uniform, other._uniform
        if (mine is None) != (theirs is None) or (
            mine is not None and theirs is not None and not np.array_equal(mine, theirs)
        ):
            return False
        diff = self.T_flat - other.T_flat
        t_equal = (abs(diff).max() == 0) if sp.issparse(diff) else not np.any(diff)
        return bool(
            same_allowed
            and t_equal
            and np.array_equal(self.R, other.R)
            and np.array_equal(self.terminal, other.terminal)
            and np.array_equal(self.initial, other.initial)
        )

    __hash__ = None  # type: ignore[assignment]

    # ------------------------------------------------------------------ validation
    def _validated_T(self, T: Any) -> FloatArray | sp.csr_array:
        S, A = self.n_states, self.n_actions
        if sp.issparse(T):
            if T.shape != (S * A, S):
                raise ValueError(
                    f"sparse T must have shape (S*A, S) = ({S * A}, {S}) to match R of shape "
                    f"({S}, {A}); got {T.shape}"
                )
            T = sp.csr_array(T, dtype=np.float64, copy=True)
            T.sum_duplicates()
            T.sort_indices()
            if T.nnz and not np.isfinite(T.data).all():
                k = int(np.flatnonzero(~np.isfinite(T.data))[0])
                row = int(np.searchsorted(T.indptr, k, side="right") - 1)
                raise ValueError(
                    f"T[{self._where(row // A, row % A)}, next {T.indices[k]}] is {T.data[k]}; "
                    "probabilities must be finite"
                )
            if T.nnz and T.data.min() < 0:
                k = int(np.argmin(T.data))
                row = int(np.searchsorted(T.indptr, k, side="right") - 1)
                raise ValueError(
                    f"T[{self._where(row // A, row % A)}, next {T.indices[k]}] = {T.data[k]} is negative; "
                    "probabilities must be >= 0"
                )
            sums = np.asarray(T.sum(axis=1)).ravel()
            for arr in (T.data, T.indices, T.indptr):
                arr.flags.writeable = False
            self._check_row_sums(sums)
            return T
        T_arr = _as_float_array(T, "T")
        if T_arr.shape != (S, A, S):
            hint = ""
            if T_arr.shape == (A, S, S):
                hint = (
                    "; this is pymdptoolbox's P[a, s, s'] layout: use "
                    "FiniteMDP.from_pymdptoolbox(P, R, gamma)"
                )
            raise ValueError(
                f"dense T must have shape (S, A, S) = ({S}, {A}, {S}) (T[s, a, s'] = P(s' | s, a)) to "
                f"match R of shape ({S}, {A}); got {T_arr.shape}{hint}"
            )
        _check_finite(T_arr, "T", self)
        if T_arr.min() < 0:
            s, a, s2 = np.unravel_index(int(np.argmin(T_arr)), T_arr.shape)
            raise ValueError(
                f"T[{self._where(int(s), int(a))}, next {int(s2)}] = {T_arr[s, a, s2]} is negative; "
                "probabilities must be >= 0"
            )
        self._check_row_sums(T_arr.sum(axis=2).ravel())
        return _frozen(T_arr)

    def _check_row_sums(self, sums: np.ndarray) -> None:
        if self._uniform is not None:
            sums = sums + self._uniform
        bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
        if bad.size:
            row = int(bad[0])
            s, a = divmod(row, self.n_actions)
            more = f" ({bad.size - 1} more rows too)" if bad.size > 1 else ""
            raise ValueError(
                f"T[{self._where(s, a)}, :] sums to {float(sums[row]):.12g}, not 1 "
                f"(tolerance {ROW_SUM_TOLERANCE:g}){more}"
            )

    def _check_terminal(self, terminal: Any) -> np.ndarray:
        S = self.n_states
        if terminal is None:
            return np.zeros(S, dtype=bool)
        arr = np.asarray(terminal)
        if arr.dtype == bool:
            if arr.shape != (S,):
                raise ValueError(f"terminal mask must have shape ({S},), got {arr.shape}")
            return arr.copy()
        arr = arr.ravel()
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(
                f"terminal must be a boolean mask or state indices, got values of dtype {arr.dtype}"
            )
        out = np.zeros(S, dtype=bool)
        for t in arr.tolist():
            if not 0 <= t < S:
                raise ValueError(f"terminal state index {t} is out of range 0..{S - 1}")
            out[t] = True
        return out

    def _check_uniform(self, uniform: Any) -> FloatArray | None:
        if uniform is None:
            return None
        arr = _as_float_array(uniform, "uniform")
        n = self.n_states * self.n_actions
        if arr.shape != (n,):
            raise ValueError(f"uniform must have shape (S*A,) = ({n},), got {arr.shape}")
        _check_finite(arr, "uniform", self)
        bad = np.flatnonzero((arr < 0) | (arr > 1))
        if bad.size:
            s, a = divmod(int(bad[0]), self.n_actions)
            raise ValueError(f"uniform[{self._where(s, a)}] = {arr[bad[0]]} is outside [0, 1]")
        return arr

    def _check_allowed(self, allowed: Any) -> np.ndarray | None:
        if allowed is None:
            return None
        arr = np.asarray(allowed)
        if arr.dtype != bool or arr.shape != (self.n_states, self.n_actions):
            raise ValueError(
                f"allowed must be a boolean mask of shape ({self.n_states}, {self.n_actions}), "
                f"got dtype {arr.dtype} and shape {arr.shape}"
            )
        empty = np.flatnonzero(~arr.any(axis=1) & ~self._terminal)
        if empty.size:
            raise ValueError(f"{self._where(int(empty[0]))} is not terminal but allows no action")
        return None if arr.all() else arr.copy()

    def _check_initial(self, initial: Any) -> FloatArray:
        S = self.n_states
        if initial is None:
            free = ~self._terminal
            if not free.any():
                free = np.ones(S, dtype=bool)
            return np.asarray(free / free.sum(), dtype=np.float64)
        arr = _as_float_array(initial, "initial")
        if arr.shape != (S,):
            raise ValueError(f"initial must have shape ({S},), got {arr.shape}")
        _check_finite(arr, "initial", self)
        if arr.min() < 0:
            s = int(np.argmin(arr))
            raise ValueError(f"initial[{s}] = {arr[s]} is negative")
        if abs(arr.sum() - 1.0) > ROW_SUM_TOLERANCE:
            raise ValueError(
                f"initial sums to {float(arr.sum()):.12g}, not 1 (tolerance {ROW_SUM_TOLERANCE:g})"
            )
        return arr.copy()


# ---------------------------------------------------------------------- helpers
def _frozen(arr: Any) -> Any:
    if isinstance(arr, np.ndarray):
        arr.flags.writeable = False
    return arr


def _as_float_array(x: Any, name: str) -> FloatArray:
    try:
        arr = np.array(x, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of numbers: {exc}") from None
    return arr


def _check_gamma(gamma: Any) -> float:
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise TypeError(f"gamma must be a number in [0, 1], got {gamma!r}") from None
    if not 0.0 <= g <= 1.0:  # also rejects nan
        raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
    return g


def _check_finite(arr: np.ndarray, name: str, mdp: FiniteMDP) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = ", ".join(map(str, idx))
        if name in ("R", "T") and len(idx) >= 2:
            where = mdp._where(idx[0], idx[1]) + (f", next {idx[2]}" if len(idx) == 3 else "")
        raise ValueError(f"{name}[{where}] is {arr[idx]}; values must be finite")


def _check_labels(labels: Sequence[Hashable] | None, n: int, name: str) -> tuple[Hashable, ...] | None:
    if labels is None:
        return None
    out = tuple(_hashable(x) for x in labels)
    if len(out) != n:
        raise ValueError(f"{name} has {len(out)} labels but the model has {n} {name}")
    _label_index(out, name)
    return out


def _hashable(x: Any) -> Hashable:
    if isinstance(x, list):
        return tuple(_hashable(v) for v in x)
    value: Hashable = x.item() if isinstance(x, np.generic) else x
    return value


def _label_index(labels: Sequence[Hashable], name: str) -> dict[Hashable, int]:
    index: dict[Hashable, int] = {}
    for i, lab in enumerate(labels):
        try:
            if lab in index:
                raise ValueError(f"{name} label {lab!r} appears twice (positions {index[lab]} and {i})")
        except TypeError:
            raise TypeError(f"{name} label {lab!r} is not hashable") from None
        index[lab] = i
    return index


def _lookup(index: Mapping[Hashable, int], label: Hashable, what: str) -> int:
    if label not in index:
        raise ValueError(f"{what} names unknown state {label!r}; states are {list(index)}")
    return index[label]
