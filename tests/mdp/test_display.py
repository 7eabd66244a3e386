"""The notebook view of a FiniteMDP: HTML that parses, the small model whole, a large one summarised."""

import numpy as np

import bellkit as bk
from tests.htmlcheck import parse as _parse


def test_the_robot_line_shows_whole():
    html = bk.examples.robot_line()._repr_html_()
    p = _parse(html)
    text = " ".join(p.text)
    assert "script" not in p.tags  # no JavaScript
    assert "left" in text and "right" in text and "R = 100" in text and "4: 0.99" in text
    assert "states" in text and "7" in text and "gamma" in text


def test_a_large_model_is_summarised():
    big = bk.examples.random_mdp(100_000, 4, 10, seed=0)
    html = big._repr_html_()
    _parse(html)
    assert len(html) < 3000 and "not shown" in html and "100,000 in all" in html
    assert len(repr(big)) < 120


def test_labels_are_escaped_and_the_uniform_part_is_said():
    mdp = bk.FiniteMDP.from_function(
        ["<script>a</script>", "b&c"], ["go"], lambda s, a: {s: 1.0}, lambda s, a: 1.0, 0.9
    )
    html = mdp._repr_html_()
    p = _parse(html)
    assert "script" not in p.tags and "&lt;script&gt;" in html and "b&amp;c" in html
    est = bk.estimate_mdp(bk.collect(bk.examples.robot_line(), "random", 200, seed=0), 7, 2, 0.9).mdp
    assert "uniform part" in est._repr_html_() and "uniform 0." in est._repr_html_()


def test_terminal_states_are_marked():
    grid = bk.examples.gridworld_4x4()
    text = " ".join(_parse(grid._repr_html_()).text)
    assert text.count("(terminal)") == int(np.sum(grid.terminal))
