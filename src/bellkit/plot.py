"""matplotlib figures used by the command line and the docs."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP
    from bellkit.planning.solution import Solution

#: Arrow glyphs for action labels that name a direction.
_ARROWS = {
    "north": "↑",
    "up": "↑",
    "south": "↓",
    "down": "↓",
    "east": "→",
    "right": "→",
    "west": "←",
    "left": "←",
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_solution(
    mdp: FiniteMDP,
    solution: Solution,
    path: str | Path,
    grid: tuple[int, int] | None = None,
    title: str | None = None,
) -> Path:
    """Draw ``V*`` and ``pi*``: a heat map with arrows for grids, bars with action labels otherwise.

    Args:
        mdp: The model (for labels and terminal states).
        solution: What a planner returned.
        path: Image file to write (format from the suffix: ``.png``, ``.svg``, ``.pdf``).
        grid: ``(rows, cols)`` when states are the cells of a grid in row-major order; inferred
            when the state labels are ``(row, col)`` pairs.
        title: Figure title.

    Returns:
        The path written.
    """
    plt = _pyplot()
    labels = mdp.states
    if grid is None and all(isinstance(x, tuple) and len(x) == 2 for x in labels):
        rows = 1 + max(int(x[0]) for x in labels)  # type: ignore[index]
        cols = 1 + max(int(x[1]) for x in labels)  # type: ignore[index]
        if rows * cols == mdp.n_states:
            grid = (rows, cols)
    if grid is not None and grid[0] * grid[1] != mdp.n_states:
        raise ValueError(f"grid {grid} has {grid[0] * grid[1]} cells but the model has {mdp.n_states} states")
    actions = [str(a) for a in mdp.actions]
    if grid is not None:
        fig, ax = plt.subplots(figsize=(1.0 + 0.9 * grid[1], 0.6 + 0.9 * grid[0]))
        V = solution.V.reshape(grid)
        image = ax.imshow(V, cmap="viridis")
        fig.colorbar(image, ax=ax, label="V*")
        for s in range(mdp.n_states):
            r, c = divmod(s, grid[1])
            mark = (
                "■"
                if mdp.terminal[s]
                else _ARROWS.get(actions[solution.policy[s]].lower(), actions[solution.policy[s]])
            )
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
                mark = (
                    "end"
                    if mdp.terminal[s]
                    else _ARROWS.get(actions[solution.policy[s]].lower(), actions[solution.policy[s]])
                )
                ax.annotate(mark, (s, solution.V[s]), ha="center", va="bottom", fontsize=10)
    ax.set_title(title or "V* and pi*")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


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
    path: str | Path,
    title: str,
    ylabel: str,
    reference: float | None = None,
) -> Path:
    """Mean across seeds with a 95% Student-t band; ``values`` is ``(n_seeds, n_points)``.

    Returns:
        The path written.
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
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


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
    path: str | Path,
    title: str,
    ylabel: str,
    xlabel: str = "environment steps",
    log: bool = False,
) -> Path:
    """Several learning curves, each the mean across seeds with a 95% Student-t band (:func:`draw_curves`).

    Args:
        steps: x values, shape ``(points,)``.
        curves: Label -> ``(n_seeds, points)`` values (NaN where a seed has none yet).
        path: Output file (PNG or SVG by extension).
        title: Figure title.
        ylabel: y-axis label.
        xlabel: x-axis label.
        log: Both axes logarithmic.

    Returns:
        The path written.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    draw_curves(ax, steps, curves, title, ylabel, xlabel, log)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_interval_bars(
    labels: list[str],
    values: list[float],
    lows: list[float],
    highs: list[float],
    path: str | Path,
    title: str,
    xlabel: str,
) -> Path:
    """Horizontal bars (e.g. IQM per configuration) with their confidence intervals as error bars.

    Returns:
        The path written.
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
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
