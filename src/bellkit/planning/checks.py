"""Checks that the infinite-horizon problem is well posed before a solver starts."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from bellkit.mdp.graph import can_reach
from bellkit.mdp.model import FiniteMDP


def require_finite_values(mdp: FiniteMDP) -> None:
    """At ``gamma = 1``, refuse a model where some state's value cannot be finite.

    A state from which no terminal state can be reached under any policy, and from which a
    non-zero reward can still be collected, has no finite value: it raises ``ValueError``
    naming such a state. States that can never terminate but earn nothing have value 0.
    Works on the sparsity pattern of ``T`` (no dense ``S x S`` matrix). No-op for ``gamma < 1``.

    Raises:
        ValueError: Naming the first offending state.
    """
    if mdp.gamma < 1.0:
        return
    graph = mdp.successor_graph()
    # A state with a uniform part in some row reaches every state, terminal ones included.
    targets = mdp.terminal | (mdp.spreads_everywhere() if mdp.terminal.any() else False)
    stuck = ~can_reach(graph, targets)
    if not stuck.any():
        return
    allowed = mdp.allowed if mdp.allowed is not None else np.ones(mdp.R.shape, dtype=bool)
    earning = stuck & ((mdp.R != 0) & allowed).any(axis=1)
    if not earning.any():
        return
    bad = stuck & can_reach(graph, earning, within=stuck)
    s = int(np.flatnonzero(bad)[0])
    how = (
        "there are no terminal states" if not mdp.terminal.any() else "no terminal state is reachable from it"
    )
    raise ValueError(
        f"at gamma = 1 the value of state {mdp.state_label(s)} is not finite: {how} under any "
        "policy, yet non-zero reward can still be collected from it. Use gamma < 1, add terminal "
        "states, or use backward_induction for a finite horizon."
    )


#: At gamma = 1, value iteration and modified policy iteration test for divergence at these sweeps.
DIVERGENCE_CHECKS = frozenset(2**k for k in range(5, 40))


def positive_cycle(mdp: FiniteMDP, policy: np.ndarray) -> tuple[int, float] | None:
    """A state on a never-terminating cycle of positive average reward under ``policy``, if any.

    Looks at the closed classes of the Markov chain ``policy`` induces on the non-terminal states
    (strongly connected components that no transition leaves); a class with stationary
    distribution ``mu`` earns ``mu . r`` per step on average. A positive one means the policy's
    total reward, and so ``V*`` at gamma = 1, is unbounded. Returns ``(state, gain)`` or ``None``.
    """
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse.linalg import spsolve

    S, A = mdp.n_states, mdp.n_actions
    rows = np.arange(S) * A + np.asarray(policy, dtype=np.int64)
    P = sp.csr_array(mdp.csr()[rows])
    live = ~mdp.terminal
    leaks = np.zeros(S, dtype=bool)
    if mdp.uniform is not None:
        leaks = mdp.uniform[rows] > 0  # reaches every state, terminal ones included
    n, labels = connected_components(P, directed=True, connection="strong")
    coo = P.tocoo()
    edge = coo.data > 0
    src, dst = coo.row[edge], coo.col[edge]
    leaving = np.zeros(n, dtype=bool)
    leaving[labels[src][labels[src] != labels[dst]]] = True
    leaving[labels[leaks]] = True
    leaving[labels[~live]] = True
    r = mdp.R[np.arange(S), policy]
    for c in np.flatnonzero(~leaving):
        members = np.flatnonzero(labels == c)
        if not (r[members] > 0).any():
            continue
        Pc = sp.csr_array(P[members][:, members])
        M = sp.lil_array(sp.csr_array(Pc.T) - sp.eye_array(members.size))
        M[members.size - 1, :] = np.ones(members.size)
        b = np.zeros(members.size)
        b[-1] = 1.0
        mu = np.atleast_1d(spsolve(sp.csc_array(M), b))
        gain = float(mu @ r[members])
        if gain > 1e-12 * max(1.0, float(np.abs(r).max())):
            return int(members[np.argmax(r[members])]), gain
    return None


def raise_if_diverging(mdp: FiniteMDP, policy: np.ndarray, method: str, sweeps: int) -> None:
    """Raise ``ValueError`` naming a state when ``policy`` proves ``V*`` unbounded at gamma = 1.

    Raises:
        ValueError: If :func:`positive_cycle` finds a cycle (exact, not a heuristic).
    """
    found = positive_cycle(mdp, policy)
    if found is None:
        return
    s, gain = found
    raise ValueError(
        f"at gamma = 1 the values grow without bound ({method}, detected after {sweeps} iterations): from "
        f"state {mdp.state_label(s)} the policy can cycle forever without terminating, earning {gain:.6g} "
        "per step on average. Use gamma < 1, make the cycle terminate, or plan over a finite horizon "
        "(backward_induction)."
    )
