"""Honest statistics across seeds: point estimates with stratified-bootstrap intervals.

Following Agarwal et al. (2021), scores are arrays of shape ``(runs, tasks)`` (one column per
task or environment; a single task is ``(runs,)`` or ``(runs, 1)``). Aggregates are the mean, the
median and the interquartile mean (IQM, the mean of the middle 50% of all runs-by-tasks scores);
their intervals come from a bootstrap that resamples runs *within* each task (stratified), done by
``scipy.stats.bootstrap`` with one sample per task.

References:
    Agarwal, Schwarzer, Castro, Courville and Bellemare, "Deep reinforcement learning at the edge
    of the statistical precipice", NeurIPS 2021.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from bellkit._types import FloatArray, Seed
from bellkit.seeding import make_rng

__all__ = [
    "Interval",
    "aggregate",
    "cut_to_support",
    "iqm",
    "mean_bounds",
    "mean_interval",
    "median_interval",
    "performance_profile",
    "probability_of_improvement",
]

Metric = Literal["mean", "median", "iqm"]


@dataclass(frozen=True)
class Interval:
    """A point estimate with a confidence interval."""

    value: float
    """The estimate on the data."""
    low: float
    """Lower end of the interval."""
    high: float
    """Upper end of the interval."""
    confidence: float
    """Nominal coverage, e.g. 0.95."""


def _as_tasks(scores: Any) -> FloatArray:
    arr = np.asarray(scores, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < 2:
        raise ValueError(f"scores must be (runs, tasks) with at least 2 runs, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        r, t = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"score of run {int(r)}, task {int(t)} is {arr[r, t]}, not finite")
    return arr


def _interval(
    value: float,
    samples: tuple[FloatArray, ...],
    statistic: Any,
    vectorized: bool,
    confidence: float,
    reps: int,
    seed: Seed,
) -> Interval:
    """``value`` with a percentile-bootstrap interval; each sample (task) is resampled on its own."""
    from scipy.stats import bootstrap

    res = bootstrap(
        samples,
        statistic,
        n_resamples=reps,
        confidence_level=confidence,
        method="percentile",
        vectorized=vectorized,
        random_state=make_rng(seed),
    )
    return Interval(
        value, float(res.confidence_interval.low), float(res.confidence_interval.high), confidence
    )


def mean_interval(
    x: Any, axis: int = 0, confidence: float = 0.95, method: Literal["t", "normal"] = "t"
) -> tuple[FloatArray, FloatArray]:
    """The mean over ``axis`` and the half-width of its confidence interval (mean +- half-width).

    ``method="t"``: Student's t with ``n - 1`` degrees of freedom (few seeds); ``"normal"``: the
    normal quantile (many runs). Non-finite values are left out, each column counting its own
    ``n``; the mean of a column with no value and the half-width of one with fewer than two are NaN.
    The one interval of seeds or runs behind the CLI's tables, the plots and the bandit curves.
    """
    from scipy.stats import norm, t

    arr = np.asarray(x, dtype=np.float64)
    finite = np.isfinite(arr)
    n = finite.sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        if finite.all():
            mean = arr.mean(axis=axis)
            sd = arr.std(axis=axis, ddof=1) if arr.shape[axis] > 1 else np.full(np.shape(mean), np.nan)
        else:
            masked = np.where(finite, arr, 0.0)
            mean = np.where(n > 0, masked.sum(axis=axis) / np.maximum(n, 1), np.nan)
            dev = np.where(finite, arr - np.expand_dims(mean, axis), 0.0)
            sd = np.sqrt((dev**2).sum(axis=axis) / np.maximum(n - 1, 1))
        q = (
            t.ppf((1 + confidence) / 2, np.maximum(n - 1, 1))
            if method == "t"
            else norm.ppf((1 + confidence) / 2)
        )
        half = np.where(n > 1, q * sd / np.sqrt(np.maximum(n, 1)), np.nan)
    return np.asarray(mean, dtype=np.float64), np.asarray(half, dtype=np.float64)


def mean_bounds(
    x: Any,
    axis: int = 0,
    confidence: float = 0.95,
    method: Literal["t", "normal"] = "t",
    support: tuple[float, float] = (-np.inf, np.inf),
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The mean over ``axis`` and the ends of :func:`mean_interval`'s interval, cut to ``support``.

    ``support`` is the range the quantity can take whatever the data: ``(0, 1)`` for a probability
    or a success rate, ``(0, inf)`` for a regret or a distance, ``(low, V*)`` for a policy's value.
    With few seeds Student's t reaches far past it (two seeds of a success probability gave
    ``[-0.94, 2.21]``); cutting it there keeps the coverage, since the true mean lies in the
    support whenever it lies in the interval, and no end claims a value that cannot be.

    Returns:
        ``(mean, low, high)``; NaN where :func:`mean_interval` gives NaN.
    """
    mean, half = mean_interval(x, axis=axis, confidence=confidence, method=method)
    return (mean, *cut_to_support(mean, half, support))


