"""matplotlib figures used by the command line, the docs and notebooks.

Every ``plot_*`` function returns its ``Figure``: in a notebook ``fig`` as a cell's last line shows
it inline (once), and ``fig.savefig(...)`` writes it. Given ``path``, the figure is also written
there. The figures are closed in pyplot as they are made, so none piles up in a long session and
Jupyter's inline backend does not show each a second time.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bellkit._display import arrow

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from bellkit.bandits.simulate import BanditResult
    from bellkit.mdp.model import FiniteMDP
    from bellkit.planning.solution import Solution


def _pyplot() -> Any:
    """pyplot, drawing off-screen (Agg) except in a Jupyter kernel, whose inline backend is kept."""
    import matplotlib

    if "ipykernel" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def finish(fig: Figure, path: str | Path | None, dpi: int = 120) -> Figure:
    """Lay ``fig`` out, write it to ``path`` when one is given, close it in pyplot, and return it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    if path is not None:
        fig.savefig(Path(path), dpi=dpi)
    plt.close(fig)
    return fig


def plot_solution(
    mdp: FiniteMDP,
    solution: Solution,
    path: str | Path | None = None,
    grid: tuple[int, int] | None = None,
    title: str | None = None,
) -> Figure:
    """Draw ``V*`` and ``pi*``: a heat map with arrows for grids, bars with action labels otherwise.

    Args:
        mdp: The model (for labels and terminal states).
        solution: What a planner returned.
        path: Image file to write (format from the suffix: ``.png``, ``.svg``, ``.pdf``), if any.
        grid: ``(rows, cols)`` when states are the cells of a grid in row-major order; inferred
            when the state labels are ``(row, col)`` pairs.
        title: Figure title.

    Returns:
        The figure (also written to ``path`` when one is given).
    """
    from bellkit.mdp.display import check_grid, grid_from_labels

    plt = _pyplot()
    labels = mdp.states
    grid = check_grid(grid, mdp.n_states) if grid is not None else grid_from_labels(labels)
    actions = [str(a) for a in mdp.actions]
    if grid is not None:
        fig, ax = plt.subplots(figsize=(1.0 + 0.9 * grid[1], 0.6 + 0.9 * grid[0]))
        V = solution.V.reshape(grid)
        image = ax.imshow(V, cmap="viridis")
        fig.colorbar(image, ax=ax, label="V*")
        for s in range(mdp.n_states):
            r, c = divmod(s, grid[1])
            mark = "■" if mdp.terminal[s] else arrow(actions[solution.policy[s]])
            ax.text(
                c,
                r,
                f"{mark}\n{solution.V[s]:.1f}",
                ha="center",
                va="center",
                color="white",
                fontsize=9,
            )
        ax.set_xticks(range(grid[1]))
        ax.set_yticks(range(grid[0]))
    else:
        width = max(4.0, min(16.0, 0.5 * mdp.n_states))
        fig, ax = plt.subplots(figsize=(width, 3.5))
        x = np.arange(mdp.n_states)
        ax.bar(x, solution.V, color="tab:blue")
        ax.margins(y=0.12)
        ax.set_ylabel("V*")
        ax.set_xlabel("state")
        if mdp.n_states <= 40:
            ax.set_xticks(x, [str(s) for s in labels])
            for s in range(mdp.n_states):
                mark = "end" if mdp.terminal[s] else arrow(actions[solution.policy[s]])
                ax.annotate(mark, (s, solution.V[s]), ha="center", va="bottom", fontsize=10)
    ax.set_title(title or "V* and pi*")
    return finish(fig, path)


