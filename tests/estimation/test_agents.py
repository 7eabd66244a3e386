import numpy as np
import pytest

import bellkit as bk
from bellkit.estimation import ModelEstimator
from bellkit.estimation.agents import certainty_equivalence, optimistic_model, rmax, rmax_values
from bellkit.estimation.compare import compare_exploration, median_interval


def test_rmax_optimistic_model_by_hand():
    est = ModelEstimator(2, 2)
    for _ in range(3):
        est.update(0, 0, 1.0, 1)
    est.update(0, 1, 5.0, 0)
    model = optimistic_model(est, 0.5, r_max=10.0, m=3, terminal=[False, False])
    assert model.n_states == 3
    T = model.to_dense().T
    np.testing.assert_array_equal(T[0, 0], [0, 1, 0])  # known: empirical
    np.testing.assert_array_equal(T[0, 1], [0, 0, 1])  # tried once < m: to the absorbing state
    np.testing.assert_array_equal(T[2, :, 2], [1, 1])
    assert model.R[0, 0] == 1.0 and model.R[0, 1] == 10.0 and (model.R[2] == 10.0).all()
    Q = bk.value_iteration(model, tol=1e-10).Q
    assert Q[0, 1] == pytest.approx(10.0 / (1 - 0.5))  # r_max / (1 - gamma)


def test_rmax_finds_the_far_reward_on_the_robot_line():
    m = bk.examples.robot_line()
    res = rmax(m, 3000, r_max=100.0, m=10, check_every=50, seed=0)
    assert res.steps_to_optimal is not None and res.steps_to_optimal <= 1000
    assert (res.estimator.visits >= 10).all()  # it tried everything
    assert res.optimal[-1]


def test_certainty_equivalence_learns_frozenlake():
    m = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)
    res = certainty_equivalence(m, 50_000, epsilon=0.3, replan_every=500, check_every=1000, seed=1)
    assert res.optimal[-10:].all()  # optimal, and staying so, by the end of the budget
    assert res.replans == 101


def test_agents_are_deterministic_and_validate():
    m = bk.examples.robot_line()
    a = rmax(m, 500, r_max=100.0, seed=3)
    b = rmax(m, 500, r_max=100.0, seed=3)
    np.testing.assert_array_equal(a.Q, b.Q)
    with pytest.raises(ValueError, match="m must be a positive integer"):
        rmax(m, 10, r_max=1.0, m=0)
    with pytest.raises(ValueError, match="needs gamma < 1"):
        rmax(m.replace(gamma=1.0, terminal=[0]), 10, r_max=1.0)
    with pytest.raises(ValueError, match="epsilon must be in"):
        certainty_equivalence(m, 10, epsilon=2.0)


def test_compare_and_median_interval():
    m = bk.examples.robot_line()
    c = compare_exploration(m, 1500, seeds=3, check_every=50)
    s = c.summary()
    assert set(s) == {"certainty_equivalence", "rmax", "q_learning"}
    assert s["rmax"][3] == 3  # R-MAX gets there on every seed within 1500 steps
    lo, hi = median_interval(np.arange(1, 21))
    assert (lo, hi) == (6.0, 15.0)  # the textbook order statistics for n = 20


def test_rmax_plan_is_value_iteration_on_its_optimistic_model():
    """The agents' one R-MAX rule (the exploration kernels) against the model it stands for."""
    rng = np.random.default_rng(0)
    m = bk.examples.robot_line()
    est = ModelEstimator(m.n_states, m.n_actions)
    env = m.to_env(seed=1)
    s, _ = env.reset()
    for _ in range(200):
        a = int(rng.integers(2))
        s2, r, term, _, _ = env.step(a)
        est.update(int(s), a, float(r), int(s2), bool(term))
        s = s2
    for known in (1, 5, 40):
        model = optimistic_model(est, 0.9, 100.0, known, m.terminal)
        Q = bk.value_iteration(model, tol=1e-10).Q[: m.n_states]
        np.testing.assert_allclose(rmax_values(est, 0.9, 100.0, known, m.terminal), Q, atol=1e-7)
