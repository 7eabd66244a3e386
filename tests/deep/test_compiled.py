"""The compiled path: many seeds in one call on the JAX CartPole."""

import numpy as np
import pytest

from bellkit.deep import CartPole, DQNConfig, train_many

SMALL = DQNConfig(
    hidden_sizes=(64, 64),
    learning_rate=1e-3,
    buffer_size=10_000,
    learning_starts=500,
    train_freq=4,
    gradient_steps=1,
    target_update_interval=500,
    exploration_fraction=0.2,
)


@pytest.fixture(scope="module")
def three_seeds():
    return train_many(SMALL, "CartPole-v1", [0, 1, 2], 10_000, eval_episodes=5)


def test_learns_cartpole_on_every_seed(three_seeds):
    assert three_seeds.eval_returns.shape == (3, 5)
    assert (three_seeds.eval_returns.mean(axis=1) >= 100).all(), three_seeds.eval_returns  # random: about 22
    for ends, rets in zip(three_seeds.episode_end, three_seeds.episode_return, strict=True):
        assert ends[-1] <= 10_000 and np.all(np.diff(ends) >= 0)
        assert rets.max() <= 500 and rets.min() >= 8
        assert rets[-5:].mean() > rets[:20].mean()  # later episodes are longer than the first random ones


def test_seed_results_do_not_depend_on_the_batch(three_seeds):
    alone = train_many(SMALL, CartPole(), [1], 10_000, eval_episodes=5)
    np.testing.assert_allclose(alone.episode_return[0][:50], three_seeds.episode_return[1][:50])
    again = train_many(SMALL, CartPole(), [1], 10_000, eval_episodes=5)
    np.testing.assert_array_equal(alone.episode_return[0], again.episode_return[0])
    np.testing.assert_array_equal(alone.eval_returns, again.eval_returns)


def test_learning_curve_and_vector_envs():
    res = train_many(
        SMALL.replace(num_envs=4, train_freq=1, gradient_steps=1), "CartPole-v1", 2, 2_000, eval_episodes=2
    )
    steps, curve = res.learning_curve(points=10)
    assert steps[-1] == 2_000 and curve.shape == (2, 10)
    assert np.isfinite(curve[:, -1]).all()
    assert res.losses.shape == (2, 500)
    assert np.isnan(res.losses[:, :124]).all() and np.isfinite(res.losses[:, 126:]).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="no JAX version of 'LunarLander-v3'"):
        train_many(SMALL, "LunarLander-v3", 1, 1_000)
    with pytest.raises(ValueError, match="or a non-empty list of seeds, got \\[\\]"):
        train_many(SMALL, "CartPole-v1", [], 1_000)
