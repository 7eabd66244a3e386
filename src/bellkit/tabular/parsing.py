"""Text forms of step sizes and exploration, shared by the command line, sweep files and the API.

Both are :class:`bellkit.specs.Registry` objects; their constructors (``ConstantStep``, ``CountStep``,
``EpsilonGreedy``, ``Softmax``, ``UCB``) check the ranges, the same for text and for Python values.
"""

from __future__ import annotations

from typing import Any

from bellkit.specs import Form, Param, Registry
from bellkit.tabular.exploration import UCB, EpsilonGreedy, Softmax
from bellkit.tabular.schedules import SCHEDULES, Constant, Exponential, Linear
from bellkit.tabular.step_sizes import ConstantStep, CountStep

__all__ = ["ALPHA", "EXPLORATION", "parse_alpha", "parse_exploration", "spec_text"]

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


def spec_text(value: Any) -> str:
    """The spec string that parses back to ``value``: the inverse of the parsers above.

    ``CountStep(0.6)`` is ``"count:0.6"``, ``EpsilonGreedy(Linear(1, 0.05, 500))`` is
    ``"linear:1.0:0.05:500"``, a ``UCB(2.0)`` ``"ucb:2.0"``; what files record, so that a saved
    configuration reads as the command line wrote it (and parses back to the same object).

    Raises:
        TypeError: For a value that has no spec form.
    """
    if isinstance(value, ConstantStep):
        return repr(float(value.alpha))
    if isinstance(value, CountStep):
        return f"count:{float(value.omega)!r}"
    if isinstance(value, Constant):
        return repr(float(value.value_))
    if isinstance(value, Linear):
        return f"linear:{float(value.start)!r}:{float(value.end)!r}:{int(value.steps)}"
    if isinstance(value, Exponential):
        return f"exp:{float(value.start)!r}:{float(value.end)!r}:{float(value.decay)!r}"
    if isinstance(value, EpsilonGreedy):
        return spec_text(value.epsilon)
    if isinstance(value, Softmax):
        return f"softmax:{spec_text(value.temperature)}"
    if isinstance(value, UCB):
        return f"ucb:{float(value.c)!r}"
    raise TypeError(f"{type(value).__name__} has no spec form")
