"""What every off-policy estimate shares: its type, its per-unit terms, their intervals, the spec list.

A unit is a logged round of a bandit or a logged episode of an MDP. Every estimator of
:mod:`bellkit.ope.bandit` and :mod:`bellkit.ope.episodes` returns :class:`Terms`, one value per
unit, whose estimate is ``mean(direct) + sum(numer) / sum(denom)`` (``denom`` absent: the number
of units). From them come the estimate, its CLT interval (the delta method for a ratio) and a
percentile bootstrap over units, whose statistic may refit whatever was fitted on the units.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Any

import numpy as np

from bellkit._types import FloatArray, IntArray, Seed
from bellkit.seeding import make_rng
from bellkit.specs import Registry, check_count, check_number
from bellkit.stats import Interval, mean_interval

__all__ = [
    "Estimate",
    "Terms",
    "bootstrap_values",
    "check_interval",
    "parse_estimators",
    "percentile_interval",
    "relative_error",
    "warn_caller",
]


def warn_caller(message: str) -> None:
    """A ``RuntimeWarning`` attributed to the first caller outside :mod:`bellkit.ope`.

    Whether the user called :func:`bellkit.ope.evaluate` or the module's ``evaluate`` it hands to,
    the warning names the user's line.
    """
    frame: FrameType | None = sys._getframe(1)  # stacklevel 2: the frame that called this function
    level = 2
    while frame is not None and frame.f_globals.get("__name__", "").startswith("bellkit.ope"):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, RuntimeWarning, stacklevel=level)


@dataclass(frozen=True)
class Estimate(Interval):
    """An off-policy estimate: a :class:`~bellkit.stats.Interval` with the estimator that made it."""

    method: str = ""
    """Which estimator (its spec)."""
    parameter: float | None = None
    """The hyperparameter used (the one SLOPE chose, for ``...:slope``); ``None`` if it has none."""

    @classmethod
    def unknown(cls, method: str, confidence: float, value: float = float("nan")) -> Estimate:
        """An estimate (NaN by default) whose interval the data cannot give: NaN ends."""
        return cls(value, float("nan"), float("nan"), confidence, method)


@dataclass(frozen=True)
class Terms:
    """Per-unit terms of an estimate: ``mean(direct) + sum(numer) / sum(denom)``.

    ``numer`` absent: 0; ``denom`` absent: the number of units (an unnormalised estimator).
    """

    direct: FloatArray
    numer: FloatArray | None = None
    denom: FloatArray | None = None

    def value(self) -> float:
        """The estimate; NaN for a ratio whose weights sum to no more than 0 (no unit supports it)."""
        base = self.direct.mean()
        if self.numer is None:
            return float(base)
        if self.denom is None:
            return float(base + self.numer.sum() / self.direct.size)
        total = self.denom.sum()
        return float(base + self.numer.sum() / total) if total > 0 else float("nan")

    def influence(self) -> FloatArray:
        """Per-unit terms whose mean's CLT interval is the estimator's (the delta method for a ratio)."""
        if self.numer is None:
            return self.direct
        if self.denom is None:
            return np.asarray(self.direct + self.numer)
        ratio = self.numer.sum() / self.denom.sum()
        return np.asarray(self.direct + (self.numer - ratio * self.denom) / self.denom.mean())

    def half_width(self, confidence: float) -> float:
        """Half-width of the normal interval of the influence terms' mean (NaN for one unit)."""
        with np.errstate(over="ignore", invalid="ignore"):  # terms near the largest float: said as inf
            return float(mean_interval(self.influence(), confidence=confidence, method="normal")[1])

    def clt(self, method: str, confidence: float, parameter: float | None = None) -> Estimate:
        """The estimate with its CLT interval."""
        value = self.value()
        half = self.half_width(confidence)
        return Estimate(value, value - half, value + half, confidence, method, parameter)

    def values_of(self, idx: IntArray) -> FloatArray:
        """The estimate on each resample, the rows of ``idx`` ``(k, n)`` (units drawn with replacement)."""
        n = self.direct.size
        out = self.direct[idx].mean(axis=1)
        if self.numer is not None:
            den = self.denom[idx].sum(axis=1) if self.denom is not None else np.full(idx.shape[0], float(n))
            out = out + self.numer[idx].sum(axis=1) / den
        return np.asarray(out)


