"""A model carries its grid, so every view draws it without being told (FrozenLake is 4 x 4)."""

import numpy as np
import pytest

import bellkit as bk
from bellkit.mdp.display import layout_of
from bellkit.mdp.registry import resolve


def test_frozenlake_carries_its_grid_through_planning_saving_and_replacing(tmp_path):
    lake = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)
    assert lake.grid == (4, 4) and resolve("FrozenLake8x8-v1").mdp.grid == (8, 8)
    sol = bk.value_iteration(lake)
    assert sol.layout.grid == (4, 4)  # Solution.show() draws the lake, no grid=(4, 4) needed
    assert "<table" in sol._repr_html_()
    lake.save(tmp_path / "lake.npz")
    assert bk.FiniteMDP.load(tmp_path / "lake.npz").grid == (4, 4)
    assert lake.replace(gamma=0.5).grid == (4, 4)
    assert layout_of(lake, grid=(2, 8)).grid == (2, 8)  # an explicit grid still wins


def test_named_models_carry_their_records_grid_and_a_line_has_none():
    assert resolve("gridworld-4x4").mdp.grid == (4, 4)
    assert resolve("slow-grid:5").mdp.grid == (5, 5)
    assert resolve("robot-line").mdp.grid is None
    assert bk.examples.robot_line().grid is None


@pytest.mark.parametrize(
    ("grid", "message"), [((3, 5), "one cell per state"), ((4,), "two positive"), ("4x4", "two positive")]
)
def test_a_grid_that_does_not_fit_the_states_is_refused(grid, message):
    lake = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)
    with pytest.raises(ValueError, match=message):
        lake.replace(grid=grid)
    with pytest.raises(ValueError, match=message):
        bk.FiniteMDP(np.full((2, 1, 2), 0.5), np.zeros((2, 1)), 0.9, grid=grid)