def cut_to_support(mean: Any, half: Any, support: tuple[float, float]) -> tuple[FloatArray, FloatArray]:
    """The ends ``mean -+ half`` cut to ``support`` (:func:`mean_bounds`'s rule, for a half-width in hand).

    Raises:
        ValueError: If ``support`` is not ``(low, high)`` with ``low <= high``.
    """
    lo, hi = float(support[0]), float(support[1])
    if not lo <= hi:
        raise ValueError(f"support must be (low, high) with low <= high, got {support!r}")
    mean, half = np.asarray(mean, dtype=np.float64), np.asarray(half, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        low = np.where(np.isnan(half), np.nan, np.clip(mean - half, lo, hi))
        high = np.where(np.isnan(half), np.nan, np.clip(mean + half, lo, hi))
    return np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)


def median_interval(x: FloatArray, confidence: float = 0.95) -> tuple[float, float]:
    """Order-statistic interval ``[x_(k), x_(n-k+1)]`` covering the median with ``confidence``."""
    from scipy.stats import binom

    xs = np.sort(np.asarray(x, dtype=np.float64))
    n = xs.size
    if n == 0:
        return float("nan"), float("nan")
    # Largest k with P(Binomial(n, 1/2) < k) <= (1 - confidence) / 2.
    k = int(binom.ppf((1 - confidence) / 2, n, 0.5))
    while k > 0 and binom.cdf(k - 1, n, 0.5) > (1 - confidence) / 2:
        k -= 1
    k = max(k, 1)
    return float(xs[k - 1]), float(xs[n - k])


def iqm(scores: Any) -> float:
    """Interquartile mean of all scores: the mean of the middle 50% (25% trimmed from each end)."""
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(scores, dtype=np.float64).ravel(), 0.25))


_METRICS: dict[str, Callable[[FloatArray], float]] = {
    "mean": lambda x: float(np.mean(x)),
    "median": lambda x: float(np.median(x)),
    "iqm": iqm,
}


def aggregate(
    scores: Any, metric: Metric = "iqm", confidence: float = 0.95, reps: int = 2000, seed: Seed = 0
) -> Interval:
    """An aggregate of ``(runs, tasks)`` scores with a stratified percentile-bootstrap interval.

    Raises:
        ValueError: For an unknown metric, too few runs or non-finite scores.
    """
    if metric not in _METRICS:
        raise ValueError(f"metric must be one of {sorted(_METRICS)}, got {metric!r}")
    arr = _as_tasks(scores)
    fn = _METRICS[metric]
    samples = tuple(arr[:, j] for j in range(arr.shape[1]))

    def statistic(*tasks: FloatArray, axis: int = -1) -> FloatArray:
        stacked = np.stack(tasks, axis=-1)  # (..., runs, tasks)
        flat = stacked.reshape(*stacked.shape[:-2], -1)
        return np.apply_along_axis(fn, -1, flat)

    return _interval(fn(arr), samples, statistic, True, confidence, reps, seed)


def probability_of_improvement(
    x: Any, y: Any, confidence: float = 0.95, reps: int = 2000, seed: Seed = 0
) -> Interval:
    """``P(X > Y)`` (ties count half), averaged over tasks: how often a run of ``x`` beats one of ``y``.

    Per task it is the Mann-Whitney U statistic divided by ``n_x n_y``; the interval resamples the
    runs of both within each task.
    """
    from scipy.stats import mannwhitneyu

    X, Y = _as_tasks(x), _as_tasks(y)
    if X.shape[1] != Y.shape[1]:
        raise ValueError(f"x has {X.shape[1]} tasks and y {Y.shape[1]}; they must match")
    tasks = X.shape[1]

    def poi(xs: FloatArray, ys: FloatArray) -> float:
        return float(mannwhitneyu(xs, ys, alternative="two-sided").statistic / (xs.size * ys.size))

    value = float(np.mean([poi(X[:, j], Y[:, j]) for j in range(tasks)]))
    samples = tuple(X[:, j] for j in range(tasks)) + tuple(Y[:, j] for j in range(tasks))

    def statistic(*cols: FloatArray) -> float:
        return float(np.mean([poi(cols[j], cols[tasks + j]) for j in range(tasks)]))

    return _interval(value, samples, statistic, False, confidence, reps, seed)


def performance_profile(
    scores: Any, taus: Any, confidence: float = 0.95, reps: int = 2000, seed: Seed = 0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Fraction of runs (averaged over tasks) scoring above each threshold, with bootstrap bands.

    Returns:
        ``(fraction, low, high)``, each of shape ``(len(taus),)``.
    """
    arr = _as_tasks(scores)
    t = np.asarray(taus, dtype=np.float64).ravel()

    def profile(a: FloatArray) -> FloatArray:
        return np.asarray((a[..., None] > t).mean(axis=0).mean(axis=0))

    rng = make_rng(seed)
    runs = arr.shape[0]
    boot = np.empty((reps, t.size))
    for i in range(reps):
        idx = rng.integers(0, runs, size=arr.shape)  # resample runs within each task
        boot[i] = profile(np.take_along_axis(arr, idx, axis=0))
    alpha = (1 - confidence) / 2
    return profile(arr), np.quantile(boot, alpha, axis=0), np.quantile(boot, 1 - alpha, axis=0)
