"""How a :class:`~bellkit.planning.Solution` shows itself in a notebook.

A card with how the planner stopped, then ``V`` and the policy: as a heat map of ``V`` with the
policy's arrows when the model's :class:`~bellkit.mdp.display.Layout` has a grid or a line (the
robot's line, the gridworlds, FrozenLake with ``solution.show(grid=(4, 4))``), and always as a
table (at most :data:`bellkit._display.MAX_ROWS` states). Plain HTML and inline CSS, no JavaScript.
"""

from __future__ import annotations

from html import escape
from typing import TYPE_CHECKING

import numpy as np

from bellkit._display import MAX_ROWS, arrow, card, colour, num, table

if TYPE_CHECKING:
    from bellkit.mdp.display import Layout
    from bellkit.planning.solution import Solution

__all__ = ["solution_html"]

_HEAT_CELLS = 400
"""The most cells a heat map draws (a larger grid shows the table only)."""


def _state(layout: Layout | None, s: int) -> str:
    return layout.states[s] if layout is not None and layout.states else str(s)


def _action(layout: Layout | None, a: int) -> str:
    return layout.actions[a] if layout is not None else str(a)


def _heat_map(solution: Solution, layout: Layout) -> str:
    """A table whose cells are coloured by ``V`` and hold the policy's arrow and the value."""
    assert layout.grid is not None
    rows, cols = layout.grid
    V = solution.V
    finite = V[np.isfinite(V)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 0.0)
    terminal = set(layout.terminal)
    body = []
    for r in range(rows):
        cells = []
        for c in range(cols):
            s = r * cols + c
            background, ink = colour(float(V[s]), low, high)
            mark = "■" if s in terminal else escape(arrow(_action(layout, int(solution.policy[s]))))
            tip = escape(f"state {_state(layout, s)}", quote=True)
            cells.append(
                f"<td class='bk-cell' title='{tip}' style='background:{background};color:{ink}'>"
                f"{mark}<br><small>{num(V[s])}</small></td>"
            )
        body.append(f"<tr>{''.join(cells)}</tr>")
    what = "V (colour) and the policy (arrows; ■ terminal)"
    if rows == 1 and layout.states:
        head = "".join(f"<th>{escape(x)}</th>" for x in layout.states)
        return f"<table class='bk-t'><caption>{what}</caption><tr>{head}</tr>{''.join(body)}</table>"
    return f"<table class='bk-t'><caption>{what}</caption>{''.join(body)}</table>"


def solution_html(solution: Solution, layout: Layout | None = None) -> str:
    """The notebook view of ``solution``; ``layout`` gives labels and where the states sit."""
    facts = [
        ("method", escape(solution.method)),
        ("criterion", escape(solution.criterion)),
        ("states", num(solution.V.shape[0])),
        ("iterations", num(solution.iterations)),
        (
            "stopped by",
            escape(f"{solution.stopping_rule} ({'converged' if solution.converged else 'not converged'})"),
        ),
    ]
    if solution.criterion == "average":
        facts += [("gain g", num(solution.gain)), ("gain bound", num(solution.gain_bound))]
    facts += [
        ("error bound on V", num(solution.error_bound)),
        ("policy gap bound", num(solution.policy_gap_bound)),
    ]
    parts = []
    S = solution.V.shape[0]
    if layout is not None and layout.grid is not None and S <= _HEAT_CELLS:
        parts.append(_heat_map(solution, layout))
    terminal = set(layout.terminal) if layout is not None else set()
    name = "h (bias)" if solution.criterion == "average" else "V"
    rows = [
        [
            escape(_state(layout, s)),
            num(solution.V[s]),
            "(terminal)" if s in terminal else escape(_action(layout, int(solution.policy[s]))),
        ]
        for s in range(min(S, MAX_ROWS))
    ]
    parts.append(table(["state", name, "policy"], rows, caption=f"{name} and the greedy policy", total=S))
    return card("Solution", facts, *parts)
