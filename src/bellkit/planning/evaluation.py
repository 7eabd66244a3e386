"""Policy evaluation: solve the linear Bellman equations ``(I - gamma T_pi) V = R_pi``, or sweep them.

:class:`PolicyEvaluator` solves one model's equations for policy after policy (policy iteration):
it picks the solver by size and structure, starts iterative solves from the previous solution and
remembers when an iterative solve had to give way to a factorisation.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from bellkit._types import FloatArray
from bellkit.mdp.model import FiniteMDP
from bellkit.planning._common import finite_mdp_only
from bellkit.planning.bellman import check_policy, policy_model, policy_uniform
from bellkit.specs import check_count

__all__ = [
    "DENSE_SOLVE_LIMIT",
    "EvaluationMethod",
    "PolicyEvaluator",
    "evaluate_policy",
    "iterative_policy_evaluation",
]

#: Up to this many non-terminal states the equations are solved densely (LAPACK).
DENSE_SOLVE_LIMIT = 2000

#: Relative residual required of the iterative solver (then checked).
_ITERATIVE_RTOL = 1e-13

#: BiCGSTAB iterations allowed before a sparse LU factorisation takes over.
_ITERATIVE_BUDGET = 1000

EvaluationMethod = Literal["auto", "dense", "direct", "iterative", "acyclic"]
_METHODS = ("auto", "dense", "direct", "iterative", "acyclic")


@finite_mdp_only
def evaluate_policy(mdp: FiniteMDP, policy: Any, method: EvaluationMethod = "auto") -> FloatArray:
    """The exact value ``V^pi`` of a policy, from the lecture's Bellman equations.

    ``V^pi(s) = R(s, pi(s)) + gamma * sum_s' T(s, pi(s), s') V^pi(s')`` is linear in ``V^pi``;
    this solves ``(I - gamma T_pi) V = R_pi`` on the non-terminal states (terminal states have
    value 0). With ``gamma = 1`` the chain may never terminate from some states. A set of states
    the policy never leaves (a closed recurrent class) has value 0 if it collects no reward; if
    it collects reward forever its value is infinite and this raises ``ValueError`` naming a state
    in it, instead of failing on a singular matrix.

    Args:
        mdp: The model.
        policy: Deterministic ``(S,)`` action indices or stochastic ``(S, A)`` probabilities.
        method: How to solve (see :class:`PolicyEvaluator`): ``"dense"`` (LAPACK), ``"direct"``
            (sparse LU), ``"iterative"`` (BiCGSTAB to a relative residual of 1e-13, checked,
            falling back to sparse LU), ``"acyclic"`` (substitution in topological order; falls
            back to ``"auto"``'s choice when the policy's graph has a cycle), or ``"auto"``.

    Returns:
        ``V^pi``, shape ``(S,)``.

    Raises:
        ValueError: If the policy or ``method`` is malformed, or at ``gamma = 1`` the policy
            collects reward forever.
    """
    return PolicyEvaluator(mdp, method)(policy)


class PolicyEvaluator:
    """Exact policy evaluation for one model, policy after policy.

    ``"auto"`` chooses, for each policy:

    1. for a sparse model whose policy's successor graph has no cycle apart from self-loops
       (shortest-path and grid problems, finite horizons unrolled): substitution in topological
       order, O(nnz) and exact however close ``gamma`` is to 1 (finding a cycle costs O(nnz) too);
    2. up to 2000 non-terminal states: a dense LU solve (LAPACK);
    3. otherwise BiCGSTAB started from the previous policy's values, to a relative residual of
       1e-13 within 1000 iterations (fast-mixing models converge in a few dozen); when it fails
       (slowly mixing chains, ``gamma`` near 1) a sparse LU factorisation (SuperLU, COLAMD
       ordering) solves it, and later policies go straight to the factorisation.

    At ``gamma = 1`` a cyclic graph goes straight to the factorisation.

    Args:
        mdp: The model.
        method: ``"auto"``, or one solver for every policy: ``"dense"``, ``"direct"``,
            ``"iterative"`` or ``"acyclic"``.

    Raises:
        ValueError: For an unknown ``method``.
    """

    def __init__(self, mdp: FiniteMDP, method: EvaluationMethod = "auto") -> None:
        if method not in _METHODS:
            raise ValueError(f"method must be one of {', '.join(map(repr, _METHODS))}; got {method!r}")
        self.mdp = mdp
        self.method: EvaluationMethod = method
        self._previous: FloatArray | None = None
        self._factorise = method == "direct"
        self.solvers_used: list[str] = []
        """The solver each call used (``"dense"``, ``"acyclic"``, ``"iterative"``, ``"direct"``)."""

    def __call__(self, policy: Any, atol: float | None = None) -> FloatArray:
        """``V^pi`` of ``policy``.

        Args:
            policy: Deterministic ``(S,)`` or stochastic ``(S, A)`` policy.
            atol: For inexact policy iteration: an iterative solve may stop once the residual
                of the equations is at most ``atol`` (2-norm); the other solvers are exact.

        Raises:
            ValueError: As :func:`evaluate_policy`.
        """
        mdp = self.mdp
        S, gamma = mdp.n_states, mdp.gamma
        det, _ = check_policy(mdp, policy)
        if det is not None and mdp.is_sparse:
            # Rows s*A + pi(s) of the model's T: the solvers that can read them in place do.
            rows = np.arange(S) * mdp.n_actions + det
            R_pi = np.asarray(mdp.R[np.arange(S), det], dtype=np.float64)
            source = _Rows(mdp.csr(), rows)
        else:
            T_pi, R_pi = policy_model(mdp, policy)
            source = _Rows(sp.csr_array(T_pi) if sp.issparse(T_pi) else T_pi, None)
        u_pi = policy_uniform(mdp, policy)
        solve = ~mdp.terminal
        if gamma == 1.0:
            T_pi = source.matrix()
            if u_pi.any() and not mdp.terminal.any():
                raise ValueError(
                    "at gamma = 1 a model with a uniform part and no terminal state has no finite values "
                    "unless every reward is 0; use gamma < 1"
                )
            recurrent = _recurrent_states(T_pi, mdp.terminal, leaks=u_pi > 0)
            earning = np.flatnonzero(recurrent & (R_pi != 0))
            if earning.size:
                s = int(earning[0])
                raise ValueError(
                    f"at gamma = 1 this policy's value is infinite or undefined: from state "
                    f"{mdp.state_label(s)} it never reaches a terminal state, and it keeps collecting "
                    f"reward (R_pi = {R_pi[s]:g} there). Use gamma < 1 or a policy that terminates."
                )
            solve &= ~recurrent
        V = np.zeros(S)
        idx = np.flatnonzero(solve)
        if idx.size == 0:
            self._previous = V
            return V
        b = np.where(solve, R_pi, 0.0)
        rhs = [b] if not u_pi.any() else [b, np.where(solve, u_pi, 0.0)]
        xs = self._solve(source, ~solve, idx, rhs, atol)
        if len(xs) == 1:
            V = xs[0]
        else:
            # The uniform part of T_pi is rank one, u_pi 1^T / S: solve with it by Sherman-Morrison.
            # (I - gamma T) V = b + gamma u m, where m = sum(V) / S; so V = x + gamma m y with
            # (I - gamma T) x = b, (I - gamma T) y = u, and m = (sum x / S) / (1 - gamma sum y / S).
            x, y = xs
            m = (x.sum() / S) / (1.0 - gamma * y.sum() / S)
            V = x + gamma * m * y
        V[~solve] = 0.0
        self._previous = V
        return V

    def _solve(
        self, source: _Rows, fixed: np.ndarray, idx: np.ndarray, rhs: list[FloatArray], atol: float | None
    ) -> list[FloatArray]:
        """Solutions ``x`` of ``(I - gamma T_pi) x = r`` on ``idx`` (0 on ``fixed``), one per ``r``."""
        gamma, method = self.mdp.gamma, self.method
        if method == "acyclic" or (method == "auto" and self.mdp.is_sparse):
            xs = _acyclic(source, fixed, rhs, gamma)
            if xs is not None:
                return self._used("acyclic", xs)
        if method == "dense" or (method in ("auto", "acyclic") and idx.size <= DENSE_SOLVE_LIMIT):
            return self._used("dense", _dense(source.matrix(), idx, rhs, gamma))
        T = source.matrix()
        M = sp.csc_array(sp.eye_array(idx.size) - gamma * sp.csr_array(T[idx][:, idx]))
        if method == "iterative" or (not self._factorise and gamma < 1 and method in ("auto", "acyclic")):
            xs = self._iterative(M, idx, rhs, atol)
            if xs is not None:
                return self._used("iterative", xs)
            self._factorise = method != "iterative"
        import scipy.sparse.linalg as spla

        lu = spla.splu(M, permc_spec="COLAMD")
        out = []
        for r in rhs:
            x = np.zeros(fixed.size)
            x[idx] = lu.solve(r[idx])
            out.append(x)
        return self._used("direct", out)

    def _iterative(
        self, M: Any, idx: np.ndarray, rhs: list[FloatArray], atol: float | None
    ) -> list[FloatArray] | None:
        import scipy.sparse.linalg as spla

        out = []
        for i, r in enumerate(rhs):
            b = r[idx]
            warm = self._previous is not None and i == 0
            x0 = self._previous[idx] if warm and self._previous is not None else b.copy()
            tol = _ITERATIVE_RTOL * float(np.linalg.norm(b)) if atol is None else atol
            x, info = spla.bicgstab(M, b, x0=x0, rtol=0.0, atol=tol, maxiter=_ITERATIVE_BUDGET)
            resid = float(np.linalg.norm(M @ x - b))
            if atol is None:
                ok = info == 0 and float(np.abs(M @ x - b).max()) <= 1e-10 * max(1.0, float(np.abs(b).max()))
            else:
                ok = resid <= atol
            if not ok:
                return None
            full = np.zeros(r.size)
            full[idx] = x
            out.append(full)
        return out

    def _used(self, name: str, xs: list[FloatArray]) -> list[FloatArray]:
        self.solvers_used.append(name)
        return xs


def _dense(T_pi: Any, idx: np.ndarray, rhs: list[FloatArray], gamma: float) -> list[FloatArray]:
    import scipy.linalg

    sub = T_pi[idx][:, idx].toarray() if sp.issparse(T_pi) else np.asarray(T_pi)[np.ix_(idx, idx)]
    M = np.eye(idx.size) - gamma * sub
    B = np.stack([r[idx] for r in rhs], axis=1)
    X = scipy.linalg.solve(M, B, check_finite=False)
    out = []
    for j, r in enumerate(rhs):
        x = np.zeros(r.size)
        x[idx] = X[:, j]
        out.append(x)
    return out


class _Rows:
    """``T_pi`` as rows of a CSR matrix: ``rows[s]`` (``None``: row ``s``), or a dense array."""

    def __init__(self, T: Any, rows: np.ndarray | None) -> None:
        self.T, self.rows = T, rows

    def matrix(self) -> Any:
        """``T_pi`` itself (CSR, or dense when the model is)."""
        return self.T if self.rows is None else sp.csr_array(self.T[self.rows])

    def csr(self) -> tuple[Any, np.ndarray]:
        """CSR arrays and the row of each state, for the compiled solver."""
        T = self.T if sp.issparse(self.T) else sp.csr_array(np.asarray(self.T))
        rows = np.arange(T.shape[1]) if self.rows is None else self.rows
        return T, rows


def _acyclic(
    source: _Rows, fixed: np.ndarray, rhs: list[FloatArray], gamma: float
) -> list[FloatArray] | None:
    """Substitution in topological order (``None`` when the policy's graph has a cycle)."""
    from bellkit.planning._kernels import acyclic_policy_solve

    T, rows = source.csr()
    out = []
    for r in rhs:
        x = np.empty(r.size)
        args = (T.indptr, T.indices, T.data, rows, np.ascontiguousarray(r), gamma, fixed, x)
        if not acyclic_policy_solve(*args):
            return None
        out.append(x)
    return out


@finite_mdp_only
def iterative_policy_evaluation(
    mdp: FiniteMDP, policy: Any, sweeps: int, initial: FloatArray | None = None
) -> FloatArray:
    """``V_k``: ``sweeps`` synchronous sweeps of ``V <- R_pi + gamma T_pi V`` from ``V_0``.

    Sutton & Barto's iterative policy evaluation (Section 4.1, the two-array version shown in their
    Figure 4.1): ``V_{k+1}(s) = sum_a pi(a|s) [R(s, a) + gamma sum_s' T(s, a, s') V_k(s')]``,
    with terminal states held at 0. As ``k -> inf``, ``V_k -> V^pi`` (:func:`evaluate_policy`).

    Args:
        mdp: The model.
        policy: Deterministic ``(S,)`` or stochastic ``(S, A)`` policy.
        sweeps: ``k >= 0``.
        initial: ``V_0`` (default 0).

    Returns:
        ``V_k``, shape ``(S,)``.

    Raises:
        ValueError: If ``sweeps`` is not a non-negative integer, or ``initial`` has the wrong shape.
    """
    sweeps = check_count("sweeps", sweeps, low=0)
    V = np.zeros(mdp.n_states) if initial is None else np.array(initial, dtype=np.float64)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"initial must have shape ({mdp.n_states},), got {V.shape}")
    T_pi, R_pi = policy_model(mdp, policy)
    return policy_sweeps(mdp, T_pi, R_pi, policy_uniform(mdp, policy), V, int(sweeps))


def policy_sweeps(
    mdp: FiniteMDP, T_pi: Any, R_pi: FloatArray, u_pi: FloatArray, V: FloatArray, m: int
) -> FloatArray:
    """``m`` sweeps of ``V <- R_pi + gamma (T_pi V + u_pi mean(V))``, 0 at terminal states."""
    terminal, gamma = mdp.terminal, mdp.gamma
    R_pi = np.where(terminal, 0.0, R_pi)
    V = np.where(terminal, 0.0, V)
    for _ in range(m):
        V = np.where(terminal, 0.0, R_pi + gamma * (T_pi @ V + u_pi * V.mean()))
    return np.asarray(V, dtype=np.float64)


def _recurrent_states(T_pi: Any, terminal: np.ndarray, leaks: np.ndarray) -> np.ndarray:
    """Non-terminal states in closed classes of the chain (never reach a terminal state).

    ``leaks`` marks states whose row has a uniform part: they can reach every state.
    """
    from scipy.sparse.csgraph import connected_components

    G = sp.csr_array(T_pi) if sp.issparse(T_pi) else sp.csr_array(np.asarray(T_pi))
    G = sp.csr_array(G > 0)
    # Edges into terminal states leave the chain: route them to a virtual absorbing node.
    n_comp, labels = connected_components(G, directed=True, connection="strong")
    coo = G.tocoo()
    leaves = labels[coo.row] != labels[coo.col]
    leaves |= terminal[coo.col]
    open_comp = np.zeros(n_comp, dtype=bool)
    open_comp[labels[coo.row[leaves]]] = True
    open_comp[labels[terminal]] = True
    open_comp[labels[leaks]] = True
    return np.asarray(~open_comp[labels] & ~terminal)
