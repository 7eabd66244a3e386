"""The pieces every notebook view is made of: short reprs, HTML tables and cards, colours, arrows.

bellkit's objects show themselves in Jupyter as pandas' and scikit-learn's do: a small HTML card
with no JavaScript (``_repr_html_``) and a one-line ``__repr__``. Every view is capped: a table
shows at most :data:`MAX_ROWS` rows and says how many it left out, and an array is summarised by
its dtype and shape in a repr, and by its mean and interval in a card, never printed whole.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Iterable, Sequence
from html import escape
from typing import Any, Literal

import numpy as np

__all__ = [
    "ARROWS",
    "MAX_ROWS",
    "HTMLView",
    "arrow",
    "card",
    "colour",
    "mean_pm",
    "num",
    "pm_text",
    "short_repr",
    "table",
]

MAX_ROWS = 20
"""The most rows any table in a notebook view shows."""

ARROWS = {
    "north": "↑",
    "up": "↑",
    "south": "↓",
    "down": "↓",
    "east": "→",
    "right": "→",
    "west": "←",
    "left": "←",
}
"""Arrow glyphs for action labels that name a direction (case-insensitive)."""

STYLE = (
    "<style>.bk table.bk-t{border-collapse:collapse;font-size:12px;margin:2px 0 6px 0;width:auto}"
    ".bk table.bk-t th,.bk table.bk-t td{border:1px solid #ccc;padding:2px 6px;text-align:right;"
    "line-height:1.3}"
    ".bk table.bk-t th{background:#f3f3f3}.bk table.bk-t caption{text-align:left;font-weight:bold}"
    ".bk table.bk-t td.bk-cell{text-align:center;min-width:3.2em}</style>"
)
"""One small stylesheet, scoped to ``.bk`` so it never restyles the rest of the notebook; the tables
carry a class, so themes that style bare tables (mkdocs-material's ``table:not([class])``) leave
them alone."""


def arrow(label: Hashable) -> str:
    """The arrow for an action label that names a direction, else the label itself."""
    text = str(label)
    return ARROWS.get(text.lower(), text)


def num(x: Any) -> str:
    """A number as a reader wants it: at most 4 decimals, no trailing zeros, escaped."""
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return f"{int(x):,}"
    value = float(x)
    if not np.isfinite(value):
        return escape(str(value))
    if value != 0 and (abs(value) >= 1e15 or abs(value) < 1e-4):
        return escape(f"{value:.4g}")
    if abs(value) >= 1000:  # large values: thousands separated, one decimal at most
        return f"{value:,.1f}".removesuffix(".0")
    return escape(np.format_float_positional(value, precision=4, unique=True, trim="-"))


def _field_repr(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"{value.dtype}{list(value.shape)}"
    if isinstance(value, tuple) and value and all(isinstance(x, np.ndarray) for x in value):
        return f"({len(value)} arrays)"
    if isinstance(value, (tuple, list)) and len(value) > 4:
        return f"({len(value)} items)" if isinstance(value, tuple) else f"[{len(value)} items]"
    if isinstance(value, (float, np.floating)):
        return num(value)
    text = repr(value)
    return text if len(text) <= 60 else f"{type(value).__name__}(...)"


def short_repr(obj: Any, fields: Iterable[str] | None = None) -> str:
    """A one-line repr of a dataclass: arrays as ``dtype[shape]``, long values elided.

    Args:
        obj: A dataclass instance.
        fields: The fields to show, in order (default: every field the dataclass shows in its repr).
    """
    names = list(fields) if fields is not None else [f.name for f in dataclasses.fields(obj) if f.repr]
    inner = ", ".join(f"{n}={_field_repr(getattr(obj, n))}" for n in names)
    return f"{type(obj).__name__}({inner})"


def table(
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    caption: str = "",
    total: int | None = None,
) -> str:
    """An HTML table of cells already escaped; at most :data:`MAX_ROWS` rows are shown.

    Args:
        header: Column titles (plain text, escaped here).
        rows: Cells as HTML (escape text with :func:`html.escape` or :func:`num`).
        caption: Plain-text caption.
        total: How many rows exist when ``rows`` is already cut (default ``len(rows)``).
    """
    n = len(rows) if total is None else total
    shown = rows[:MAX_ROWS]
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in shown)
    note = ""
    if n > len(shown):
        span = max(1, len(header))
        note = (
            f"<tr><td colspan='{span}' style='text-align:left'>... {n - len(shown):,} more of {n:,}</td></tr>"
        )
    cap = f"<caption>{escape(caption)}</caption>" if caption else ""
    return f"<table class='bk-t'>{cap}<tr>{head}</tr>{body}{note}</table>"


def card(title: str, facts: Sequence[tuple[str, str]], *parts: str) -> str:
    """A titled card: a two-column table of facts (values are HTML), then the given parts."""
    rows = "".join(f"<tr><th>{escape(k)}</th><td style='text-align:left'>{v}</td></tr>" for k, v in facts)
    head = f"<table class='bk-t'><caption>{escape(title)}</caption>{rows}</table>"
    return f"{STYLE}<div class='bk'>{head}{''.join(parts)}</div>"


def colour(value: float, low: float, high: float) -> tuple[str, str]:
    """Background and text colours for a heat-map cell (viridis), as CSS ``#rrggbb``."""
    from matplotlib import colormaps

    t = 0.5 if not high > low else (value - low) / (high - low)
    r, g, b, _ = colormaps["viridis"](float(np.clip(t, 0.0, 1.0)))
    text = "#000" if 0.299 * r + 0.587 * g + 0.114 * b > 0.55 else "#fff"
    return f"#{int(255 * r):02x}{int(255 * g):02x}{int(255 * b):02x}", text


class HTMLView:
    """An HTML fragment that a notebook displays (``_repr_html_``) and a terminal summarises."""

    __slots__ = ("html", "title")

    def __init__(self, html: str, title: str) -> None:
        self.html = html
        self.title = title

    def _repr_html_(self) -> str:
        return self.html

    def __repr__(self) -> str:
        return f"<{self.title}: an HTML view, {len(self.html):,} characters; display it in a notebook>"


def mean_pm(
    values: Any, method: Literal["t", "normal"] = "t", support: tuple[float, float] = (-np.inf, np.inf)
) -> str:
    """``0.53 ± 0.012`` over the finite values: the mean and its 95% half-width (``stats.mean_interval``).

    Where the interval reaches past ``support`` (the range the quantity can take), it is cut there
    (``stats.mean_bounds``) and shown by its ends: ``0.38 [0, 1]``.
    """
    from bellkit.stats import cut_to_support, mean_interval

    arr = np.asarray(values, dtype=np.float64).ravel()
    if not np.isfinite(arr).any():
        return "none"
    mean, half = (float(x) for x in mean_interval(arr, method=method))
    if not np.isfinite(half):
        return num(mean)
    low, high = (float(x) for x in cut_to_support(mean, half, support))
    return pm_text(mean, half, low, high)


def pm_text(
    mean: float, half: float, low: float, high: float, fmt: Callable[[float], str] | None = None
) -> str:
    """``m ± h``; or ``m [low, high]`` where the support cut the interval (an end inside ``m -+ h``)."""
    f = num if fmt is None else fmt
    if low > mean - half or high < mean + half:
        return f"{f(mean)} [{f(low)}, {f(high)}]"
    return f"{f(mean)} ± {f(half)}"
