"""Models in other libraries' layouts: pymdptoolbox's ``P[a, s, s']``, QuantEcon's ``DiscreteDP``.

bellkit's layout is ``T[s, a, s']`` (dense ``(S, A, S)``, or sparse ``(S*A, S)`` with row ``s*A + a``)
and ``R[s, a]``. pymdptoolbox (and MDPtoolbox for MATLAB/R) put the action first: ``P`` is an
``(A, S, S)`` array or a list of ``A`` matrices ``(S, S)``, dense or sparse. When ``S == A`` the two
layouts have the same shape, so ``FiniteMDP(P, R, gamma)`` cannot tell them apart: convert with
:func:`from_pymdptoolbox`.

QuantEcon's ``DiscreteDP(R, Q, beta)`` has a product form (``R[s, a]`` with ``-inf`` for an
infeasible action, ``Q[s, a, s']``) and a state-action-pair form (``R[i]``, ``Q[i, s']`` for the
pairs ``(s_indices[i], a_indices[i])``, in any order; an infeasible pair is left out). Both map to
bellkit's action mask ``allowed`` (:func:`from_quantecon`).

The other way, :func:`to_quantecon` and :func:`to_pymdptoolbox` give the arguments of those
libraries' own constructors, so that a model can be checked against them in three lines. A
terminal state becomes an absorbing state with reward 0, which is what bellkit's terminal states
mean (value 0, the row never used).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np
import scipy.sparse as sp

from bellkit._memory import require_memory

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP

__all__ = [
    "PymdptoolboxModel",
    "QuantEconModel",
    "from_pymdptoolbox",
    "from_quantecon",
    "to_pymdptoolbox",
    "to_quantecon",
]


def _per_action(P: Any) -> list[Any]:
    """``P`` as a list of ``A`` square matrices (dense arrays or sparse), checked for shape."""
    if sp.issparse(P):
        raise ValueError(
            "P is one sparse matrix; pymdptoolbox's sparse P is a list (or tuple) of per-action "
            "(S, S) sparse matrices"
        )
    if isinstance(P, np.ndarray) and P.dtype != object:
        if P.ndim != 3 or P.shape[1] != P.shape[2]:
            raise ValueError(f"P must have shape (A, S, S) (P[a, s, s'] = P(s' | s, a)); got {P.shape}")
        mats: list[Any] = [np.asarray(P[a], dtype=np.float64) for a in range(P.shape[0])]
    elif isinstance(P, (Sequence, np.ndarray)):
        mats = [m if sp.issparse(m) else np.asarray(m, dtype=np.float64) for m in P]
    else:
        raise ValueError(f"P must be an (A, S, S) array or a list of (S, S) matrices; got {type(P).__name__}")
    if not mats:
        raise ValueError("P has no actions")
    S = mats[0].shape[0]
    for a, m in enumerate(mats):
        if m.ndim != 2 or m.shape != (S, S):
            raise ValueError(f"P[{a}] must be a square ({S}, {S}) matrix; got shape {m.shape}")
    return mats


def _row_sums_of_product(P: Any, R: Any) -> np.ndarray:
    """``sum_s' P[s, s'] R[s, s']`` for dense or sparse ``P`` and ``R``."""
    if sp.issparse(P) or sp.issparse(R):
        prod = sp.csr_array(P).multiply(sp.csr_array(R) if sp.issparse(R) else np.asarray(R))
        return np.asarray(prod.sum(axis=1), dtype=np.float64).ravel()
    return np.asarray((np.asarray(P) * np.asarray(R)).sum(axis=1), dtype=np.float64)


def _expected_rewards(R: Any, mats: list[Any], S: int, A: int) -> np.ndarray:
    """``R[s, a]`` from any of pymdptoolbox's reward forms.

    A rectangular nested list is read as the array it spells (a list of ``S`` rows of ``A`` numbers
    is ``(S, A)``, whether or not ``S == A``); only a list of ``A`` matrices that do not stack into
    one numeric array (sparse, or ragged) is taken per action.
    """
    if isinstance(R, (list, tuple)) and not any(sp.issparse(x) for x in R):
        try:
            R = np.asarray(R, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                "R is a nested list that is not rectangular; give an (S, A), (S,) or (A, S, S) array "
                "or a list of A (S, S) matrices"
            ) from None
    if isinstance(R, (list, tuple)) or (isinstance(R, np.ndarray) and R.dtype == object):
        if len(R) != A:
            raise ValueError(f"R is a list of {len(R)} matrices; P has {A} actions")
        out = np.empty((S, A))
        for a, (Ra, Pa) in enumerate(zip(R, mats, strict=True)):
            if sp.issparse(Ra) or np.ndim(Ra) == 2:
                if Ra.shape != (S, S):
                    raise ValueError(f"R[{a}] must be ({S}, {S}) (R[a][s, s']); got {Ra.shape}")
                prod = (
                    (sp.csr_array(Pa).multiply(sp.csr_array(Ra)))
                    if sp.issparse(Ra) or sp.issparse(Pa)
                    else Pa * Ra
                )
                out[:, a] = np.asarray(prod.sum(axis=1)).ravel()
            else:
                vec = np.asarray(Ra, dtype=np.float64).ravel()
                if vec.shape != (S,):
                    raise ValueError(f"R[{a}] must be (S,) or (S, S); got {np.shape(Ra)}")
                out[:, a] = vec
        return out
    if sp.issparse(R):
        R = R.toarray()
    arr = np.asarray(R, dtype=np.float64)
    if arr.shape == (S,):
        return np.repeat(arr[:, None], A, axis=1)
    if arr.shape == (S, A):
        return arr
    if arr.shape == (A, S, S):
        return np.stack([_row_sums_of_product(m, arr[a]) for a, m in enumerate(mats)], axis=1)
    raise ValueError(
        f"R must have shape (S, A) = ({S}, {A}), (S,) = ({S},), (A, S, S) = ({A}, {S}, {S}) or be a list "
        f"of {A} (S, S) matrices; got {arr.shape}"
    )


def from_pymdptoolbox(P: Any, R: Any, gamma: float, **kwargs: Any) -> Any:
    """A :class:`~bellkit.mdp.FiniteMDP` from pymdptoolbox's ``(P, R)``.

    Args:
        P: ``P[a, s, s'] = P(s' | s, a)``: an ``(A, S, S)`` array, or a list of ``A`` dense or sparse
            ``(S, S)`` matrices (as ``mdptoolbox.example.forest(is_sparse=True)`` returns).
        R: ``(S, A)``, ``(S,)`` (a reward per state, for every action), ``(A, S, S)`` (``R[a, s, s']``)
            or a list of ``A`` dense or sparse ``(S, S)`` matrices; rewards on transitions are reduced
            to expected rewards ``R[s, a] = sum_s' P(s' | s, a) R[a, s, s']``.
        gamma: Discount in [0, 1].
        **kwargs: Passed to ``FiniteMDP`` (``states``, ``actions``, ``terminal``, ``initial``, ...).

    Returns:
        The model in bellkit's layout: dense ``T[s, a, s']`` when every ``P[a]`` is dense, else sparse.

    Raises:
        ValueError: Naming the argument whose layout is not one of these.
    """
    from bellkit.mdp.model import FiniteMDP

    mats = _per_action(P)
    A, S = len(mats), mats[0].shape[0]
    R_sa = _expected_rewards(R, mats, S, A)
    if any(sp.issparse(m) for m in mats):
        stacked = sp.vstack([sp.csr_array(m) for m in mats], format="csr")  # row a*S + s
        order = (np.arange(A)[None, :] * S + np.arange(S)[:, None]).ravel()  # row s*A + a
        T: Any = sp.csr_array(stacked[order])
    else:
        T = np.stack(mats, axis=1)  # (S, A, S)
    return FiniteMDP(T, R_sa, gamma, **kwargs)


# ---------------------------------------------------------------------- QuantEcon's DiscreteDP
class QuantEconModel(NamedTuple):
    """The arguments of ``quantecon.markov.DiscreteDP``: ``DiscreteDP(*model)``.

    Attributes:
        R: ``(S, A)`` with ``-inf`` for an infeasible action (product form), or ``(L,)`` per pair.
        Q: ``(S, A, S)`` (product form), or ``(L, S)`` per pair: dense, or scipy CSR.
        beta: The discount.
        s_indices: The state of each pair (pair form), else ``None``.
        a_indices: The action of each pair (pair form), else ``None``.
    """

    R: np.ndarray
    Q: Any
    beta: float
    s_indices: np.ndarray | None = None
    a_indices: np.ndarray | None = None


def from_quantecon(
    R: Any, Q: Any, beta: float, s_indices: Any = None, a_indices: Any = None, **kwargs: Any
) -> FiniteMDP:
    """A :class:`~bellkit.mdp.FiniteMDP` from QuantEcon's ``DiscreteDP(R, Q, beta, s_indices, a_indices)``.

    Args:
        R: Product form: ``R[s, a]``, ``-inf`` marking an infeasible action. Pair form: ``R[i]``
            for the pair ``(s_indices[i], a_indices[i])``, finite (an infeasible pair is left out).
        Q: Product form: ``Q[s, a, s']``. Pair form: ``Q[i, s']``, a dense array or any scipy
            sparse matrix (the model is then sparse).
        beta: The discount, in ``[0, 1]``.
        s_indices: The pairs' states (pair form; with ``a_indices``), in any order.
        a_indices: The pairs' actions; the model has ``max(a_indices) + 1`` actions.
        **kwargs: Passed to ``FiniteMDP`` (``states``, ``actions``, ``terminal``, ``initial``, ...).

    Returns:
        The model with ``allowed`` marking the feasible pairs (``None`` when all are). An
        infeasible pair's row and reward are never used; they are stored as a self-loop with
        reward 0.

    Raises:
        ValueError: For a state with no feasible action (naming it), a pair given twice, indices
            out of range, ``+inf`` or NaN rewards, or shapes that do not match, each named.
    """
    from bellkit.mdp.model import FiniteMDP

    if (s_indices is None) != (a_indices is None):
        raise ValueError("give both s_indices and a_indices (the pair form), or neither (the product form)")
    if s_indices is None:
        T, R_sa, allowed = _product_form(R, Q)
    else:
        T, R_sa, allowed = _pair_form(R, Q, s_indices, a_indices)
    return FiniteMDP(T, R_sa, beta, allowed=None if allowed.all() else allowed, **kwargs)


def _product_form(R: Any, Q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    R_arr = np.asarray(R, dtype=np.float64)
    if R_arr.ndim != 2:
        raise ValueError(f"R must be (S, A) in the product form (R[s, a]); got shape {R_arr.shape}")
    S, A = R_arr.shape
    Q_arr = np.asarray(Q.toarray() if sp.issparse(Q) else Q, dtype=np.float64)
    if Q_arr.shape != (S, A, S):
        raise ValueError(f"Q must be (S, A, S) = ({S}, {A}, {S}) in the product form; got {Q_arr.shape}")
    bad = np.argwhere(np.isnan(R_arr) | (R_arr == np.inf))
    if bad.size:
        s, a = (int(i) for i in bad[0])
        raise ValueError(f"R[{s}, {a}] = {R_arr[s, a]}; rewards are finite, or -inf for an infeasible action")
    allowed = np.isfinite(R_arr)
    _require_feasible(allowed, "every R[s, a] is -inf")
    T = Q_arr.copy()
    blocked = np.argwhere(~allowed)
    T[blocked[:, 0], blocked[:, 1], :] = 0.0
    T[blocked[:, 0], blocked[:, 1], blocked[:, 0]] = 1.0
    return T, np.where(allowed, R_arr, 0.0), allowed


def _pair_form(R: Any, Q: Any, s_indices: Any, a_indices: Any) -> tuple[Any, np.ndarray, np.ndarray]:
    s_idx, a_idx = _indices(s_indices, "s_indices"), _indices(a_indices, "a_indices")
    L = s_idx.size
    if a_idx.size != L:
        raise ValueError(f"s_indices has {L} pairs and a_indices {a_idx.size}")
    R_arr = np.asarray(R, dtype=np.float64)
    if R_arr.shape != (L,):
        raise ValueError(f"R must be (L,) = ({L},) in the pair form (one reward per pair); got {R_arr.shape}")
    bad = np.flatnonzero(~np.isfinite(R_arr))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"R[{i}] = {R_arr[i]} for the pair (s={s_idx[i]}, a={a_idx[i]}); in the pair form a reward is "
            "finite and an infeasible pair is left out"
        )
    sparse_q = sp.issparse(Q)
    Q_rows: Any = sp.csr_array(Q) if sparse_q else np.asarray(Q, dtype=np.float64)
    if Q_rows.ndim != 2 or Q_rows.shape[0] != L:
        raise ValueError(f"Q must be (L, S) with L = {L} pairs in the pair form; got shape {Q_rows.shape}")
    S, A = int(Q_rows.shape[1]), int(a_idx.max()) + 1
    if S * A > _MAX_PAIRS:
        raise ValueError(
            f"{S} states x {A} actions (a_indices up to {A - 1}) is {S * A:,} state-action pairs; "
            f"at most {_MAX_PAIRS:,} fit in memory"
        )
    stored = (int(Q_rows.nnz) + S * A if sparse_q else S * A * S) * 8
    require_memory(S * A * 17 + stored, f"the model of QuantEcon's pair form ({S} states, {A} actions)")
    if s_idx.max() >= S:
        i = int(np.argmax(s_idx >= S))
        raise ValueError(f"s_indices[{i}] = {s_idx[i]} is not a state of Q's {S} columns (0..{S - 1})")
    flat = s_idx * A + a_idx
    seen, counts = np.unique(flat, return_counts=True)
    if (counts > 1).any():
        twice = int(seen[np.argmax(counts > 1)])
        raise ValueError(f"the pair (s={twice // A}, a={twice % A}) is given more than once")
    allowed = np.zeros(S * A, dtype=bool)
    allowed[flat] = True
    _require_feasible(allowed.reshape(S, A), "no pair (s, a) in s_indices and a_indices")
    R_sa = np.zeros(S * A)
    R_sa[flat] = R_arr
    missing = np.flatnonzero(~allowed)  # rows s*A + a of infeasible pairs: self-loops
    if sparse_q:
        coo = sp.coo_array(Q_rows)
        rows = np.concatenate([flat[coo.row], missing])
        cols = np.concatenate([coo.col, missing // A])
        vals = np.concatenate([coo.data.astype(np.float64), np.ones(missing.size)])
        T: Any = sp.csr_array((vals, (rows, cols)), shape=(S * A, S))
    else:
        dense = np.zeros((S * A, S))
        dense[flat] = Q_rows
        dense[missing, missing // A] = 1.0
        T = dense.reshape(S, A, S)
    return T, R_sa.reshape(S, A), allowed.reshape(S, A)


#: More state-action pairs than this cannot be indexed (and would not fit anyway).
_MAX_PAIRS = 2**40


def _indices(values: Any, name: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be a non-empty 1-D list of integers; got {np.asarray(values)!r}")
    if (arr < 0).any():
        i = int(np.argmax(arr < 0))
        raise ValueError(f"{name}[{i}] = {arr[i]} is negative")
    return arr.astype(np.int64)


def _require_feasible(allowed: np.ndarray, why: str) -> None:
    empty = np.flatnonzero(~allowed.any(axis=1))
    if empty.size:
        states = ", ".join(str(int(s)) for s in empty[:5]) + (", ..." if empty.size > 5 else "")
        raise ValueError(f"state {states} has no feasible action ({why})")


def to_quantecon(mdp: FiniteMDP, form: Literal["auto", "product", "pairs"] = "auto") -> QuantEconModel:
    """``DiscreteDP``'s arguments for ``mdp``: ``quantecon.markov.DiscreteDP(*to_quantecon(mdp))``.

    Args:
        mdp: The model.
        form: ``"product"`` (``R[s, a]``, dense ``Q[s, a, s']``), ``"pairs"`` (one row per allowed
            pair; CSR when the model is sparse), or ``"auto"``: the product form for a dense model,
            the pairs for a sparse one.

    Returns:
        A :class:`QuantEconModel`; a disallowed action is ``-inf`` (product form) or left out
        (pairs), a terminal state is absorbing with reward 0, and a uniform part is folded into
        the rows.

    Raises:
        ValueError: For an unknown ``form``, or a model too large for the form's dense arrays.
    """
    if form not in ("auto", "product", "pairs"):
        raise ValueError(f"form must be 'auto', 'product' or 'pairs', got {form!r}")
    S, A = mdp.n_states, mdp.n_actions
    allowed, R, T = _absorbing_terminals(mdp)
    if form == "product" or (form == "auto" and not mdp.is_sparse):
        require_memory(8 * S * A * S, "QuantEcon's product form Q[s, a, s'] (dense)")
        Q = _dense_rows(T, mdp).reshape(S, A, S)
        return QuantEconModel(np.where(allowed, R, -np.inf), Q, mdp.gamma)
    pairs = np.flatnonzero(allowed.ravel())
    if mdp.is_sparse and mdp.uniform is None:
        Q_sa: Any = sp.csr_array(T)[pairs]
    else:
        require_memory(8 * pairs.size * S, "QuantEcon's pair form Q[i, s'] (dense rows)")
        Q_sa = _dense_rows(T, mdp)[pairs]
        if mdp.is_sparse:
            Q_sa = sp.csr_array(Q_sa)
    return QuantEconModel(R.ravel()[pairs], Q_sa, mdp.gamma, pairs // A, pairs % A)


# ---------------------------------------------------------------------- pymdptoolbox
class PymdptoolboxModel(NamedTuple):
    """The arguments of pymdptoolbox's solvers: ``mdptoolbox.mdp.PolicyIteration(*model)``.

    Attributes:
        P: ``(A, S, S)`` (dense model) or a list of ``A`` scipy CSR ``(S, S)`` matrices (sparse).
        R: ``(S, A)`` expected rewards.
        discount: The discount.
    """

    P: Any
    R: np.ndarray
    discount: float


def to_pymdptoolbox(mdp: FiniteMDP) -> PymdptoolboxModel:
    """Pymdptoolbox's ``(P, R, discount)`` for ``mdp``; a terminal state becomes absorbing with reward 0.

    Raises:
        ValueError: If the model disallows an action somewhere (pymdptoolbox has no action masks;
            the message names a state), or is too large for dense ``P``.
    """
    if mdp.allowed is not None:
        s = int(np.flatnonzero(~mdp.allowed.all(axis=1) & ~mdp.terminal)[0])
        raise ValueError(
            f"pymdptoolbox has no action masks, and {mdp.state_label(s)!r} (state {s}) disallows an "
            "action; use to_quantecon, whose DiscreteDP marks infeasible actions"
        )
    S, A = mdp.n_states, mdp.n_actions
    _, R, T = _absorbing_terminals(mdp)
    if mdp.is_sparse and mdp.uniform is None:
        csr = sp.csr_array(T)
        rows = np.arange(S) * A
        return PymdptoolboxModel([sp.csr_matrix(csr[rows + a]) for a in range(A)], R, mdp.gamma)
    require_memory(8 * S * A * S, "pymdptoolbox's P[a, s, s'] (dense)")
    P = _dense_rows(T, mdp).reshape(S, A, S).transpose(1, 0, 2)
    return PymdptoolboxModel(np.ascontiguousarray(P), R, mdp.gamma)


def _absorbing_terminals(mdp: FiniteMDP) -> tuple[np.ndarray, np.ndarray, Any]:
    """``(allowed (S, A), R (S, A), T (S*A, S) flat)`` with each terminal state a zero-reward self-loop."""
    S, A = mdp.n_states, mdp.n_actions
    allowed = np.ones((S, A), dtype=bool) if mdp.allowed is None else np.array(mdp.allowed)
    R = np.array(mdp.R, dtype=np.float64)
    T: Any = mdp.T_flat
    terminal = np.flatnonzero(mdp.terminal)
    if terminal.size == 0:
        return allowed, R, T
    allowed[terminal] = True
    R[terminal] = 0.0
    rows = (terminal[:, None] * A + np.arange(A)[None, :]).ravel()
    if sp.issparse(T):
        keep = sp.csr_array(T).tolil()
        for r in rows:
            keep.rows[r], keep.data[r] = [int(r // A)], [1.0]
        T = sp.csr_array(keep)
    else:
        T = np.array(T)
        T[rows] = 0.0
        T[rows, rows // A] = 1.0
    return allowed, R, T


def _dense_rows(T: Any, mdp: FiniteMDP) -> np.ndarray:
    """The full rows ``(S*A, S)``: ``T`` dense, plus the uniform part (absorbing terminal rows have none)."""
    rows = T.toarray() if sp.issparse(T) else np.array(T, dtype=np.float64)
    if mdp.uniform is not None:
        u = np.array(mdp.uniform)
        A = mdp.n_actions
        u[(np.flatnonzero(mdp.terminal)[:, None] * A + np.arange(A)).ravel()] = 0.0
        rows = rows + u[:, None] / mdp.n_states
    return np.asarray(rows)
