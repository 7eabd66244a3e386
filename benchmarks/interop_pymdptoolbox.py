"""Every input form of ``FiniteMDP.from_pymdptoolbox`` against pymdptoolbox itself (not a timing).

Run in the benchmark environment, which has pymdptoolbox (``make bench-interop``)::

    .bench-venv/bin/python benchmarks/interop_pymdptoolbox.py

For each layout of ``P`` (an ``(A, S, S)`` array, a list or tuple of dense matrices, a list of
scipy sparse matrices) and of ``R`` (``(S, A)``, ``(S,)``, ``(A, S, S)``, a list of ``A`` dense or
sparse ``(S, S)`` matrices, and the nested Python lists of each), on models with ``S == A`` (where
the layouts are ambiguous) and ``S != A``, it solves the model with pymdptoolbox's own
``PolicyIteration`` and with bellkit's ``policy_iteration`` and checks that ``V`` and the policy
agree. pymdptoolbox refuses nested-list ``R`` (it needs arrays); for those forms it is given the
array the list spells, which is what bellkit must read. Exits 1 on any disagreement.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp

import bellkit as bk


def _model(S: int, A: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random ``P[a, s, s']`` and transition rewards ``R[a, s, s']``."""
    rng = np.random.default_rng(seed)
    P = rng.random((A, S, S)) * (rng.random((A, S, S)) < 0.6)
    P[:, np.arange(S), rng.integers(0, S, S)] += 0.1  # every row has an entry
    P /= P.sum(axis=2, keepdims=True)
    return P, rng.normal(size=(A, S, S))


def _p_forms(P: np.ndarray) -> dict[str, Any]:
    return {
        "array (A, S, S)": P,
        "list of arrays": list(P),
        "tuple of arrays": tuple(P),
        "list of csr": [sp.csr_matrix(m) for m in P],
    }


def _r_forms(P: np.ndarray, R3: np.ndarray) -> dict[str, tuple[Any, Any]]:
    """``name -> (the form bellkit is given, the form pymdptoolbox is given)``."""
    R_sa = np.einsum("ast,ast->sa", P, R3)
    R_s = R_sa[:, 0].copy()
    return {
        "(S, A) array": (R_sa, R_sa),
        "(S,) array": (R_s, R_s),
        "(A, S, S) array": (R3, R3),
        "list of A dense (S, S)": (list(R3), R3),
        "list of A csr (S, S)": ([sp.csr_matrix(m) for m in R3], [sp.csr_matrix(m) for m in R3]),
        "nested list (S, A)": (R_sa.tolist(), R_sa),
        "nested list (S,)": (R_s.tolist(), R_s),
        "nested list (A, S, S)": (R3.tolist(), R3),
    }


def _as_expected_rewards(P: np.ndarray, R3: np.ndarray) -> dict[str, np.ndarray]:
    """Each reward form as the ``(S, A)`` array of expected rewards it spells (what pymdptoolbox is
    given where it refuses the form itself)."""
    A = P.shape[0]
    R_sa = np.einsum("ast,ast->sa", P, R3)
    per_state = np.repeat(R_sa[:, :1], A, axis=1)
    return {name: per_state if "(S,)" in name else R_sa for name in _r_forms(P, R3)}


def main() -> int:
    try:
        import mdptoolbox.mdp as mdp_tb
    except ImportError:
        print("pymdptoolbox is not installed here: run in .bench-venv (make bench-interop)", file=sys.stderr)
        return 2
    solve: Callable[..., Any] = mdp_tb.PolicyIteration
    failures = 0
    rows = 0
    refused: list[str] = []
    for S, A in ((3, 3), (4, 2), (2, 5)):
        P, R3 = _model(S, A, seed=S * 10 + A)
        for p_name, P_form in _p_forms(P).items():
            forms = _r_forms(P, R3)
            spelled = _as_expected_rewards(P, R3)
            for r_name, (R_ours, R_theirs) in forms.items():
                try:
                    theirs = solve(P_form, R_theirs, 0.9)
                except (ValueError, TypeError, AssertionError) as exc:  # a combination it refuses
                    refused.append(f"P {p_name} with R {r_name} ({type(exc).__name__}: {exc})")
                    theirs = solve(P, spelled[r_name], 0.9)
                theirs.run()
                ours = bk.policy_iteration(bk.FiniteMDP.from_pymdptoolbox(P_form, R_ours, 0.9))
                same_v = np.allclose(ours.V, np.asarray(theirs.V), atol=1e-9)
                same_pi = list(ours.policy) == list(theirs.policy)
                rows += 1
                if not (same_v and same_pi):
                    failures += 1
                    print(f"DIFFER S={S} A={A} P={p_name} R={r_name}: {ours.V} vs {theirs.V}")
    for line in refused:
        print(f"pymdptoolbox refuses {line}; compared with it on the (S, A) array that form spells")
    print(f"{rows - failures} of {rows} input forms agree with pymdptoolbox's PolicyIteration")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
