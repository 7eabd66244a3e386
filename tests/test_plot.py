"""Every plot function returns its figure (for a notebook to show), writes it only when asked, and
leaves no figure open in pyplot."""

import numpy as np
import pytest

import bellkit as bk
from bellkit import plot
from bellkit.bandits import UCB1, BernoulliBandit, EpsilonGreedy, simulate


def _figures(tmp_path):
    mdp = bk.examples.gridworld_5x5()
    sol = bk.value_iteration(mdp)
    steps = np.arange(5)
    curves = {"a": np.arange(10.0).reshape(2, 5), "b": np.ones((3, 5))}
    bandits = simulate(
        BernoulliBandit([0.2, 0.7]), {"eps": EpsilonGreedy(0.1), "ucb": UCB1()}, runs=20, steps=50, seed=0
    )
    return {
        "solution": lambda p: plot.plot_solution(mdp, sol, p),
        "line": lambda p: plot.plot_solution(
            bk.examples.robot_line(), bk.value_iteration(bk.examples.robot_line()), p
        ),
        "learning": lambda p: plot.plot_learning_curve(steps, curves["a"], p, "t", "y", reference=1.0),
        "curves": lambda p: plot.plot_curves(steps, curves, p, "t", "y"),
        "bars": lambda p: plot.plot_interval_bars(
            ["x", "y"], [1.0, 2.0], [0.5, 1.5], [1.5, 2.5], p, "t", "x"
        ),
        "bandits": lambda p: plot.plot_bandits(bandits, p, lai_robbins=1.0, title="t"),
    }


def test_plots_return_figures_and_write_only_when_asked(tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    for name, draw in _figures(tmp_path).items():
        before = sorted(tmp_path.iterdir())
        fig = draw(None)
        assert isinstance(fig, Figure) and sorted(tmp_path.iterdir()) == before, name  # nothing written
        out = tmp_path / f"{name}.png"
        again = draw(out)
        assert isinstance(again, Figure) and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        fig.savefig(tmp_path / f"{name}-saved.png")  # a returned figure can still be saved
        assert (tmp_path / f"{name}-saved.png").stat().st_size > 1000
    assert plt.get_fignums() == []  # every figure was closed in pyplot


def test_a_grid_that_does_not_fit_is_refused():
    from bellkit.mdp.registry import resolve

    lake = resolve("FrozenLake-v1")
    sol = bk.policy_iteration(lake.mdp)
    assert len(plot.plot_solution(lake.mdp, sol, grid=(4, 4)).axes) == 2  # the map and its colour bar
    with pytest.raises(ValueError, match=r"grid \(2, 4\) must have one cell per state \(16\)"):
        plot.plot_solution(lake.mdp, sol, grid=(2, 4))
