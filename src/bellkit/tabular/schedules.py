"""Schedules for exploration rates, temperatures and the like: ``value(t)`` at step ``t``.

Each schedule is a frozen dataclass whose ``params()`` (``kind``, ``start``, ``end``, ``rate``) feed
the one formula, :func:`bellkit.tabular.step.schedule_value`, that both drivers evaluate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from bellkit.specs import Form, Param, Registry, check_number

__all__ = ["SCHEDULES", "Constant", "Exponential", "Linear", "Schedule", "parse_schedule"]


@dataclass(frozen=True)
class Constant:
    """The same value at every step."""

    value_: float
    """The value."""

    kind: ClassVar[int] = 0

    def __post_init__(self) -> None:
        check_number("schedule value", self.value_, finite=True)

    def value(self, t: int) -> float:
        """The value at step ``t``."""
        from bellkit.tabular.step import schedule_value  # the one formula (numba loads on first use)

        return float(schedule_value(*self.params(), t))

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value the schedule takes."""
        return (self.value_, self.value_)

    def params(self) -> tuple[int, float, float, float]:
        """``(kind, start, end, rate)`` for the compiled path."""
        return (self.kind, self.value_, self.value_, 0.0)


@dataclass(frozen=True)
class Linear:
    """From ``start`` to ``end`` linearly over ``steps`` steps, then ``end``."""

    start: float
    """Value at step 0."""
    end: float
    """Value from step ``steps`` on."""
    steps: int
    """Length of the ramp (at least 1)."""

    kind: ClassVar[int] = 1

    def __post_init__(self) -> None:
        check_number("START", self.start, finite=True)
        check_number("END", self.end, finite=True)
        check_number("STEPS", self.steps, low=1, integer=True)

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value the schedule takes."""
        return (min(self.start, self.end), max(self.start, self.end))

    def value(self, t: int) -> float:
        """The value at step ``t``."""
        from bellkit.tabular.step import schedule_value  # the one formula (numba loads on first use)

        return float(schedule_value(*self.params(), t))

    def params(self) -> tuple[int, float, float, float]:
        """``(kind, start, end, rate)`` for the compiled path."""
        return (self.kind, self.start, self.end, float(self.steps))


@dataclass(frozen=True)
class Exponential:
    """``max(end, start * decay**t)``."""

    start: float
    """Value at step 0."""
    end: float
    """Floor."""
    decay: float
    """Factor per step, in (0, 1]."""

    kind: ClassVar[int] = 2

    def __post_init__(self) -> None:
        check_number("START", self.start, finite=True)
        check_number("END", self.end, finite=True)
        check_number("DECAY", self.decay, low=0.0, high=1.0, low_open=True)

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value the schedule takes."""
        return (min(self.start, self.end), max(self.start, self.end))

    def value(self, t: int) -> float:
        """The value at step ``t``."""
        from bellkit.tabular.step import schedule_value  # the one formula (numba loads on first use)

        return float(schedule_value(*self.params(), t))

    def params(self) -> tuple[int, float, float, float]:
        """``(kind, start, end, rate)`` for the compiled path."""
        return (self.kind, self.start, self.end, self.decay)


Schedule = Constant | Linear | Exponential


def as_schedule(x: float | Schedule, name: str) -> Schedule:
    """A number becomes a :class:`Constant`; a schedule is returned as is.

    Raises:
        TypeError: For anything else.
    """
    if isinstance(x, (Constant, Linear, Exponential)):
        return x
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return Constant(check_number(name, x, finite=True))
    raise TypeError(f"{name} must be a number or a schedule (Constant, Linear, Exponential), got {x!r}")


SCHEDULES = Registry(
    "schedule",
    (
        Form("", (Param("value"),), Constant),
        Form("linear", (Param("start"), Param("end"), Param("steps", "int")), Linear),
        Form("exp", (Param("start"), Param("end"), Param("decay")), Exponential, aliases=("exponential",)),
    ),
)
"""Text forms of schedules: ``0.1``, ``linear:START:END:STEPS``, ``exp:START:END:DECAY``."""


def check_schedule(schedule: Schedule, name: str, low: float, high: float, low_open: bool = False) -> None:
    """Check that every value of ``schedule`` lies in ``[low, high]`` (``(low, high]`` if ``low_open``).

    Raises:
        ValueError: Naming the schedule and the allowed range.
    """
    for value in schedule.bounds():
        try:
            check_number(name, value, low=low, high=high, low_open=low_open)
        except ValueError as exc:
            if isinstance(schedule, Constant):
                raise
            raise ValueError(f"{exc} (in {schedule})") from None


def parse_schedule(text: str) -> Schedule:
    """Parse ``"0.1"``, ``"linear:1.0:0.05:10000"`` or ``"exp:1.0:0.01:0.999"``.

    Raises:
        ValueError: Naming the text that could not be parsed and the allowed forms.
    """
    result: Schedule = SCHEDULES.parse(text)
    return result
