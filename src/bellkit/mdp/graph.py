"""Reachability on the transition graph, used to check that values are finite at gamma = 1."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order


def can_reach(graph: sp.csr_array, targets: np.ndarray, within: np.ndarray | None = None) -> np.ndarray:
    """States from which some target is reachable along the edges of ``graph``.

    Args:
        graph: Boolean adjacency ``(S, S)``, ``graph[s, s'] = True`` for an edge ``s -> s'``.
        targets: Boolean mask ``(S,)`` of target states (each reaches itself).
        within: Optional mask restricting the paths to these states (targets included).

    Returns:
        Boolean mask ``(S,)``.
    """
    g = sp.csr_array(graph, dtype=np.int8)
    if within is not None:
        keep = sp.diags_array(within.astype(np.int8), dtype=np.int8)
        g = sp.csr_array(keep @ g @ keep)
    return reachable_from(sp.csr_array(g.T), targets)  # reaching a target = reached from it, reversed


def reachable_from(graph: sp.csr_array, sources: np.ndarray) -> np.ndarray:
    """States reachable from some source along the edges of ``graph`` (sources included).

    Args:
        graph: Adjacency ``(S, S)``, nonzero ``graph[s, s']`` for an edge ``s -> s'``.
        sources: Boolean mask ``(S,)``.

    Returns:
        Boolean mask ``(S,)``.
    """
    n = graph.shape[0]
    if not sources.any():
        return np.zeros(n, dtype=bool)
    g = sp.csr_array(graph, copy=True)
    g.data = (g.data != 0).astype(np.int8)  # an edge wherever the weight is nonzero (0.3 is an edge)
    g.eliminate_zeros()
    src = np.flatnonzero(sources)
    extra = sp.csr_array(
        (np.ones(src.size, dtype=np.int8), (np.full(src.size, n), src)), shape=(n + 1, n + 1)
    )
    full = sp.csr_array(sp.block_diag([g, sp.csr_array((1, 1), dtype=np.int8)], format="csr") + extra)
    order = breadth_first_order(full, n, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n]


def reachable_under_policy(mdp: Any, policy: np.ndarray) -> np.ndarray:
    """States a deterministic ``policy`` can visit from the start distribution (terminals stop paths)."""
    S, A = mdp.n_states, mdp.n_actions
    rows = np.arange(S) * A + np.asarray(policy, dtype=np.int64)
    graph = sp.csr_array(mdp.csr()[rows])
    graph = sp.csr_array(sp.diags_array((~mdp.terminal).astype(np.float64)) @ graph)
    if mdp.uniform is not None and (mdp.uniform[rows][~mdp.terminal] > 0).any():
        spread = (mdp.uniform[rows] > 0) & ~mdp.terminal
        graph = sp.csr_array(graph + sp.csr_array(np.outer(spread, np.ones(S))))
    return reachable_from(graph, np.asarray(mdp.initial) > 0)
