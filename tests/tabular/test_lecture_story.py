"""The lecture's Q-learning story on the robot line (alpha = 1, gamma = 0.9)."""

import numpy as np

import bellkit as bk
from bellkit.tabular.lecture import robot_line_story, scripted_q_learning


def test_value_propagates_one_state_per_pass():
    story = robot_line_story(passes=5)
    np.testing.assert_array_equal(story[0], [0, 0, 0, 0, 0, 100, 0])  # the notes (less their extra 0)
    np.testing.assert_array_equal(story[1], [0, 0, 0, 0, 90, 100, 0])  # the notes, exactly
    np.testing.assert_allclose(story[2], [0, 0, 0, 81, 90, 100, 0])
    np.testing.assert_allclose(story[3], [0, 0, 72.9, 81, 90, 100, 0])
    np.testing.assert_allclose(story[4], [0, 65.61, 72.9, 81, 90, 100, 0])
    # Only on the fifth pass does the origin (index 1) learn that going right is worth anything.
    assert [s[1] > 0 for s in story] == [False, False, False, False, True]


def test_first_pass_step_by_step():
    mdp = bk.examples.robot_line()
    steps = scripted_q_learning(mdp, [(s, "right", 100.0 if s == 4 else 0.0, s + 1) for s in range(5)])
    right = [Q[:, 1] for Q in steps]
    assert all((r == 0).all() for r in right[:4])  # four steps right, nothing learned
    assert right[4][5] == 100.0


def test_scripted_90_versus_value_iterations_89_1():
    # Deterministic scripted moves give 0.9 * 100; value iteration takes the expectation over slips.
    vi = bk.value_iteration(bk.examples.robot_line(), record=True)
    assert vi.history[2][4, 1] == 89.1 or abs(vi.history[2][4, 1] - 89.1) < 1e-12
    assert robot_line_story(2)[1][4] == 90.0


def test_greedy_gets_stuck_on_the_left_reward_and_exploration_escapes():
    mdp = bk.examples.robot_line()
    right, origin = mdp.action_index("right"), mdp.state_index(0)
    greedy = bk.q_learning(mdp, steps=50_000, alpha=0.5, epsilon=0.0, seed=0, seeds=32, evaluate=False)
    explore = bk.q_learning(mdp, steps=50_000, alpha=0.5, epsilon=0.3, seed=0, seeds=32, evaluate=False)
    stuck = (greedy.policy[:, origin] != right).mean()
    escaped = (explore.policy[:, origin] == right).mean()
    assert stuck >= 0.75, stuck
    assert escaped == 1.0, escaped
