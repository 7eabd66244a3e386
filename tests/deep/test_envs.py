"""The JAX CartPole against Gymnasium's CartPole-v1, step for step."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from bellkit.deep.envs import CartPole


def test_one_step_matches_gymnasium_from_gymnasiums_own_states():
    env = gym.make("CartPole-v1")
    jenv = CartPole()
    step = jax.jit(jenv.dynamics)
    rng = np.random.default_rng(0)
    checked = 0
    for episode in range(30):
        env.reset(seed=episode)
        done = False
        while not done:
            state = np.array(env.unwrapped.state, dtype=np.float64)
            action = int(rng.integers(2))
            obs, reward, terminated, truncated, _ = env.step(action)
            ours = np.asarray(step(jnp.asarray(state, jnp.float32), jnp.int32(action)))
            np.testing.assert_allclose(ours, obs, rtol=2e-5, atol=2e-6)
            x, theta = ours[0], ours[2]
            margin = min(abs(abs(x) - 2.4), abs(abs(theta) - jenv.theta_threshold))
            if margin > 1e-5:  # float32 vs float64 may disagree only at the boundary itself
                assert bool((abs(x) > 2.4) | (abs(theta) > jenv.theta_threshold)) == terminated
            assert reward == 1.0
            done = terminated or truncated
            checked += 1
    assert checked > 300


def test_episode_protocol_truncation_reset_and_returns():
    jenv = CartPole(max_episode_steps=5)
    state, obs = jenv.reset(jax.random.key(0))
    assert obs.shape == (4,) and float(jnp.abs(obs).max()) <= 0.05
    returns = []
    for t in range(12):
        state, ts = jenv.step(state, jnp.int32(t % 2))  # alternating keeps the pole up for 5 steps
        if ts.terminated or ts.truncated:
            returns.append(float(ts.episode_return))
            assert not np.array_equal(np.asarray(ts.obs), np.asarray(ts.final_obs))
            assert int(state.steps) == 0
    assert returns == [5.0, 5.0]
    assert int(state.steps) == 2


def test_gymnasium_rejects_nothing_we_produce_initial_states():
    jenv = CartPole()
    _, obs = jax.vmap(jenv.reset)(jax.random.split(jax.random.key(3), 1000))
    space = gym.make("CartPole-v1").observation_space
    assert all(space.contains(np.asarray(o)) for o in obs)
    assert float(jnp.abs(obs).max()) <= 0.05 and float(jnp.abs(obs).mean()) > 0.02