def _mean_band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-point mean across seeds (NaNs ignored) and the half-width of its 95% Student-t interval.

    A point where no seed has a value yet gets mean 0 and no band; one with a single seed, no band.
    """
    from bellkit.stats import mean_interval

    mean, half = mean_interval(values, axis=0)
    return np.nan_to_num(mean), np.nan_to_num(half)


def plot_learning_curve(
    steps: np.ndarray,
    values: np.ndarray,
    path: str | Path | None,
    title: str,
    ylabel: str,
    reference: float | None = None,
) -> Figure:
    """Mean across seeds with a 95% Student-t band; ``values`` is ``(n_seeds, n_points)``.

    Returns:
        The figure (also written to ``path`` when one is given).
    """
    plt = _pyplot()
    values = np.asarray(values, dtype=np.float64)
    mean, half = _mean_band(values)
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    ax.plot(steps, mean, color="tab:blue", label=f"mean of {values.shape[0]} seeds")
    ax.fill_between(steps, mean - half, mean + half, color="tab:blue", alpha=0.25, label="95% interval")
    if reference is not None:
        ax.axhline(reference, color="black", linestyle="--", linewidth=1, label="optimal")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="lower right")
    return finish(fig, path)


def draw_curves(
    ax: Any,
    steps: np.ndarray,
    curves: dict[str, np.ndarray],
    title: str,
    ylabel: str,
    xlabel: str = "environment steps",
    log: bool = False,
) -> None:
    """Draw several curves on ``ax``, each the mean across seeds with a 95% Student-t band.

    Args:
        ax: A matplotlib axes.
        steps: x values, shape ``(points,)``.
        curves: Label -> ``(n_seeds, points)`` values (NaN where a seed has none yet).
        title: Axes title.
        ylabel: y-axis label.
        xlabel: x-axis label.
        log: Both axes logarithmic.
    """
    for label, values in curves.items():
        values = np.asarray(values, dtype=np.float64)
        mean, half = _mean_band(values)
        (line,) = ax.plot(steps, mean, label=f"{label} ({values.shape[0]} seeds)")
        ax.fill_between(steps, mean - half, mean + half, color=line.get_color(), alpha=0.2)
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)


def plot_curves(
    steps: np.ndarray,
    curves: dict[str, np.ndarray],
    path: str | Path | None,
    title: str,
    ylabel: str,
    xlabel: str = "environment steps",
    log: bool = False,
) -> Figure:
    """Several learning curves, each the mean across seeds with a 95% Student-t band (:func:`draw_curves`).

    Args:
        steps: x values, shape ``(points,)``.
        curves: Label -> ``(n_seeds, points)`` values (NaN where a seed has none yet).
        path: Output file (PNG or SVG by extension), or ``None``.
        title: Figure title.
        ylabel: y-axis label.
        xlabel: x-axis label.
        log: Both axes logarithmic.

    Returns:
        The figure (also written to ``path`` when one is given).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    draw_curves(ax, steps, curves, title, ylabel, xlabel, log)
    return finish(fig, path)


def plot_interval_bars(
    labels: list[str],
    values: list[float],
    lows: list[float],
    highs: list[float],
    path: str | Path | None,
    title: str,
    xlabel: str,
) -> Figure:
    """Horizontal bars (e.g. IQM per configuration) with their confidence intervals as error bars.

    Returns:
        The figure (also written to ``path`` when one is given).
    """
    plt = _pyplot()
    n = len(labels)
    fig, ax = plt.subplots(figsize=(6.5, 0.9 + 0.45 * n))
    y = np.arange(n)
    err = np.array([np.subtract(values, lows), np.subtract(highs, values)])
    ax.barh(y, values, xerr=err, color="tab:blue", alpha=0.7, capsize=4)
    ax.set_yticks(y, labels)
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    return finish(fig, path)


def plot_bandits(
    results: dict[str, BanditResult],
    path: str | Path | None = None,
    lai_robbins: float | None = None,
    title: str = "",
) -> Figure:
    """Sutton and Barto's Figure 2.2, per policy: average reward, % optimal action, cumulative regret.

    Each curve is the mean over runs with its normal-theory 95% band.

    Args:
        results: Policy name -> its :class:`~bellkit.bandits.BanditResult` (what ``simulate`` returns
            for a dict of policies).
        path: Image file to write, if any.
        lai_robbins: The Lai-Robbins constant; draws ``c log t`` on the regret panel.
        title: Title of the first panel.

    Returns:
        The figure (also written to ``path`` when one is given).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
    for name, r in results.items():
        steps = np.arange(1, r.rewards.shape[1] + 1)
        for ax, data in zip(axes, (r.rewards, 100.0 * r.optimal, r.cumulative_regret), strict=True):
            mean, half = r.mean_and_halfwidth(np.asarray(data, dtype=np.float64))
            ax.plot(steps, mean, label=name, linewidth=1)
            ax.fill_between(steps, mean - half, mean + half, alpha=0.2)
    if lai_robbins is not None:
        steps = np.arange(1, next(iter(results.values())).rewards.shape[1] + 1)
        axes[2].plot(steps, lai_robbins * np.log(steps), "k--", linewidth=1, label="Lai-Robbins bound")
    for ax, label in zip(axes, ("average reward", "% optimal action", "cumulative regret"), strict=True):
        ax.set_xlabel("steps")
        ax.set_ylabel(label)
    axes[0].set_title(title)
    axes[2].legend(loc="upper left", fontsize=8)
    return finish(fig, path, dpi=110)
