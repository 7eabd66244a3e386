"""The average-reward criterion: relative value iteration and policy iteration, against published figures."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import bellkit as bk
from bellkit.planning.average_reward import evaluate_average
from bellkit.planning.registry import plan

GAIN_SMALL = 35 / 9  # policy (1, 0): stationary distribution (4/9, 5/9), rewards (10, -1)


@pytest.fixture
def small():
    return bk.examples.mdptoolbox_small()


def test_pymdptoolbox_small_gain_and_policy(small):
    rvi = bk.relative_value_iteration(small, tol=1e-10)
    pi = bk.policy_iteration(small, criterion="average")
    for sol in (rvi, pi):
        assert sol.converged and sol.criterion == "average"
        assert sol.policy.tolist() == [1, 0]
        assert abs(sol.gain - GAIN_SMALL) <= max(sol.gain_bound, 1e-12)
        assert sol.bias[0] == 0.0
    assert rvi.gain_bound <= 1e-10
    np.testing.assert_allclose(rvi.bias, pi.bias, atol=1e-8)
    # By hand: in state 0 the policy moves to 1 earning 10, so h(0) + g = 10 + h(1), h(1) = g - 10.
    np.testing.assert_allclose(pi.bias, [0.0, GAIN_SMALL - 10], atol=1e-12)
    # pymdptoolbox's RelativeValueIteration stops at epsilon = 0.01 and its suite expects 3.88523524641183.
    assert abs(3.88523524641183 - rvi.gain) < 0.01


def test_gain_is_the_limit_of_discounted_values(small):
    g = bk.policy_iteration(small, criterion="average").gain
    for gamma, close in ((0.99, 0.05), (0.999, 0.005), (0.9999, 0.0005)):
        V = bk.value_iteration(small.replace(gamma=gamma), tol=1e-9).V
        assert np.abs((1 - gamma) * V - g).max() < close


def test_periodic_chain_needs_the_aperiodicity_transform():
    # Two states that alternate for sure; reward 1 in state 0: gain 1/2, bias (0, -1/2).
    T = np.array([[[0.0, 1.0]], [[1.0, 0.0]]])
    mdp = bk.FiniteMDP(T, [[1.0], [0.0]], 0.9)
    auto = bk.relative_value_iteration(mdp, tol=1e-9)
    assert auto.converged and auto.gain == pytest.approx(0.5, abs=1e-9)
    np.testing.assert_allclose(auto.bias, [0.0, -0.5], atol=1e-8)
    assert auto.iterations > 100  # it stalled on the plain iteration first, then switched
    fixed = bk.relative_value_iteration(mdp, tol=1e-9, aperiodicity=0.5)
    assert fixed.converged and fixed.iterations < 100 and fixed.gain == pytest.approx(0.5, abs=1e-9)
    stuck = bk.relative_value_iteration(mdp, tol=1e-9, aperiodicity=0.0, max_iterations=300)
    assert not stuck.converged and stuck.stopping_rule == "max-iterations"
    assert stuck.gain_bound == pytest.approx(0.5)  # Odoni's bounds [0, 1] still hold
    assert bk.policy_iteration(mdp, criterion="average").gain == pytest.approx(0.5, abs=1e-12)


def test_multichain_models_are_refused_naming_the_classes():
    # Two absorbing states with different rewards: the gain depends on where you start.
    mdp = bk.FiniteMDP(np.eye(2)[:, None, :], [[1.0], [0.0]], 0.9)
    with pytest.raises(
        ValueError,
        match=r"multichain: under .* class of state 1 earns 0 per step and that of state 0 1 .*--method rvi",
    ):
        bk.policy_iteration(mdp, criterion="average")
    with pytest.raises(ValueError, match="multichain"):
        bk.relative_value_iteration(mdp)
    with pytest.raises(ValueError, match="multichain"):
        evaluate_average(mdp, np.zeros(2, dtype=int))


def test_closed_classes_with_one_gain_are_not_multichain():
    """Two absorbing states that both earn 0 (two ends of an episode): the gain is 0 from every start."""
    T = np.zeros((3, 2, 3))
    T[0, 0, 1] = T[0, 1, 2] = 1.0  # from the start, left ends at 1, right at 2
    T[1, :, 1] = T[2, :, 2] = 1.0
    mdp = bk.FiniteMDP(T, [[1.0, 3.0], [0.0, 0.0], [0.0, 0.0]], 1.0)
    gain, h = evaluate_average(mdp, [1, 0, 0])
    assert gain == pytest.approx(0.0, abs=1e-12) and h[0] == 0.0  # h(ref) = 0 is set, not computed
    np.testing.assert_allclose(h[1:], [-3.0, -3.0], atol=1e-12)  # h(0) - h(end) = 3
    sol = bk.policy_iteration(mdp, criterion="average")
    assert sol.gain == pytest.approx(0.0, abs=1e-12) and sol.policy[0] == 1


@pytest.mark.parametrize(
    "name", ["FrozenLake-v1", "gridworld-4x4", "gambler", "CliffWalking-v1", "slow-grid:6"]
)
def test_episodic_models_have_one_gain_and_both_methods_agree(name):
    """Every closed class is an absorbing end that earns 0: policy iteration and RVI give gain 0."""
    from bellkit.mdp.registry import resolve

    mdp = resolve(name).mdp
    pi, rvi = bk.policy_iteration(mdp, criterion="average"), bk.relative_value_iteration(mdp, tol=1e-8)
    assert pi.gain == pytest.approx(0.0, abs=1e-9) and abs(rvi.gain) <= rvi.gain_bound <= 1e-8
    np.testing.assert_allclose(pi.Q.max(axis=1), pi.V, atol=1e-9)  # h = max_a (R + T h - g)


def test_bad_arguments_are_refused(small):
    for kwargs, match in (
        ({"tol": 0}, "tol must be a positive number"),
        ({"aperiodicity": 1.0}, r"aperiodicity must be in \[0, 1\)"),
        ({"reference_state": 2}, r"reference_state must be a state index in 0..1"),
    ):
        with pytest.raises(ValueError, match=match):
            bk.relative_value_iteration(small, **kwargs)
    with pytest.raises(ValueError, match="criterion must be 'discounted' or 'average'"):
        bk.policy_iteration(small, criterion="total")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="does not solve the average criterion; methods that do: pi, rvi"):
        plan(small, "vi", criterion="average")
    with pytest.raises(ValueError, match="bias is defined for average-reward solutions"):
        _ = bk.value_iteration(small).bias


def test_terminal_states_are_absorbing_with_no_reward():
    grid = bk.examples.slow_grid(5, gamma=1.0)  # every policy that reaches the goal has gain 0
    sol = bk.policy_iteration(grid, criterion="average", initial_policy=bk.policy_iteration(grid).policy)
    assert sol.gain == pytest.approx(0.0, abs=1e-12)
    rvi = bk.relative_value_iteration(grid, reference_state=24, tol=1e-9)
    assert rvi.gain == pytest.approx(0.0, abs=1e-9)
    # The bias relative to the goal is minus the expected time to reach it (the total reward).
    np.testing.assert_allclose(rvi.bias, bk.policy_iteration(grid).V, atol=1e-6)


@st.composite
def unichain_models(draw):
    S, A = draw(st.integers(2, 10)), draw(st.integers(1, 4))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    T = rng.random((S, A, S)) + 0.01  # every transition possible: unichain and aperiodic
    T /= T.sum(axis=2, keepdims=True)
    return bk.FiniteMDP(T, rng.normal(size=(S, A)), 0.9, uniform=None)


@given(unichain_models())
def test_relative_value_iteration_and_policy_iteration_agree(mdp):
    rvi = bk.relative_value_iteration(mdp, tol=1e-9)
    pi = bk.policy_iteration(mdp, criterion="average")
    assert rvi.converged and pi.converged
    assert abs(rvi.gain - pi.gain) <= rvi.gain_bound + 1e-9
    assert rvi.gain_bound <= 1e-9
    # The policy found is optimal: its exact gain is within the bound of g*.
    g, _ = evaluate_average(mdp, rvi.policy)
    assert g >= pi.gain - 2e-9
    # Odoni: for any h, min(Lh - h) <= g* <= max(Lh - h); the bias satisfies h + g = max Q.
    np.testing.assert_allclose(pi.Q.max(axis=1), pi.bias, atol=1e-9 * max(1, np.abs(pi.bias).max()))
