"""The checks a :class:`~bellkit.mdp.model.FiniteMDP` runs once, when it is built.

Each raises naming the offending state, action or entry and the allowed form.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP

#: Absolute tolerance on ``sum_s' T[s, a, s'] == 1``.
ROW_SUM_TOLERANCE = 1e-8


def validated_T(mdp: FiniteMDP, T: Any) -> FloatArray | sp.csr_array:
    """``T`` checked against ``mdp``: dense ``(S, A, S)`` or CSR ``(S*A, S)``, finite, >= 0, rows sum to 1.

    A sparse ``T`` is copied unless its arrays are read-only already (see :func:`_taken_as_is`).
    """
    S, A = mdp.n_states, mdp.n_actions
    if sp.issparse(T):
        if T.shape != (S * A, S):
            raise ValueError(
                f"sparse T must have shape (S*A, S) = ({S * A}, {S}) to match R of shape "
                f"({S}, {A}); got {T.shape}"
            )
        if _taken_as_is(T):
            T = (
                T
                if isinstance(T, sp.csr_array)
                else sp.csr_array((T.data, T.indices, T.indptr), shape=T.shape)
            )
        else:
            T = sp.csr_array(T, dtype=np.float64, copy=True)
            T.sum_duplicates()
            T.sort_indices()
        _refuse_non_finite(mdp, T, "T", "probabilities")
        if T.nnz and T.data.min() < 0:
            k = int(np.argmin(T.data))
            row = int(np.searchsorted(T.indptr, k, side="right") - 1)
            raise ValueError(
                f"T[{mdp._where(row // A, row % A)}, next {T.indices[k]}] = {T.data[k]} is negative; "
                "probabilities must be >= 0"
            )
        sums = np.asarray(T.sum(axis=1)).ravel()
        for arr in (T.data, T.indices, T.indptr):
            arr.flags.writeable = False
        check_row_sums(mdp, sums)
        return T
    T_arr = as_float_array(T, "T")
    if T_arr.shape != (S, A, S):
        hint = ""
        if T_arr.shape == (A, S, S):
            hint = "; this is pymdptoolbox's P[a, s, s'] layout: use FiniteMDP.from_pymdptoolbox(P, R, gamma)"
        raise ValueError(
            f"dense T must have shape (S, A, S) = ({S}, {A}, {S}) (T[s, a, s'] = P(s' | s, a)) to "
            f"match R of shape ({S}, {A}); got {T_arr.shape}{hint}"
        )
    check_finite(T_arr, "T", mdp)
    if T_arr.min() < 0:
        s, a, s2 = np.unravel_index(int(np.argmin(T_arr)), T_arr.shape)
        raise ValueError(
            f"T[{mdp._where(int(s), int(a))}, next {int(s2)}] = {T_arr[s, a, s2]} is negative; "
            "probabilities must be >= 0"
        )
    check_row_sums(mdp, T_arr.sum(axis=2).ravel())
    return frozen(T_arr)


def _refuse_non_finite(mdp: FiniteMDP, M: sp.csr_array, name: str, what: str) -> None:
    """Raise naming the first non-finite entry of ``M`` (CSR ``(S*A, S)``): state, action, next state."""
    if M.nnz and not np.isfinite(M.data).all():
        k = int(np.flatnonzero(~np.isfinite(M.data))[0])
        row = int(np.searchsorted(M.indptr, k, side="right") - 1)
        A = mdp.n_actions
        where = f"{mdp._where(row // A, row % A)}, next {M.indices[k]}"
        raise ValueError(f"{name}[{where}] is {M.data[k]}; {what} must be finite")


def _taken_as_is(T: Any) -> bool:
    """Whether a sparse ``T`` can be stored without a copy: CSR, float64, canonical, all read-only.

    Read-only arrays cannot change under the model, so large generated models (``random_mdp``)
    are not duplicated; anything else is copied, so a caller's later edits never reach the model.
    """
    if T.format != "csr" or T.dtype != np.float64:
        return False
    arrays = (T.data, T.indices, T.indptr)
    return not any(a.flags.writeable for a in arrays) and bool(T.has_canonical_format)


def check_row_sums(mdp: FiniteMDP, sums: np.ndarray) -> None:
    """Raise naming the first row of ``T`` (with its uniform part) that does not sum to 1."""
    if mdp.uniform is not None:
        sums = sums + mdp.uniform
    bad = np.flatnonzero(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE)
    if bad.size:
        row = int(bad[0])
        s, a = divmod(row, mdp.n_actions)
        more = f" ({bad.size - 1} more rows too)" if bad.size > 1 else ""
        raise ValueError(
            f"T[{mdp._where(s, a)}, :] sums to {float(sums[row]):.12g}, not 1 "
            f"(tolerance {ROW_SUM_TOLERANCE:g}){more}"
        )


def check_terminal(mdp: FiniteMDP, terminal: Any) -> np.ndarray:
    """The terminal mask ``(S,)`` from a mask or state indices."""
    S = mdp.n_states
    if terminal is None:
        return np.zeros(S, dtype=bool)
    arr = np.asarray(terminal)
    if arr.dtype == bool:
        if arr.shape != (S,):
            raise ValueError(f"terminal mask must have shape ({S},), got {arr.shape}")
        return arr.copy()
    arr = arr.ravel()
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise TypeError(f"terminal must be a boolean mask or state indices, got values of dtype {arr.dtype}")
    out = np.zeros(S, dtype=bool)
    for t in arr.tolist():
        if not 0 <= t < S:
            raise ValueError(f"terminal state index {t} is out of range 0..{S - 1}")
        out[t] = True
    return out


def check_uniform(mdp: FiniteMDP, uniform: Any) -> FloatArray | None:
    """The uniform-part weights ``(S*A,)`` in [0, 1], or ``None``."""
    if uniform is None:
        return None
    arr = as_float_array(uniform, "uniform")
    n = mdp.n_states * mdp.n_actions
    if arr.shape != (n,):
        raise ValueError(f"uniform must have shape (S*A,) = ({n},), got {arr.shape}")
    check_finite(arr, "uniform", mdp)
    bad = np.flatnonzero((arr < 0) | (arr > 1))
    if bad.size:
        s, a = divmod(int(bad[0]), mdp.n_actions)
        raise ValueError(f"uniform[{mdp._where(s, a)}] = {arr[bad[0]]} is outside [0, 1]")
    return arr


def check_transition_rewards(mdp: FiniteMDP, rewards: Any) -> sp.csr_array | None:
    """Transition rewards as read-only CSR ``(S*A, S)``, checked against ``R`` (their mean), or ``None``."""
    if rewards is None:
        return None
    S, A = mdp.n_states, mdp.n_actions
    if mdp.uniform is not None:
        raise ValueError("transition_rewards cannot be combined with a uniform part of T")
    if sp.issparse(rewards):
        if rewards.shape != (S * A, S):
            raise ValueError(
                f"sparse transition_rewards must have shape (S*A, S) = ({S * A}, {S}), got {rewards.shape}"
            )
        out = sp.csr_array(rewards, dtype=np.float64, copy=True)
    else:
        arr = as_float_array(rewards, "transition_rewards")
        if arr.shape != (S, A, S):
            raise ValueError(
                f"transition_rewards must have shape (S, A, S) = ({S}, {A}, {S}), got {arr.shape}"
            )
        out = sp.csr_array(arr.reshape(S * A, S))
    out.sum_duplicates()
    out.sort_indices()
    out.eliminate_zeros()
    _refuse_non_finite(mdp, out, "transition_rewards", "rewards")
    T = mdp._T if sp.issparse(mdp._T) else sp.csr_array(np.asarray(mdp._T).reshape(S * A, S))
    expected = np.asarray(sp.csr_array(T.multiply(out)).sum(axis=1)).ravel()
    R = mdp.R.ravel()
    bad = np.flatnonzero(np.abs(expected - R) > 1e-9 * np.maximum(1.0, np.abs(R)))
    if bad.size:
        s, a = divmod(int(bad[0]), A)
        raise ValueError(
            f"R[{mdp._where(s, a)}] = {R[bad[0]]:.12g} is not the expectation of its transition "
            f"rewards, {expected[bad[0]]:.12g}; R must be sum_s' T[s, a, s'] r(s, a, s')"
        )
    for arr_ in (out.data, out.indices, out.indptr):
        arr_.flags.writeable = False
    return out


def check_allowed(mdp: FiniteMDP, allowed: Any) -> np.ndarray | None:
    """The action mask ``(S, A)`` (``None``: every action allowed); each non-terminal state allows one."""
    if allowed is None:
        return None
    arr = np.asarray(allowed)
    if arr.dtype != bool or arr.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(
            f"allowed must be a boolean mask of shape ({mdp.n_states}, {mdp.n_actions}), "
            f"got dtype {arr.dtype} and shape {arr.shape}"
        )
    empty = np.flatnonzero(~arr.any(axis=1) & ~mdp.terminal)
    if empty.size:
        raise ValueError(f"{mdp._where(int(empty[0]))} is not terminal but allows no action")
    return None if arr.all() else arr.copy()


def check_initial(mdp: FiniteMDP, initial: Any) -> FloatArray:
    """The initial distribution ``(S,)``; default uniform over non-terminal states."""
    S = mdp.n_states
    if initial is None:
        free = ~mdp.terminal
        if not free.any():
            free = np.ones(S, dtype=bool)
        return np.asarray(free / free.sum(), dtype=np.float64)
    arr = as_float_array(initial, "initial")
    if arr.shape != (S,):
        raise ValueError(f"initial must have shape ({S},), got {arr.shape}")
    check_finite(arr, "initial", mdp)
    if arr.min() < 0:
        s = int(np.argmin(arr))
        raise ValueError(f"initial[{s}] = {arr[s]} is negative")
    if abs(arr.sum() - 1.0) > ROW_SUM_TOLERANCE:
        raise ValueError(f"initial sums to {float(arr.sum()):.12g}, not 1 (tolerance {ROW_SUM_TOLERANCE:g})")
    return arr.copy()


def frozen(arr: Any) -> Any:
    """``arr`` made read-only (arrays only), returned."""
    if isinstance(arr, np.ndarray):
        arr.flags.writeable = False
    return arr


def as_float_array(x: Any, name: str) -> FloatArray:
    """A float64 copy of ``x``; ``TypeError`` naming ``name`` if it is not numeric."""
    try:
        arr = np.array(x, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of numbers: {exc}") from None
    return arr


def check_gamma(gamma: Any) -> float:
    """``gamma`` as a float in [0, 1]."""
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise TypeError(f"gamma must be a number in [0, 1], got {gamma!r}") from None
    if not 0.0 <= g <= 1.0:  # also rejects nan
        raise ValueError(f"gamma must be in [0, 1], got {gamma!r}")
    return g


def check_finite(arr: np.ndarray, name: str, mdp: FiniteMDP) -> None:
    """Raise naming the first non-finite entry of ``arr`` (by state and action for ``R`` and ``T``)."""
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = ", ".join(map(str, idx))
        if name in ("R", "T") and len(idx) >= 2:
            where = mdp._where(idx[0], idx[1]) + (f", next {idx[2]}" if len(idx) == 3 else "")
        raise ValueError(f"{name}[{where}] is {arr[idx]}; values must be finite")


#: The largest value bound a model may have: sqrt of float64's max, so that products and sums of
#: values (residuals, spans, the LP's and LAPACK's intermediate terms) stay finite.
VALUE_LIMIT = 1e150


def check_value_scale(R: np.ndarray, gamma: float, n_states: int, mdp: FiniteMDP) -> None:
    """Refuse rewards whose values could overflow: ``max|R| / (1 - gamma)`` (``max|R| S`` at gamma = 1).

    At ``gamma = 1`` the bound is per state visited once; longer episodes are caught when a planner
    finds its values non-finite.
    """
    r_max = float(np.abs(R).max(initial=0.0))
    if gamma < 1:
        bound, form = r_max / (1.0 - gamma), f"max|R| / (1 - gamma) = {r_max:g} / {1.0 - gamma:g}"
    else:
        bound, form = r_max * n_states, f"max|R| x S = {r_max:g} x {n_states}"
    if not bound <= VALUE_LIMIT:
        idx = tuple(int(i) for i in np.unravel_index(int(np.abs(R).argmax()), R.shape))
        raise ValueError(
            f"R[{mdp._where(idx[0], idx[1])}] = {R[idx]:g} bounds the values by {form} = {bound:g}, "
            f"past {VALUE_LIMIT:g}: they would overflow float64; rescale the rewards"
        )


def check_labels(labels: Sequence[Hashable] | None, n: int, name: str) -> tuple[Hashable, ...] | None:
    """``n`` distinct hashable labels (lists become tuples), or ``None``."""
    if labels is None:
        return None
    out = tuple(hashable(x) for x in labels)
    if len(out) != n:
        raise ValueError(f"{name} has {len(out)} labels but the model has {n} {name}")
    label_index(out, name)
    return out


def hashable(x: Any) -> Hashable:
    """A label as stored: lists become tuples, numpy scalars Python ones."""
    if isinstance(x, list):
        return tuple(hashable(v) for v in x)
    value: Hashable = x.item() if isinstance(x, np.generic) else x
    return value


def label_index(labels: Sequence[Hashable], name: str) -> dict[Hashable, int]:
    """``{label: position}``; raises on a repeated or unhashable label."""
    index: dict[Hashable, int] = {}
    for i, lab in enumerate(labels):
        try:
            if lab in index:
                raise ValueError(f"{name} label {lab!r} appears twice (positions {index[lab]} and {i})")
        except TypeError:
            raise TypeError(f"{name} label {lab!r} is not hashable") from None
        index[lab] = i
    return index


def lookup(index: Mapping[Hashable, int], label: Hashable, what: str) -> int:
    """The position of state ``label``; raises naming ``what`` and the known states."""
    if label not in index:
        raise ValueError(f"{what} names unknown state {label!r}; states are {list(index)}")
    return index[label]
