"""Property tests: on random MDPs every planner finds the same V*, within its stated bound."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import bellkit as bk
from bellkit.planning._common import rounding_floor
from bellkit.planning.bellman import bellman_optimality
from tests.strategies import mdps


def reference(mdp):
    return bk.policy_iteration(mdp)


@given(mdps())
def test_all_solvers_agree(mdp):
    ref = reference(mdp)
    scale = max(1.0, float(np.abs(mdp.R).max()) / max(1e-3, 1 - mdp.gamma))
    for solve in (
        lambda m: bk.value_iteration(m, tol=1e-8),
        lambda m: bk.value_iteration(m, tol=1e-8, stopping="sup"),
        lambda m: bk.gauss_seidel_value_iteration(m, tol=1e-8),
        lambda m: bk.modified_policy_iteration(m, tol=1e-8),
        lambda m: bk.planning.inexact_policy_iteration(m, tol=1e-8),
        bk.linear_programming,
    ):
        sol = solve(mdp)
        assert sol.converged
        np.testing.assert_allclose(sol.V, ref.V, atol=1e-7 * scale)


@given(mdps(), st.sampled_from(["span", "sup"]), st.sampled_from([1e-2, 1e-4, 1e-7]))
def test_value_iteration_bounds_are_honest(mdp, stopping, tol):
    exact = reference(mdp).V
    sol = bk.value_iteration(mdp, tol=tol, stopping=stopping)
    err = np.abs(sol.V - exact).max()
    slack = 1e-9 * max(1.0, np.abs(exact).max())
    assert err <= sol.error_bound + slack
    assert 0 < sol.error_bound <= max(mdp.gamma * tol, rounding_floor(sol.V, mdp.gamma))  # never exactly 0
    gap = np.abs(bk.evaluate_policy(mdp, sol.policy) - exact).max()
    assert gap <= sol.policy_gap_bound + slack


@given(mdps())
def test_returned_values_satisfy_bellman_optimality(mdp):
    sol = bk.value_iteration(mdp, tol=1e-6)
    residual = np.abs(bellman_optimality(mdp, sol.V) - sol.V).max()
    assert residual <= (1 + mdp.gamma) * sol.error_bound + 1e-9
    np.testing.assert_array_equal(sol.V, sol.Q.max(axis=1))
    np.testing.assert_array_equal(sol.V[mdp.terminal], 0.0)


@given(mdps())
def test_greedy_policy_of_exact_solution_is_optimal(mdp):
    ref = reference(mdp)
    np.testing.assert_allclose(
        bk.evaluate_policy(mdp, ref.policy), ref.V, atol=1e-8 * max(1, np.abs(ref.V).max())
    )
    assert ref.optimal_actions()[np.arange(mdp.n_states), ref.policy].all()


@given(mdps(gamma_max=0.95))
def test_sparse_and_dense_give_identical_answers(mdp):
    a = bk.value_iteration(mdp.to_dense(), tol=1e-8)
    b = bk.value_iteration(mdp.to_sparse(), tol=1e-8)
    np.testing.assert_allclose(a.V, b.V, rtol=0, atol=1e-9 * max(1, np.abs(a.V).max()))
    assert a.iterations == b.iterations
