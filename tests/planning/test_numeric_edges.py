"""Nothing falsely certified: overflow refused at construction, non-finite results never converged,
no bound of exactly 0, sizes that cannot fit refused before allocating, every planner's model type."""

from __future__ import annotations

import numpy as np
import pytest

import bellkit as bk
from bellkit._memory import available_bytes, model_bytes, require_memory
from bellkit.mdp.validation import VALUE_LIMIT
from bellkit.planning.solution import Solution

PLANNERS = {
    "value_iteration": bk.value_iteration,
    "gauss_seidel": bk.gauss_seidel_value_iteration,
    "policy_iteration": bk.policy_iteration,
    "modified_policy_iteration": bk.modified_policy_iteration,
    "inexact_policy_iteration": bk.planning.inexact_policy_iteration,
    "linear_programming": bk.linear_programming,
    "backward_induction": lambda m: bk.backward_induction(m, horizon=5),
    "relative_value_iteration": bk.relative_value_iteration,
    "policy_iteration_average": lambda m: bk.policy_iteration(m, criterion="average"),
}


@pytest.mark.parametrize(("reward", "gamma"), [(1e308, 0.9), (1e149, 0.9), (1e145, 0.99999), (1e300, 1.0)])
def test_rewards_whose_values_can_overflow_are_refused_naming_the_bound(reward, gamma):
    line = bk.examples.robot_line()
    R = np.array(line.R)
    R[2, 1] = reward
    with pytest.raises(ValueError, match=r"R\[.*\] = .* bounds the values by max\|R\|.* past 1e\+150"):
        bk.FiniteMDP(line.T, R, gamma, terminal=line.terminal)


def test_rewards_below_the_limit_plan_to_finite_certified_values():
    line = bk.examples.robot_line()
    big = float(VALUE_LIMIT) * (1 - line.gamma) / 2
    mdp = bk.FiniteMDP(line.T, np.array(line.R) / np.abs(line.R).max() * big, line.gamma)
    for name, plan in PLANNERS.items():
        if name in ("relative_value_iteration", "policy_iteration_average"):
            continue
        sol = plan(mdp)  # an absolute tol of 1e-6 may be out of reach at this scale: converged or not,
        assert np.isfinite(sol.V).all() and np.abs(sol.V).max() > big, name  # the values are finite
        assert not sol.converged or 0 < sol.error_bound < np.inf, name  # and any certificate is too


def test_a_non_finite_result_is_an_error_never_converged():
    with pytest.raises(ValueError, match=r"value_iteration: the values are not finite \(V\[1\] = nan\)"):
        Solution(
            V=np.array([0.0, np.nan]), Q=np.zeros((2, 1)), policy=np.zeros(2, dtype=int), iterations=1,
            converged=True, residuals=np.zeros(1), stopping_rule="span", method="value_iteration",
        )  # fmt: skip
    with pytest.raises(ValueError, match="not finite"):
        Solution(
            V=np.zeros(1), Q=np.array([[np.inf]]), policy=np.zeros(1, dtype=int), iterations=1,
            converged=True, residuals=np.zeros(1), stopping_rule="span", method="linear_programming",
        )  # fmt: skip
    ok = Solution(
        V=np.zeros(1), Q=np.array([[0.0, -np.inf]]), policy=np.zeros(1, dtype=int), iterations=1,
        converged=True, residuals=np.zeros(1), stopping_rule="span", method="value_iteration",
    )  # fmt: skip
    assert ok.Q[0, 1] == -np.inf  # a disallowed action is -inf by design


@pytest.mark.parametrize(
    "name", ["value_iteration", "policy_iteration", "modified_policy_iteration", "linear_programming"]
)
def test_no_error_bound_is_exactly_zero(name):
    """slow-grid:30 at gamma 0.999 once gave modified policy iteration a bound of exactly 0."""
    sol = PLANNERS[name](bk.examples.slow_grid(30, gamma=0.999))
    assert sol.error_bound > 0 and sol.policy_gap_bound > 0
    assert sol.error_bound < 1e-6
    assert bk.backward_induction(bk.examples.robot_line(), horizon=3).error_bound > 0


@pytest.mark.parametrize("name", [n for n in PLANNERS if n != "value_iteration"])
def test_planners_given_a_sharded_mdp_name_the_ones_that_take_it(name):
    sharded = bk.planning.ShardedMDP.random(100, 2, 3, seed=0, blocks=2)
    with pytest.raises(
        TypeError, match=r"takes a FiniteMDP, got ShardedMDP; .*value_iteration \(backend='ray'\)"
    ):
        PLANNERS[name](sharded)
    with pytest.raises(TypeError, match="takes a FiniteMDP, got ShardedMDP"):
        bk.evaluate_policy(sharded, np.zeros(100, dtype=int))


def test_sizes_that_cannot_fit_are_refused_before_allocating():
    avail = available_bytes()
    assert 0 < avail < 2**62
    with pytest.raises(ValueError, match=r"slow_grid\(100000\) needs about .* TB of memory; .* is available"):
        bk.examples.slow_grid(100_000)
    with pytest.raises(ValueError, match=r"random_mdp\(100000000, 4, 10\) needs about 64 GB"):
        bk.examples.random_mdp(100_000_000, 4, 10, seed=0)
    assert (
        model_bytes(10**8, 4, 4 * 10**9)
        == 4 * 10**9 * 12 + (4 * 10**8 + 1) * 8 + 4 * 10**8 * 8 * 3 + 32 * 10**8
    )
    require_memory(1, "one byte")  # fits


def test_a_nested_list_reward_is_read_as_the_array_it_spells():
    """pymdptoolbox's ``small`` with S == A: the nested list R[s][a] is (S, A), not one vector per action."""
    P = [[[0.5, 0.5], [0.8, 0.2]], [[0.0, 1.0], [0.1, 0.9]]]
    R = [[5.0, 10.0], [-1.0, 2.0]]
    listed = bk.FiniteMDP.from_pymdptoolbox(P, R, 0.9)
    arrays = bk.FiniteMDP.from_pymdptoolbox(np.array(P), np.array(R), 0.9)
    np.testing.assert_array_equal(listed.R, arrays.R)
    np.testing.assert_array_equal(listed.T, arrays.T)
    assert bk.policy_iteration(listed, criterion="average").gain == pytest.approx(35 / 9, abs=1e-12)
    np.testing.assert_allclose(
        bk.policy_iteration(listed).V, [42.4418604651163, 36.0465116279070], atol=1e-12
    )
    with pytest.raises(ValueError, match="not rectangular"):
        bk.FiniteMDP.from_pymdptoolbox(P, [[5.0, 10.0], [-1.0]], 0.9)
