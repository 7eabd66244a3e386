"""Typed policy state and protocols: select reads the state, update returns it; runners check shapes."""

from __future__ import annotations

import numpy as np
import pytest

from bellkit import bandits as b
from bellkit.bandits.contextual import TabularContextual
from bellkit.bandits.protocols import (
    BanditPolicy,
    BanditProblem,
    ContextualBanditLearner,
    ContextualProblem,
    FullInformationLearner,
)

POLICIES = [
    b.EpsilonGreedy(0.1),
    b.EpsilonGreedy(0.0, step_size=0.1, initial=5.0),
    b.UCB1(2.0),
    b.KLUCB(),
    b.ThompsonSampling(),
    b.ThompsonSampling("gaussian"),
    b.EXP3(0.1),
    b.GradientBandit(0.1),
    b.GradientBandit(0.1, baseline=False),
    b.DiscountedUCB(0.95),
]


def _snapshot(state):
    return [np.array(v, copy=True) for v in state]


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: repr(p))
def test_select_never_changes_the_state_and_update_returns_it(policy):
    assert isinstance(policy, BanditPolicy)
    rng = np.random.default_rng(0)
    state = policy.init(6, 4)
    assert isinstance(state, tuple) and hasattr(state, "_fields")  # a NamedTuple of arrays
    for t in range(1, 30):
        before = _snapshot(state)
        arms = policy.select(state, t, rng)
        for x, y in zip(before, state, strict=True):
            np.testing.assert_array_equal(x, y)
        assert arms.shape == (6,) and arms.min() >= 0 and arms.max() < 4
        rewards = rng.random(6)
        new = policy.update(state, arms, rewards, t)
        assert type(new) is type(state)
        state = new


def test_problems_and_learners_follow_their_protocols():
    for problem in (b.BernoulliBandit([0.2, 0.5]), b.GaussianBandit([0.0, 1.0]), b.Testbed()):
        assert isinstance(problem, BanditProblem) and not isinstance(problem, ContextualProblem)
    assert isinstance(b.digits_bandit(), ContextualProblem)
    for learner in (b.LinUCB(), b.LinearThompson(), b.EpsilonGreedyRegressor()):
        assert isinstance(learner, ContextualBanditLearner) and learner.feedback == "bandit"
        assert not isinstance(learner, FullInformationLearner)
    full = b.FullInformationRidge()
    assert isinstance(full, FullInformationLearner) and full.feedback == "full"
    assert not isinstance(b.UCB1(), ContextualBanditLearner)  # a k-armed policy declares no feedback


def test_simulate_names_run_contextual_for_a_contextual_problem():
    with pytest.raises(ValueError, match="contextual problem: run it with bellkit.bandits.run_contextual"):
        b.simulate(b.digits_bandit(), b.UCB1(), runs=2, steps=5)
    with pytest.raises(TypeError, match="simulate needs a k-armed bandit problem"):
        b.simulate(object(), b.UCB1(), runs=2, steps=5)


def test_run_contextual_refuses_what_is_not_a_contextual_learner():
    with pytest.raises(TypeError, match="is not a contextual learner"):
        b.run_contextual(b.digits_bandit(), b.UCB1(), steps=10)
    with pytest.raises(TypeError, match="needs a contextual problem"):
        b.run_contextual(b.Testbed(), b.LinUCB(), steps=10)


def test_the_ridge_learners_share_one_model():
    """The same data give LinUCB, linear Thompson and the greedy regressor the same ridge state."""
    rng = np.random.default_rng(0)
    learners = [b.LinUCB(reg=2.0), b.LinearThompson(reg=2.0), b.EpsilonGreedyRegressor(reg=2.0)]
    states = [learner.init(3, 4) for learner in learners]
    full = b.FullInformationRidge(reg=2.0)
    full_state = full.init(3, 4)
    X, Y = [], []
    for _ in range(50):
        x, rewards = rng.standard_normal(4), rng.random(3)
        X.append(x)
        Y.append(rewards)
        for i, learner in enumerate(learners):
            for arm in range(3):
                states[i] = learner.update(states[i], x, arm, rewards[arm])
        full_state = full.update_all(full_state, x, rewards)
    for state in (*states[1:], full_state):
        for mine, theirs in zip(states[0], state, strict=True):
            np.testing.assert_array_equal(mine, theirs)
    X, Y = np.array(X), np.array(Y)
    direct = np.linalg.solve(2.0 * np.eye(4) + X.T @ X, X.T @ Y).T  # the ridge solution, per arm
    np.testing.assert_allclose(states[0].theta, direct, rtol=1e-9, atol=1e-12)


def test_per_state_learns_each_state_with_its_own_step_count():
    problem = TabularContextual(means=np.array([[0.1, 0.9], [0.8, 0.2]]))
    res = b.run_contextual(problem, b.PerState(b.UCB1(1.0), n_states=2), steps=400, seed=0)
    assert res.cumulative_accuracy > 0.7
