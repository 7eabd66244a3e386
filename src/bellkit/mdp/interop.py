"""Models in other libraries' layouts: pymdptoolbox's ``P[a, s, s']`` and its reward forms.

bellkit's layout is ``T[s, a, s']`` (dense ``(S, A, S)``, or sparse ``(S*A, S)`` with row ``s*A + a``)
and ``R[s, a]``. pymdptoolbox (and MDPtoolbox for MATLAB/R) put the action first: ``P`` is an
``(A, S, S)`` array or a list of ``A`` matrices ``(S, S)``, dense or sparse. When ``S == A`` the two
layouts have the same shape, so ``FiniteMDP(P, R, gamma)`` cannot tell them apart: convert with
:func:`from_pymdptoolbox`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

__all__ = ["from_pymdptoolbox"]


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
