"""How a :class:`FiniteMDP` shows itself in a notebook: a small HTML summary, no JavaScript.

Small models (at most :data:`SMALL_PAIRS` state-action pairs) show ``R`` and each pair's
successors with their probabilities; larger ones show their sizes and the first labels only, so
the HTML stays under a few kilobytes whatever the model's size.

:class:`Layout` is what a view of values on the model needs (labels, terminal states, and where
the states sit: a grid, a line, or neither); the planners keep one in each ``Solution``.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from html import escape
from typing import TYPE_CHECKING

import numpy as np

from bellkit._display import STYLE
from bellkit._display import num as _num
from bellkit.specs import check_count

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP

__all__ = [
    "LINE_STATES",
    "SMALL_PAIRS",
    "SMALL_STATES",
    "Layout",
    "check_grid",
    "grid_from_labels",
    "layout_of",
    "mdp_html",
]

SMALL_PAIRS = 64
"""Models with at most this many pairs ``S x A`` show ``T`` and ``R`` whole."""
_LABELS = 8
"""How many state labels a large model lists."""
_SUCCESSORS = 4
"""How many successors of a pair are listed (the most likely first)."""

SMALL_STATES = 400
"""Models with at most this many states keep their labels in a :class:`Layout` (and draw as a grid)."""
LINE_STATES = 40
"""A model with no grid and at most this many states draws as a line of cells."""


@dataclass(frozen=True)
class Layout:
    """How to draw values on a model's states: labels, terminal states, and a grid or a line.

    Attributes:
        states: The state labels as text (empty for a model over :data:`SMALL_STATES` states).
        actions: The action labels as text.
        terminal: The terminal states' indices.
        grid: ``(rows, cols)`` when the states are a grid's cells in row-major order; ``(1, S)``
            for a small model drawn as a line; ``None`` for a table only.
    """

    states: tuple[str, ...]
    actions: tuple[str, ...]
    terminal: tuple[int, ...]
    grid: tuple[int, int] | None


def grid_from_labels(labels: tuple[Hashable, ...]) -> tuple[int, int] | None:
    """``(rows, cols)`` when the labels are exactly the cells ``(r, c)`` of a grid in row-major order."""
    cells: list[tuple[int, int]] = []
    for x in labels:
        if not (isinstance(x, tuple) and len(x) == 2 and all(isinstance(i, (int, np.integer)) for i in x)):
            return None
        cells.append((int(x[0]), int(x[1])))
    rows, cols = 1 + max(r for r, _ in cells), 1 + max(c for _, c in cells)
    return (rows, cols) if cells == [(r, c) for r in range(rows) for c in range(cols)] else None


def check_grid(grid: tuple[int, int], n_states: int) -> tuple[int, int]:
    """``grid`` as ``(rows, cols)`` of ints, checked to have one cell per state.

    Raises:
        ValueError: Naming the grid, if it is not two positive integers whose product is ``n_states``.
    """
    if isinstance(grid, (str, bytes)) or not hasattr(grid, "__len__") or len(grid) != 2:
        raise ValueError(f"grid must be (rows, cols), two positive integers; got {grid!r}")
    rows, cols = (check_count(f"grid {name}", g) for name, g in zip(("rows", "cols"), grid, strict=True))
    if rows * cols != n_states:
        raise ValueError(f"grid {(rows, cols)} must have one cell per state ({n_states:,}), as (rows, cols)")
    return rows, cols


def layout_of(mdp: FiniteMDP, grid: tuple[int, int] | None = None) -> Layout:
    """The :class:`Layout` of ``mdp``: ``grid`` when given, else one its labels say, else a line.

    Args:
        mdp: The model.
        grid: ``(rows, cols)`` of a grid whose cells are the states in row-major order (FrozenLake
            is ``(4, 4)``); ``None``: the model's own (``mdp.grid``, which the named models and
            FrozenLake carry), else one inferred from ``(row, col)`` state labels.

    Raises:
        ValueError: If ``grid`` does not have exactly one cell per state.
    """
    S = mdp.n_states
    grid = grid if grid is not None else mdp.grid
    if grid is not None:
        grid = check_grid(grid, S)
    small = S <= SMALL_STATES
    if grid is None and small and mdp.has_labels:
        grid = grid_from_labels(mdp.states)
    if grid is None and S <= LINE_STATES:
        grid = (1, S)
    terminal = tuple(int(s) for s in np.flatnonzero(mdp.terminal)[:SMALL_STATES])
    states = tuple(mdp.state_label(s) for s in range(S)) if small else ()
    return Layout(
        states, tuple(mdp.action_label(a) for a in range(mdp.n_actions)), terminal, grid if small else None
    )


def mdp_html(mdp: FiniteMDP) -> str:
    """The HTML summary of ``mdp``: sizes, discount, storage, labels, and ``T``/``R`` when small."""
    S, A = mdp.n_states, mdp.n_actions
    kind = f"sparse, {mdp.nnz:,} stored transitions" if mdp.is_sparse else "dense"
    if mdp.uniform is not None:
        kind += ", with a uniform part"
    facts = [
        ("states", f"{S:,}"),
        ("actions", f"{A:,}"),
        ("gamma", _num(mdp.gamma)),
        ("storage", escape(kind)),
        ("terminal states", f"{int(mdp.terminal.sum()):,}"),
    ]
    states = [mdp.state_label(s) for s in range(min(S, _LABELS))]
    more = f", ... ({S:,} in all)" if S > _LABELS else ""
    facts.append(("state labels", escape(", ".join(states)) + more))
    facts.append(("action labels", escape(", ".join(mdp.action_label(a) for a in range(min(A, _LABELS))))))
    rows = "".join(f"<tr><th>{k}</th><td style='text-align:left'>{v}</td></tr>" for k, v in facts)
    parts = [STYLE, "<div class='bk'>", f"<table class='bk-t'><caption>FiniteMDP</caption>{rows}</table>"]
    if S * A <= SMALL_PAIRS:
        parts.append(_small_tables(mdp))
    else:
        parts.append(
            f"<p>T and R are not shown: {S * A:,} pairs (the whole view is for at most {SMALL_PAIRS}).</p>"
        )
    parts.append("</div>")
    return "".join(parts)


def _small_tables(mdp: FiniteMDP) -> str:
    S, A = mdp.n_states, mdp.n_actions
    head = "".join(f"<th>{escape(mdp.action_label(a))}</th>" for a in range(A))
    body = []
    for s in range(S):
        cells = []
        for a in range(A):
            idx, p = mdp.transition_row(s, a)
            order = np.argsort(-p, kind="stable")[:_SUCCESSORS]
            succ = ", ".join(f"{escape(mdp.state_label(int(idx[k])))}: {_num(p[k])}" for k in order)
            if idx.size > _SUCCESSORS:
                succ += f", ... ({idx.size})"
            if mdp.uniform is not None:
                succ += f"; uniform {_num(mdp.uniform[s * A + a])}"
            cells.append(f"<td>R = {_num(mdp.R[s, a])}<br><small>{succ}</small></td>")
        label = escape(mdp.state_label(s)) + (" (terminal)" if mdp.terminal[s] else "")
        body.append(f"<tr><th>{label}</th>{''.join(cells)}</tr>")
    caption = "<caption>R(s, a) and T(s, a, .)</caption>"
    return f"<table class='bk-t'>{caption}<tr><th>s</th>{head}</tr>{''.join(body)}</table>"
