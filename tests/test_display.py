"""The notebook views of bellkit's results: HTML that parses with no script, capped sizes, short reprs.

And the robot line's ``Solution``: a heat map whose cells carry the policy's arrows, read against the
lecture's optimal policy (``right`` everywhere but the ends).
"""

from html.parser import HTMLParser

import numpy as np
import pytest

import bellkit as bk
from bellkit import _display
from bellkit.bandits import BernoulliBandit, EpsilonGreedy, LinUCB, digits_bandit, run_contextual, simulate
from bellkit.exploration import run as explore
from tests.experiments import runfns
from tests.htmlcheck import parse


class _Cells(HTMLParser):
    """The text of every heat-map cell (``td.bk-cell``), in order."""

    def __init__(self) -> None:
        super().__init__()
        self.cells: list[str] = []
        self._in = False

    def handle_starttag(self, tag, attrs):
        if tag == "td" and ("class", "bk-cell") in attrs:
            self._in = True
            self.cells.append("")

    def handle_endtag(self, tag):
        if tag == "td":
            self._in = False

    def handle_data(self, data):
        if self._in:
            self.cells[-1] += data


def _cells(html: str) -> list[str]:
    p = _Cells()
    p.feed(html)
    return p.cells


def test_the_robot_lines_solution_shows_its_policy_as_arrows():
    mdp = bk.examples.robot_line()
    sol = bk.value_iteration(mdp)
    html = sol._repr_html_()
    text = " ".join(parse(html).text)
    cells = _cells(html)
    assert len(cells) == mdp.n_states  # one cell per position -1..5, on a line
    arrows = [c[0] for c in cells]
    expected = ["■" if mdp.terminal[s] else _display.arrow(mdp.actions[sol.policy[s]]) for s in range(7)]
    assert arrows == expected
    assert arrows[1:-1] == ["→"] * 5  # the lecture: go right from every inner position
    for s, cell in enumerate(cells):  # each cell carries its value as the table does
        assert _display.num(sol.V[s]) in cell
    assert "value_iteration" in text and "span" in text and "-1" in text and "5" in text
    assert len(repr(sol)) < 200 and "\n" not in repr(sol)


def test_a_grid_is_a_heat_map_and_frozenlake_takes_its_grid():
    grid = bk.examples.gridworld_5x5()
    sol = bk.value_iteration(grid)
    assert sol.layout is not None and sol.layout.grid == (5, 5)
    assert len(_cells(sol._repr_html_())) == 25
    from bellkit.mdp.registry import resolve

    lake = resolve("FrozenLake-v1")
    lake_sol = bk.policy_iteration(lake.mdp)
    drawn = lake_sol._repr_html_()  # the model carries its grid: drawn as the lake, not a line
    assert len(_cells(drawn)) == 16 and drawn.count("<tr><td class='bk-cell'") == 4
    html = lake_sol.show(grid=lake.grid)._repr_html_()
    assert html == lake_sol.show()._repr_html_()
    cells = _cells(html)
    assert (
        len(cells) == 16
        and html.count("<tr><td class='bk-cell'") == 4
        and sum(c.startswith("■") for c in cells) == int(lake.mdp.terminal.sum())
    )
    assert set(c[0] for c in cells) <= {"■", "←", "↓", "→", "↑"}
    with pytest.raises(ValueError, match=r"grid \(3, 5\) must have one cell per state \(16\)"):
        lake_sol.show(grid=(3, 5))
    with pytest.raises(ValueError, match="grid must be"):
        lake_sol.show(grid="4x4")
    with pytest.raises(ValueError, match="mdp has 7 states"):
        lake_sol.show(bk.examples.robot_line())


def test_a_large_solution_is_summarised():
    big = bk.examples.random_mdp(50_000, 3, 4, seed=0)
    sol = bk.value_iteration(big)
    html = sol._repr_html_()
    text = " ".join(parse(html).text)
    assert len(html) < 4000 and "more of 50,000" in text and not _cells(html)
    assert sol.layout is not None and sol.layout.states == ()  # the labels of a large model are not copied


