"""Step sizes ``alpha``: constant, or ``1 / N(s, a)^omega`` from the visit counts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from bellkit.specs import check_number

__all__ = ["ConstantStep", "CountStep", "StepSize", "as_step_size"]


@dataclass(frozen=True)
class ConstantStep:
    """``alpha`` at every update."""

    alpha: float
    """The step size, in (0, 1]."""

    kind: ClassVar[int] = 0

    def __post_init__(self) -> None:
        check_number("alpha", self.alpha, low=0.0, high=1.0, low_open=True)

    def value(self, n: int) -> float:
        """The step size at the ``n``-th visit of a pair (``n >= 1``)."""
        from bellkit.tabular.step import step_size  # the one formula (numba loads on first use)

        return float(step_size(*self.params(), n))

    def params(self) -> tuple[int, float]:
        """``(kind, parameter)`` for the compiled path."""
        return (self.kind, self.alpha)


@dataclass(frozen=True)
class CountStep:
    """``1 / N(s, a)^omega``, from the visits of each pair.

    ``omega = 1`` is the sample average; ``0.5 < omega <= 1`` satisfies the Robbins-Monro
    conditions under which Q-learning converges (Even-Dar and Mansour, 2003).
    """

    omega: float = 1.0
    """Exponent, in (0.5, 1] for convergence guarantees (any value in (0, 1] is accepted)."""

    kind: ClassVar[int] = 1

    def __post_init__(self) -> None:
        check_number("omega", self.omega, low=0.0, high=1.0, low_open=True)

    def value(self, n: int) -> float:
        """The step size at the ``n``-th visit of a pair (``n >= 1``)."""
        from bellkit.tabular.step import step_size  # the one formula (numba loads on first use)

        return float(step_size(*self.params(), n))

    def params(self) -> tuple[int, float]:
        """``(kind, parameter)`` for the compiled path."""
        return (self.kind, self.omega)


StepSize = ConstantStep | CountStep


def as_step_size(alpha: float | StepSize) -> StepSize:
    """A number becomes :class:`ConstantStep`; a step size is returned as is.

    Raises:
        TypeError: For anything else.
    """
    if isinstance(alpha, (ConstantStep, CountStep)):
        return alpha
    if isinstance(alpha, (int, float)) and not isinstance(alpha, bool):
        return ConstantStep(float(alpha))
    raise TypeError(f"alpha must be a number, ConstantStep or CountStep, got {alpha!r}")
