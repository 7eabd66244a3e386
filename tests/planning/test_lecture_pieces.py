"""Iterative policy evaluation (Sutton & Barto Figure 4.1) and backward induction with a terminal reward."""

import numpy as np
import pytest

import bellkit as bk
from bellkit.planning.bellman import q_backup


@pytest.fixture
def grid():
    return bk.examples.gridworld_4x4()


RANDOM = np.full((16, 4), 0.25)  # the equiprobable random policy of Figure 4.1


def test_k_sweeps_match_sutton_and_barto_figure_4_1(grid):
    V3 = bk.iterative_policy_evaluation(grid, RANDOM, sweeps=3).reshape(4, 4)
    np.testing.assert_array_equal(V3[0], [0.0, -2.4375, -2.9375, -3.0])  # printed -2.4 -2.9 -3.0
    np.testing.assert_array_equal(V3[1, :2], [-2.4375, -2.875])  # printed -2.4 -2.9
    V10 = bk.iterative_policy_evaluation(grid, RANDOM, sweeps=10).reshape(4, 4)
    np.testing.assert_array_equal(V10.round(1)[0], [0.0, -6.1, -8.4, -9.0])
    np.testing.assert_array_equal(V10.round(1)[1], [-6.1, -7.7, -8.4, -8.4])
    np.testing.assert_array_equal(bk.iterative_policy_evaluation(grid, RANDOM, sweeps=0), 0.0)
    V_inf = bk.iterative_policy_evaluation(grid, RANDOM, sweeps=2000).reshape(4, 4)
    np.testing.assert_allclose(V_inf[0], [0, -14, -20, -22], atol=1e-9)  # k = infinity
    np.testing.assert_allclose(V_inf.ravel(), bk.evaluate_policy(grid, RANDOM), atol=1e-9)


def test_iterative_evaluation_starts_where_asked_and_rejects_bad_arguments(grid):
    V1 = bk.iterative_policy_evaluation(grid, RANDOM, sweeps=1)
    V2 = bk.iterative_policy_evaluation(grid, RANDOM, 2)
    np.testing.assert_array_equal(V2, bk.iterative_policy_evaluation(grid, RANDOM, 1, initial=V1))
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="sweeps must be a non-negative integer"):
            bk.iterative_policy_evaluation(grid, RANDOM, sweeps=bad)
    with pytest.raises(ValueError, match=r"initial must have shape \(16,\)"):
        bk.iterative_policy_evaluation(grid, RANDOM, 1, initial=np.zeros(3))


def test_backward_induction_with_a_terminal_reward_is_the_recursion_from_h():
    mdp = bk.examples.random_mdp(30, 3, 4, seed=2, gamma=0.95)
    h = np.random.default_rng(0).normal(size=30)
    sol = bk.backward_induction(mdp, 5, terminal_reward=h)
    V = h
    for k in range(1, 6):
        Q = q_backup(mdp, V)
        np.testing.assert_array_equal(sol.history[k], Q)
        V = Q.max(axis=1)
    np.testing.assert_array_equal(sol.V, V)
    np.testing.assert_array_equal(sol.history[0], np.repeat(h[:, None], 3, axis=1))
    np.testing.assert_array_equal(
        bk.backward_induction(mdp, 5).V, bk.backward_induction(mdp, 5, np.zeros(30)).V
    )
    # A large enough horizon from h = V* stays at V*.
    star = bk.value_iteration(mdp, tol=1e-12).V
    np.testing.assert_allclose(bk.backward_induction(mdp, 3, terminal_reward=star).V, star, atol=1e-10)


def test_backward_induction_refuses_a_bad_terminal_reward(grid):
    with pytest.raises(ValueError, match=r"shape \(16,\)"):
        bk.backward_induction(grid, 2, terminal_reward=np.zeros(4))
    with pytest.raises(ValueError, match="must be finite"):
        bk.backward_induction(grid, 2, terminal_reward=np.r_[np.zeros(15), np.nan])
    with pytest.raises(ValueError, match="at terminal state 0"):
        bk.backward_induction(grid, 2, terminal_reward=np.r_[1.0, np.zeros(15)])