def test_labels_are_escaped_in_the_solution_view():
    mdp = bk.FiniteMDP.from_function(
        ["<b>x</b>", "y"], ["<i>go</i>"], lambda s, a: {s: 1.0}, lambda s, a: 1.0, 0.5
    )
    html = bk.value_iteration(mdp)._repr_html_()
    parse(html)
    assert "<b>x" not in html and "&lt;b&gt;x" in html and "&lt;i&gt;go" in html


def test_tabular_bandit_and_contextual_results_show_themselves():
    res = bk.q_learning(bk.examples.robot_line(), steps=2_000, seed=0, seeds=3)
    html = res._repr_html_()
    text = " ".join(parse(html).text)
    assert "q_learning" in text and "||Q - Q*||" in text and "optimal" in text
    assert len(html) < 8000 and len(repr(res)) < 250

    result = simulate(BernoulliBandit([0.2, 0.5, 0.7]), EpsilonGreedy(0.1), runs=200, steps=300, seed=0)
    html = result._repr_html_()
    text = " ".join(parse(html).text)
    assert "200 x 300" in text and "regret" in text and len(html) < 3000
    assert len(repr(result)) < 200 and "\n" not in repr(result)

    ctx = run_contextual(digits_bandit(), LinUCB(0.5), steps=300, seed=0)
    text = " ".join(parse(ctx._repr_html_()).text)
    assert "300" in text and "regret" in text and len(repr(ctx)) < 200


def test_sweep_and_exploration_results_show_themselves(tmp_path):
    res = bk.experiments.sweep(runfns.quadratic, {"x": [0.0, 1.0, 3.0]}, seeds=3, store=tmp_path / "r.sqlite")
    html = res._repr_html_()
    text = " ".join(parse(html).text)
    assert "x=3.0" in text and "9 (9 run by this call, 0 failed)" in text and "(n=3)" in text
    assert len(repr(res)) < 300 and "\n" not in repr(res)

    out = explore(bk.examples.riverswim(), "ucrl2", 500, seeds=2, seed=0)
    html = out._repr_html_()
    text = " ".join(parse(html).text)
    assert "ucrl2" in text and "2 x 500" in text and "regret" in text and len(repr(out)) < 300


def test_tables_are_capped_and_numbers_read_well():
    rows = [[str(i)] for i in range(1000)]
    html = _display.table(["i"], rows, "cap")
    assert html.count("<tr>") == _display.MAX_ROWS + 2 and "980 more of 1,000" in html
    assert _display.num(0.1 + 0.2) == "0.3" and _display.num(12345) == "12,345"
    assert _display.num(float("nan")) == "nan" and _display.num(2.5e-9) == "2.5e-09"
    assert _display.num(3219737.5) == "3,219,737.5" and _display.num(1234.0) == "1,234"
    assert _display.mean_pm([np.nan]) == "none" and "±" in _display.mean_pm([1.0, 2.0, 3.0])


def test_dqn_results_show_themselves():
    from bellkit.deep import DQNConfig
    from bellkit.deep.compiled import ManyResult

    many = ManyResult(
        DQNConfig(),
        (1, 2),
        500,
        None,
        (np.array([10, 30]), np.array([20])),
        (np.array([10.0, 20.0]), np.array([20.0])),
        np.array([[100.0, 120.0], [80.0, 90.0]]),
        np.zeros((2, 3)),
    )
    text = " ".join(parse(many._repr_html_()).text)
    assert "2 x 500" in text and "97.5" in text and len(repr(many)) < 200


def test_a_sweep_of_many_configurations_is_capped(tmp_path):
    res = bk.experiments.sweep(
        runfns.quadratic,
        {"x": [float(i) for i in range(300)]},
        seeds=2,
        store=tmp_path / "r.sqlite",
        workers=1,
    )
    html = res._repr_html_()
    text = " ".join(parse(html).text)
    assert "280 more of 300" in text and len(html) < 12_000
