"""Text forms of step sizes and exploration, shared by the command line and sweep files."""

from __future__ import annotations

from typing import Any


def parse_exploration(text: str) -> Any:
    """``0.1`` / ``linear:..`` / ``exp:..`` (epsilon-greedy), ``softmax:TEMP`` or ``ucb:C``."""
    from bellkit.tabular import UCB, Softmax, parse_schedule

    head, _, rest = text.partition(":")
    if head == "softmax":
        return Softmax(parse_schedule(rest))
    if head == "ucb":
        try:
            return UCB(float(rest))
        except ValueError:
            raise ValueError(f"cannot parse {text!r}; use ucb:C with a number C") from None
    return parse_schedule(text)


def parse_alpha(text: str) -> Any:
    """A number, or ``count:OMEGA``."""
    from bellkit.tabular import CountStep

    if text.startswith("count"):
        _, _, omega = text.partition(":")
        try:
            return CountStep(float(omega) if omega else 1.0)
        except ValueError as exc:
            raise ValueError(f"cannot parse alpha {text!r}: {exc}") from None
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"cannot parse alpha {text!r}; use a number or count:OMEGA") from None
