"""Policy evaluation and policy iteration on slowly mixing models with gamma near 1."""

import numpy as np
import pytest
from hypothesis import given

import bellkit as bk
from bellkit.planning import evaluation
from bellkit.planning.evaluation import PolicyEvaluator
from tests.strategies import mdps


def test_slow_grid_is_the_described_model():
    mdp = bk.examples.slow_grid(3, gamma=0.9)
    assert (mdp.n_states, mdp.n_actions) == (9, 4)
    assert np.flatnonzero(mdp.terminal).tolist() == [8]
    nxt, p = mdp.transition_row(4, 3)  # centre, move right: 0.9 to state 5, 0.1 stay
    assert dict(zip(nxt.tolist(), p.tolist(), strict=True)) == {4: pytest.approx(0.1), 5: pytest.approx(0.9)}
    nxt, p = mdp.transition_row(0, 0)  # corner, move up: off the grid, stays
    assert nxt.tolist() == [0] and p.tolist() == [pytest.approx(1.0)]
    # With gamma = 1 the value is minus the expected number of steps: (distance) / 0.9.
    V = bk.policy_iteration(bk.examples.slow_grid(3, gamma=1.0)).V
    np.testing.assert_allclose(V, -np.array([4, 3, 2, 3, 2, 1, 2, 1, 0]) / 0.9, atol=1e-12)
    with pytest.raises(ValueError, match="n must be an integer >= 2"):
        bk.examples.slow_grid(1)
    with pytest.raises(ValueError, match="success"):
        bk.examples.slow_grid(4, success=0.0)


@pytest.mark.parametrize(("n", "gamma"), [(100, 0.999), (200, 0.9999)])
def test_policy_iteration_matches_value_iteration_as_gamma_nears_one(n, gamma):
    mdp = bk.examples.slow_grid(n, gamma)
    vi = bk.value_iteration(mdp, tol=1e-7)
    pi = bk.policy_iteration(mdp)
    ipi = bk.planning.inexact_policy_iteration(mdp, tol=1e-7)
    for sol in (pi, ipi):
        assert sol.converged
        assert np.abs(sol.V - vi.V).max() <= 1e-6
        np.testing.assert_array_equal(sol.policy, vi.policy)
    # How fast: benchmarks/planning_scale.py --suite grid (benchmarks/README.md, "The slow grid").


def test_evaluator_picks_substitution_for_acyclic_policies_and_agrees_with_lu():
    mdp = bk.examples.slow_grid(60, 0.99999)
    policy = bk.value_iteration(mdp, tol=1e-6).policy
    auto = PolicyEvaluator(mdp)
    V = auto(policy)
    assert auto.solvers_used == ["acyclic"]
    for method in ("direct", "dense", "iterative"):
        np.testing.assert_allclose(bk.evaluate_policy(mdp, policy, method=method), V, rtol=1e-9)


def test_evaluator_falls_back_on_a_cycle_and_factorises_after_a_failed_iterative_solve(monkeypatch):
    mdp = bk.examples.random_mdp(3000, 3, 5, seed=4, gamma=0.999)  # cyclic policies
    rng = np.random.default_rng(0)
    policies = [rng.integers(0, 3, mdp.n_states) for _ in range(3)]
    exact = [bk.evaluate_policy(mdp, p, method="dense") for p in policies]
    auto = PolicyEvaluator(mdp)
    np.testing.assert_allclose(auto(policies[0]), exact[0], rtol=1e-9)
    assert auto.solvers_used == ["iterative"]
    monkeypatch.setattr(evaluation, "_ITERATIVE_BUDGET", 1)  # BiCGSTAB cannot finish in 1 step
    for p, V in zip(policies[1:], exact[1:], strict=True):
        np.testing.assert_allclose(auto(p), V, rtol=1e-9)
    assert auto.solvers_used == ["iterative", "direct", "direct"]  # the failure is remembered
    with pytest.raises(ValueError, match="method must be one of"):
        PolicyEvaluator(mdp, "cholesky")  # type: ignore[arg-type]


def test_acyclic_solver_handles_terminal_states_uniform_parts_and_stochastic_policies():
    mdp = bk.examples.slow_grid(50, 0.995)
    pol = bk.value_iteration(mdp).policy
    rng = np.random.default_rng(1)
    uniform = rng.uniform(0, 0.05, mdp.n_states * 4)
    T = mdp.T.multiply((1 - uniform)[:, None])
    leaky = mdp.replace(T=T, uniform=uniform)
    sto = np.full((mdp.n_states, 4), 0.0)
    sto[np.arange(mdp.n_states), pol] = 0.7
    sto[np.arange(mdp.n_states), (pol + 1) % 4] += 0.3  # up+right or down+left pairs: can cycle
    for model, policy in ((leaky, pol), (mdp, sto), (leaky, sto)):
        np.testing.assert_allclose(
            bk.evaluate_policy(model, policy, method="acyclic"),
            bk.evaluate_policy(model, policy, method="dense"),
            rtol=1e-9,
        )


@given(mdps())
def test_every_evaluation_method_agrees_on_random_models(mdp):
    policy = bk.policy_iteration(mdp).policy
    ref = bk.evaluate_policy(mdp, policy, method="dense")
    scale = max(1.0, float(np.abs(ref).max()))
    for method in ("direct", "acyclic"):
        np.testing.assert_allclose(bk.evaluate_policy(mdp, policy, method=method), ref, atol=1e-9 * scale)
