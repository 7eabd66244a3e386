"""``slip``: the probability that a move goes astray, for the models that have one."""

import numpy as np
import pytest

from bellkit.mdp.examples import robot_line
from bellkit.mdp.registry import resolve


def test_robot_line_default_slip_is_the_lectures():
    assert robot_line() == robot_line(slip=0.01)
    mdp = robot_line(slip=0.2)
    cols, probs = mdp.transition_row(mdp.state_index(2), mdp.action_index("right"))
    assert dict(zip(cols.tolist(), probs.tolist(), strict=True)) == {
        mdp.state_index(1): pytest.approx(0.2),
        mdp.state_index(3): pytest.approx(0.8),
    }


def test_frozen_lake_slip_is_gymnasiums_success_rate():
    import gymnasium as gym

    from bellkit.mdp.model import FiniteMDP

    ours = resolve("FrozenLake-v1", slip=0.4).mdp
    theirs = FiniteMDP.from_gymnasium(gym.make("FrozenLake-v1", success_rate=0.6), 0.99)
    np.testing.assert_allclose(ours.to_dense().T, theirs.to_dense().T)
    sure = resolve("FrozenLake-v1", slip=0).mdp
    assert sorted(np.unique(sure.to_dense().T).tolist()) == [0.0, 1.0]


def test_slow_grid_slip_is_the_failed_move():
    from bellkit.mdp.examples import slow_grid

    assert resolve("slow-grid:4", slip=0.3).mdp == slow_grid(4, success=0.7)
    assert resolve("slow-grid:4", slip=0.3).mdp != slow_grid(4)


@pytest.mark.parametrize(
    ("spec", "slip", "match"),
    [
        ("gambler", 0.1, "gambler has no slip probability; models with one: robot-line"),
        ("robot-line", 1.5, r"slip must be in \[0, 1\], got 1.5"),
        ("slow-grid:4", 1.0, r"slip must be in \[0, 1\), got 1.0"),
    ],
)
def test_bad_slips_are_refused(spec, slip, match):
    with pytest.raises(ValueError, match=match):
        resolve(spec, slip=slip)
