import numpy as np
import pytest

from bellkit import bandits as b


@pytest.fixture(scope="module")
def digits():
    return b.digits_bandit()


def test_digits_price_of_partial_information(digits):
    linucb = b.run_contextual(digits, b.LinUCB(0.5), seed=0)
    full = b.run_contextual(digits, b.FullInformationRidge(), seed=0)
    greedy = b.run_contextual(digits, b.EpsilonGreedyRegressor(0.05), seed=0)
    assert digits.k == 10 and linucb.rewards.size == 1797
    # One pass: bandit feedback costs accuracy, and directed exploration beats epsilon-greedy.
    assert full.cumulative_accuracy > linucb.cumulative_accuracy > greedy.cumulative_accuracy
    assert linucb.cumulative_accuracy > 0.8 and full.cumulative_accuracy > 0.88


def test_linear_payoff_regret_is_sublinear():
    res = b.run_contextual(b.LinearPayoff(k=5, d=10, noise_sd=0.1), b.LinUCB(1.0), steps=4000, seed=1)
    regret = np.cumsum(res.best - res.rewards)
    assert regret[3999] - regret[1999] < 0.6 * regret[1999]  # the second half costs less
    ts = b.run_contextual(b.LinearPayoff(k=5, d=10, noise_sd=0.1), b.LinearThompson(0.25), steps=4000, seed=1)
    assert np.cumsum(ts.best - ts.rewards)[-1] < 4000 * 0.2


def test_per_state_wrapper_learns_each_state():
    means = np.array([[0.1, 0.9], [0.9, 0.1], [0.5, 0.6]])
    res = b.run_contextual(b.TabularContextual(means), b.PerState(b.UCB1(1.0), 3), steps=6000, seed=2)
    X, _ = b.TabularContextual(means).stream(np.random.default_rng(2), 6000)
    s = X.argmax(axis=1)
    late = slice(3000, None)
    assert (res.actions[late][s[late] == 0] == 1).mean() > 0.9
    assert (res.actions[late][s[late] == 1] == 0).mean() > 0.9


def test_contextual_errors():
    with pytest.raises(ValueError, match="SupervisedBandit needs X"):
        b.SupervisedBandit(np.zeros((3, 2)), np.zeros(2, dtype=int))
