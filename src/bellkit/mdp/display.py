"""How a :class:`FiniteMDP` shows itself in a notebook: a small HTML summary, no JavaScript.

Small models (at most :data:`SMALL_PAIRS` state-action pairs) show ``R`` and each pair's
successors with their probabilities; larger ones show their sizes and the first labels only, so
the HTML stays under a few kilobytes whatever the model's size.
"""

from __future__ import annotations

from html import escape
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP

__all__ = ["SMALL_PAIRS", "mdp_html"]

SMALL_PAIRS = 64
"""Models with at most this many pairs ``S x A`` show ``T`` and ``R`` whole."""
_LABELS = 8
"""How many state labels a large model lists."""
_SUCCESSORS = 4
"""How many successors of a pair are listed (the most likely first)."""

_STYLE = (
    "<style>.bk-mdp table{border-collapse:collapse;font-size:12px}"
    ".bk-mdp th,.bk-mdp td{border:1px solid #ccc;padding:2px 6px;text-align:right}"
    ".bk-mdp th{background:#f3f3f3}.bk-mdp caption{text-align:left;font-weight:bold}</style>"
)


def _num(x: float) -> str:
    return escape(np.format_float_positional(float(x), precision=4, unique=True, trim="-"))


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
    parts = [_STYLE, "<div class='bk-mdp'>", f"<table><caption>FiniteMDP</caption>{rows}</table>"]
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
    return f"<table><caption>R(s, a) and T(s, a, .)</caption><tr><th>s</th>{head}</tr>{''.join(body)}</table>"
