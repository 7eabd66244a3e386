"""The finite Markov decision process ``(S, A, T, R, gamma)`` of the lecture.

``T[s, a, s'] = P(s' | s, a)`` and ``R[s, a]`` follow the lecture's notation. ``T`` is either a dense
array of shape ``(S, A, S)`` or a ``scipy.sparse.csr_array`` of shape ``(S*A, S)`` whose row
``s*A + a`` is ``T[s, a, :]``. A model is validated once, when it is built, and is immutable after.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.sparse as sp

from bellkit._types import BoolArray, FloatArray, IntArray, Seed
from bellkit.mdp import validation as v
from bellkit.mdp.validation import ROW_SUM_TOLERANCE

if TYPE_CHECKING:
    import gymnasium as gym

    from bellkit.mdp.env import FiniteMDPEnv

__all__ = ["ROW_SUM_TOLERANCE", "FiniteMDP"]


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
        transition_rewards: Optional rewards paid on the transition, ``r(s, a, s')``: dense
            ``(S, A, S)`` or sparse ``(S*A, S)`` (absent entries pay 0), as a source that defines
            its rewards on transitions states them (Strehl and Littman's RiverSwim pays 10,000 on
            ``(5, right, 5)``). ``to_env`` and the learners' compiled drivers pay them; the planners
            use ``R``, which must be their expectation ``sum_s' T[s, a, s'] r(s, a, s')`` (checked
            to 1e-9 relative). Not with a ``uniform`` part.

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
        "_grid",
        "_initial",
        "_n_actions",
        "_n_states",
        "_states",
        "_terminal",
        "_transition_rewards",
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
    _transition_rewards: sp.csr_array | None
    _grid: tuple[int, int] | None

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
        transition_rewards: Any = None,
        grid: Any = None,
    ) -> None:
        set_ = object.__setattr__
        R_arr = v.as_float_array(R, "R")
        if R_arr.ndim != 2:
            raise ValueError(f"R must have shape (S, A); got an array of shape {R_arr.shape}")
        n_states, n_actions = R_arr.shape
        if n_states == 0 or n_actions == 0:
            raise ValueError(f"an MDP needs at least one state and one action; R has shape {R_arr.shape}")
        set_(self, "_n_states", int(n_states))
        set_(self, "_n_actions", int(n_actions))
        set_(self, "_gamma", v.check_gamma(gamma))
        set_(self, "_states", v.check_labels(states, n_states, "states"))
        set_(self, "_actions", v.check_labels(actions, n_actions, "actions"))
        v.check_finite(R_arr, "R", self)
        v.check_value_scale(R_arr, self._gamma, n_states, self)
        set_(self, "_R", v.frozen(R_arr))
        set_(self, "_uniform", v.frozen(v.check_uniform(self, uniform)))
        set_(self, "_T", v.validated_T(self, T))
        set_(self, "_terminal", v.frozen(v.check_terminal(self, terminal)))
        set_(self, "_allowed", v.frozen(v.check_allowed(self, allowed)))
        set_(self, "_initial", v.frozen(v.check_initial(self, initial)))
        set_(self, "_transition_rewards", v.check_transition_rewards(self, transition_rewards))
        if grid is not None:
            from bellkit.mdp.display import check_grid

            grid = check_grid(grid, n_states)
        set_(self, "_grid", grid)

    # ------------------------------------------------------------------ read-only attributes
    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"FiniteMDP is immutable; cannot set {name!r}")

    @property
    def grid(self) -> tuple[int, int] | None:
        """``(rows, cols)`` when the states are a grid's cells in row-major order, for the views.

        FrozenLake's is ``(4, 4)``; ``None`` where the labels say it or there is no grid.
        """
        return self._grid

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
    def transition_rewards(self) -> sp.csr_array | None:
        """Rewards paid on transitions, CSR ``(S*A, S)`` (``None``: each step pays ``R[s, a]``)."""
        return self._transition_rewards

    def entry_rewards(self) -> FloatArray:
        """The reward of each stored entry of :meth:`csr`, in its order: what a step to it pays.

        ``R[s, a]`` for every entry of row ``s*A + a``, or ``r(s, a, s')`` with transition rewards.
        """
        T = self.csr()
        rows = np.repeat(np.arange(T.shape[0]), np.diff(T.indptr))
        if self._transition_rewards is None:
            return np.asarray(self._R.ravel()[rows], dtype=np.float64)
        return np.asarray(self._transition_rewards[rows, T.indices], dtype=np.float64).ravel()

    def step_reward(self, s: int, a: int, s_next: int) -> float:
        """What the step ``s --a--> s_next`` pays: ``r(s, a, s')``, else ``R[s, a]``."""
        if self._transition_rewards is None:
            return float(self._R[s, a])
        return float(self._transition_rewards[s * self.n_actions + a, s_next])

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

    def _repr_html_(self) -> str:
        """The notebook view: sizes, discount, storage, labels, and ``T``/``R`` for small models."""
        from bellkit.mdp.display import mdp_html

        return mdp_html(self)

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
            "transition_rewards": self._transition_rewards,
            "grid": self._grid,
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
        from bellkit.mdp.builders import model_from_function

        return model_from_function(states, actions, transition, reward, gamma, terminal, initial, sparse)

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

    @classmethod
    def from_quantecon(
        cls, R: Any, Q: Any, beta: float, s_indices: Any = None, a_indices: Any = None, **kwargs: Any
    ) -> FiniteMDP:
        """A model from QuantEcon's ``DiscreteDP(R, Q, beta[, s_indices, a_indices])``.

        The product form (``R[s, a]`` with ``-inf`` for an infeasible action, ``Q[s, a, s']``) and
        the state-action-pair form (dense or sparse ``Q``, pairs in any order) both map to
        ``allowed``. See :func:`bellkit.mdp.interop.from_quantecon`.
        """
        from bellkit.mdp.interop import from_quantecon

        mdp: FiniteMDP = from_quantecon(R, Q, beta, s_indices, a_indices, **kwargs)
        return mdp

    def to_quantecon(self, form: Literal["auto", "product", "pairs"] = "auto") -> Any:
        """QuantEcon's ``DiscreteDP`` arguments: ``DiscreteDP(*mdp.to_quantecon())``.

        See :func:`bellkit.mdp.interop.to_quantecon` (``form``: ``"auto"``, ``"product"`` or
        ``"pairs"``).
        """
        from bellkit.mdp.interop import to_quantecon

        return to_quantecon(self, form)

    def to_pymdptoolbox(self) -> Any:
        """The arguments of pymdptoolbox's solvers: ``PolicyIteration(*mdp.to_pymdptoolbox())``.

        See :func:`bellkit.mdp.interop.to_pymdptoolbox`.
        """
        from bellkit.mdp.interop import to_pymdptoolbox

        return to_pymdptoolbox(self)

    def save(self, path: str | Path) -> None:
        """Save to ``.npz`` (no pickle); labels must be JSON-serialisable.

        Raises:
            TypeError: If a label cannot be written as JSON.
        """
        from bellkit.mdp.io import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path: str | Path) -> FiniteMDP:
        """Load a model written by :meth:`save`; never executes code from the file.

        Raises:
            ValueError: If the file is not a bellkit model or a field is missing or malformed.
        """
        from bellkit.mdp.io import load_model

        return load_model(path)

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
        mine_r, theirs_r = self._transition_rewards, other._transition_rewards
        if (mine_r is None) != (theirs_r is None) or (
            mine_r is not None and theirs_r is not None and abs(mine_r - theirs_r).max() != 0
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