def bootstrap_values(
    n_units: int,
    statistic: Callable[[IntArray], Any],
    reps: int,
    seed: Seed,
    chunk: int = 1,
) -> FloatArray:
    """The statistic on ``reps`` resamples of ``n_units`` units drawn with replacement.

    Args:
        n_units: How many units (rounds, episodes) the data has.
        statistic: Maps resampled unit indices ``(k, n_units)`` to the values of those ``k``
            resamples, ``(k,)`` or ``(k, m)`` for ``m`` estimates at once. It may refit
            whatever was fitted on the units (the models of DR, FQE), so that the interval holds
            the fit's error too.
        reps: How many resamples.
        seed: Seed of the draws.
        chunk: Resamples drawn and passed at once (the draws are the same whatever it is).

    Returns:
        ``(reps,)`` or ``(reps, m)`` values.
    """
    from bellkit._memory import require_memory

    # the values kept (up to 16 estimates a resample) before any is drawn: a count that cannot fit
    # is refused at once, not after hours
    require_memory(reps * 16 * 8, f"{reps:,} bootstrap resamples")
    rng = make_rng(seed)
    parts = []
    for start in range(0, reps, chunk):
        k = min(chunk, reps - start)
        parts.append(np.asarray(statistic(rng.integers(0, n_units, size=(k, n_units))), dtype=np.float64))
    return np.concatenate(parts) if parts else np.empty(0)


def percentile_interval(
    values: FloatArray,
    confidence: float,
    method: str,
    *,
    unit: str = "episode",
    agreement_is_unknown: bool = False,
) -> tuple[float, float]:
    """The percentile interval of bootstrap values at ``confidence``.

    Resamples that gave no number (NaN: one with no unit to estimate from) are left out, with a
    warning (``unit`` names what was resampled). With ``agreement_is_unknown``, resamples that
    all agree give a NaN interval, with a warning: the data showed no variation (every logged
    reward equal, say), which is not a certainty they give.

    Returns:
        ``(low, high)``; NaN ends when no resample gave a number.
    """
    reps = values.size
    finite = values[np.isfinite(values)]
    if finite.size < reps:
        warn_caller(
            f"estimator {method!r}: {reps - finite.size} of {reps} bootstrap resamples had no {unit} "
            "the target policy could have produced; the interval is of the others"
        )
    if finite.size == 0:
        return float("nan"), float("nan")
    if agreement_is_unknown and float(np.ptp(finite)) == 0.0:
        warn_caller(
            f"estimator {method!r}: all {finite.size} bootstrap resamples gave {finite[0]:.6g}; "
            "the data show no variation to build an interval from, so it is NaN"
        )
        return float("nan"), float("nan")
    tail = (1.0 - confidence) / 2
    low, high = np.quantile(finite, [tail, 1.0 - tail])
    return float(low), float(high)


def parse_estimators(
    estimators: str | Iterable[Any], registry: Registry, key_of: Callable[[Any], str] | None = None
) -> dict[str, Any]:
    """``{spec: parsed}`` of an estimator list, in its order: one spec or several.

    Args:
        estimators: A spec or a sequence of specs (or of parsed objects, with ``key_of``).
        registry: The grammar the specs are read in.
        key_of: The spec of an already-parsed object; without it every entry must be a string.

    Raises:
        ValueError: For an unknown or malformed spec (naming the allowed forms), one listed twice,
            or none given.
    """
    specs: Sequence[Any] = [estimators] if isinstance(estimators, str) else list(estimators)
    parsed: dict[str, Any] = {}
    for spec in specs:
        if isinstance(spec, str):
            key, value = spec.strip(), None
        elif key_of is not None:
            key, value = key_of(spec), spec
        else:
            raise ValueError(f"an estimator must be a spec, got {spec!r}; use {registry.allowed()}")
        if key in parsed:
            raise ValueError(f"estimator {key!r} is listed twice")
        parsed[key] = registry.parse(spec) if value is None else value
    if not parsed:
        raise ValueError(f"no estimator given; use some of {registry.allowed()}")
    return parsed


def check_interval(interval: str, confidence: float, n_bootstrap: int) -> int:
    """Check the interval options both ``evaluate``s take; returns ``n_bootstrap``.

    Raises:
        ValueError: For an interval other than ``clt`` or ``bootstrap``, a confidence outside
            ``(0, 1)``, a negative count of resamples, or none for ``interval="bootstrap"``.
    """
    if interval not in ("clt", "bootstrap"):
        raise ValueError(f"interval must be 'clt' or 'bootstrap', got {interval!r}")
    check_number("confidence", confidence, low=0.0, high=1.0, low_open=True, high_open=True)
    n_bootstrap = check_count("n_bootstrap", n_bootstrap, low=0)
    if interval == "bootstrap" and n_bootstrap == 0:
        raise ValueError("interval='bootstrap' needs n_bootstrap >= 1 resamples, got 0")
    return int(n_bootstrap)


def relative_error(estimate: float | Estimate, truth: float) -> float:
    """``|estimate - truth| / |truth|``: OBP's relative estimation error.

    Raises:
        ValueError: When the truth is 0.
    """
    if truth == 0:
        raise ValueError("the relative error of an estimate of 0 is undefined")
    value = estimate.value if isinstance(estimate, Estimate) else float(estimate)
    return abs(value - truth) / abs(truth)
