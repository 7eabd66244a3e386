"""Text forms of step sizes and exploration, shared by the command line, sweep files and the API.

Both are :class:`bellkit.specs.Registry` objects; their constructors (``ConstantStep``, ``CountStep``,
``EpsilonGreedy``, ``Softmax``, ``UCB``) check the ranges, the same for text and for Python values.
"""

from __future__ import annotations

from typing import Any

from bellkit.specs import Form, Param, Registry
from bellkit.tabular.exploration import UCB, EpsilonGreedy, Softmax
from bellkit.tabular.schedules import SCHEDULES
from bellkit.tabular.step_sizes import ConstantStep, CountStep

__all__ = ["ALPHA", "EXPLORATION", "parse_alpha", "parse_exploration"]

EXPLORATION = Registry(
    "exploration",
    (
        Form(
            "",
            (Param("epsilon", SCHEDULES.parse, rest=True),),
            EpsilonGreedy,
            note="epsilon-greedy: a number in [0, 1], linear:START:END:STEPS or exp:START:END:DECAY",
        ),
        Form("softmax", (Param("temp", SCHEDULES.parse, rest=True),), Softmax, note="TEMP > 0 or a schedule"),
        Form("ucb", (Param("c"),), UCB, note="C >= 0"),
    ),
)
"""``0.1`` / ``linear:..`` / ``exp:..`` (epsilon-greedy), ``softmax:TEMP`` or ``ucb:C``."""

ALPHA = Registry(
    "step size",
    (
        Form("", (Param("alpha"),), ConstantStep, note="0 < ALPHA <= 1"),
        Form("count", (Param("omega", default=1.0),), CountStep, note="1/N^OMEGA, 0 < OMEGA <= 1"),
    ),
)
"""A number in (0, 1], or ``count[:OMEGA]`` for ``1 / N(s, a)^omega``."""


def parse_exploration(text: str) -> Any:
    """``0.1`` / ``linear:..`` / ``exp:..`` (epsilon-greedy), ``softmax:TEMP`` or ``ucb:C``.

    Raises:
        ValueError: Naming the spec and the allowed forms.
    """
    return EXPLORATION.parse(text)


def parse_alpha(text: str) -> Any:
    """A number, or ``count[:OMEGA]``.

    Raises:
        ValueError: Naming the spec and the allowed forms.
    """
    return ALPHA.parse(text)
