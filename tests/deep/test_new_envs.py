"""The JAX Acrobot, MountainCar and DeepSea against Gymnasium's envs and bellkit's DeepSea model."""

import subprocess
import sys

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bellkit as bk
from bellkit.deep import Acrobot, CartPole, DeepSea, MountainCar, make_jax_env, train_many


@pytest.mark.parametrize(
    ("jax_env", "env_id"),
    [(Acrobot(), "Acrobot-v1"), (MountainCar(), "MountainCar-v0"), (CartPole(), "CartPole-v1")],
)
def test_each_step_matches_gymnasium_from_the_same_state(jax_env, env_id):
    """10^4 random steps: from Gymnasium's state, the JAX step's observation, termination and reward."""
    gym_env = gym.make(env_id).unwrapped
    gym_env.reset(seed=0)
    rng = np.random.default_rng(0)
    states, actions, observations, terminals, rewards = [], [], [], [], []
    for _ in range(10_000):
        action = int(rng.integers(gym_env.action_space.n))
        states.append(np.asarray(gym_env.state, np.float64))
        obs, reward, terminated, _, _ = gym_env.step(action)
        actions.append(action)
        observations.append(obs)
        terminals.append(terminated)
        rewards.append(reward)
        if terminated or rng.random() < 0.005:  # also restart now and then, from fresh states
            gym_env.reset(seed=int(rng.integers(2**31)))

    def step(physics, action):
        nxt = jax_env.dynamics(physics, action, None)
        terminated = jax_env.terminal(nxt)
        return jax_env.observe(nxt), terminated, jax_env.reward(physics, action, terminated, None)

    physics = jnp.asarray(np.stack(states), jnp.float32)
    obs, terminated, reward = jax.jit(jax.vmap(step))(physics, jnp.asarray(actions, jnp.int32))
    g_obs = np.stack(observations)
    worst = float(np.max(np.abs(np.asarray(obs) - g_obs) / (1.0 + np.abs(g_obs))))
    assert worst < 1e-6, worst  # float32 against Gymnasium's float64: agreement to float32's rounding
    np.testing.assert_array_equal(np.asarray(terminated), terminals)
    np.testing.assert_array_equal(np.asarray(reward), rewards)
    # the goal itself, from states around it (random pushes rarely get there)
    if env_id == "Acrobot-v1":
        near = rng.uniform(-1, 1, size=(200, 4)) * [np.pi, np.pi, 1, 1]
    elif env_id == "MountainCar-v0":
        near = np.stack([rng.uniform(0.4, 0.55, 200), rng.uniform(-0.07, 0.07, 200)], axis=1)
    else:
        near = rng.uniform(-0.25, 0.25, size=(200, 4))
    one, ended = jax.jit(step), 0
    for state in near:
        gym_env.state = state.copy()
        gym_env.steps_beyond_terminated = None  # CartPole warns on a step after its terminal one
        g_terminated = gym_env.step(1)[2]
        assert bool(one(jnp.asarray(state, jnp.float32), jnp.int32(1))[1]) == g_terminated
        ended += g_terminated
    assert 0 < ended < len(near)  # both sides of the goal's boundary were checked


@pytest.mark.parametrize("jax_env", [Acrobot(), MountainCar()])
def test_reset_and_episode_limits(jax_env):
    state, obs = jax_env.reset(jax.random.key(0))
    assert obs.shape == jax_env.obs_shape
    low, high = (-0.1, 0.1) if isinstance(jax_env, Acrobot) else (-0.6, -0.4)
    first = np.asarray(state.physics)[0]
    assert low <= first <= high
    step = jax.jit(jax_env.step)
    truncated = 0
    for _ in range(jax_env.max_episode_steps):
        state, ts = step(state, jnp.int32(1))  # "do nothing" never reaches either goal
        truncated += int(ts.truncated)
    assert truncated == 1 and float(ts.episode_return) == -jax_env.max_episode_steps


def test_gymnasium_deep_sea_is_the_finite_model():
    n, seed = 6, 4
    env = gym.make("bellkit/DeepSea-v0", size=n, mapping_seed=seed)
    mdp = bk.examples.deep_sea(n, seed=seed)
    np.testing.assert_array_equal(env.unwrapped.mapping, bk.examples.deep_sea_mapping(n, seed))
    rng = np.random.default_rng(0)
    T = mdp.T.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    for _ in range(50):
        obs, _ = env.reset()
        assert obs.shape == (n, n) and obs[0, 0] == 1.0 and obs.sum() == 1.0
        s, done, ret = 0, False, 0.0
        while not done:
            a = int(rng.integers(2))
            obs, reward, done, truncated, _ = env.step(a)
            nxt = int(np.argmax(T[s, a]))
            assert reward == pytest.approx(mdp.R[s, a])
            if nxt == n * n:
                assert done and obs.sum() == 0.0  # bsuite's final observation is all zeros
            else:
                r, c = divmod(nxt, n)
                assert obs[r, c] == 1.0 and not done
            s, ret = nxt, ret + reward
            assert not truncated
    assert env.unwrapped.optimal_return == pytest.approx(0.99)
    # always "right": the treasure
    env.reset()
    total = sum(env.step(int(env.unwrapped.mapping[r, r]))[1] for r in range(n))
    assert total == pytest.approx(0.99)


def test_gymnasium_deep_sea_draws_bsuites_mapping_from_the_first_reset_seed():
    env = gym.make("bellkit/DeepSea-v0", size=5).unwrapped
    env.reset(seed=11)
    np.testing.assert_array_equal(env.mapping, bk.examples.deep_sea_mapping(5, 11))
    env.reset(seed=12)  # fixed for the env's life, as bsuite's
    np.testing.assert_array_equal(env.mapping, bk.examples.deep_sea_mapping(5, 11))
    plain = gym.make("bellkit/DeepSea-v0", size=3, randomize_actions=False).unwrapped
    assert (plain.mapping == 1).all()
    with pytest.raises(ValueError, match="size"):
        gym.make("bellkit/DeepSea-v0", size=0)
    with pytest.raises(ValueError, match="action must be 0 or 1"):
        e = gym.make("bellkit/DeepSea-v0", size=3).unwrapped
        e.reset(seed=0)
        e.step(2)


def test_importing_bellkit_registers_the_id_without_importing_gymnasium():
    code = (
        "import sys, bellkit\n"
        "assert 'gymnasium' not in sys.modules\n"
        "import gymnasium as gym\n"
        "env = gym.make('bellkit/DeepSea-v0', size=4)\n"
        "print(env.reset(seed=0)[0].shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(4, 4)"


def test_jax_deep_sea_is_the_finite_model_with_its_drawn_mapping():
    n = 5
    env = DeepSea(n)
    state, obs = env.reset(jax.random.key(3))
    mapping = np.asarray(state.params)
    assert set(np.unique(mapping)) <= {0, 1} and obs.shape == (n, n)
    mdp = bk.examples.deep_sea(n, mapping=mapping)
    T = mdp.T.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    step = jax.jit(env.step)
    rng = np.random.default_rng(1)
    s = 0
    for _ in range(400):
        a = int(rng.integers(2))
        state, ts = step(state, jnp.int32(a))
        nxt = int(np.argmax(T[s, a]))
        assert float(ts.reward) == pytest.approx(mdp.R[s, a], abs=1e-7)
        assert bool(ts.terminated) == (nxt == n * n)
        if nxt == n * n:
            assert float(np.asarray(ts.final_obs).sum()) == 0.0 and np.asarray(ts.obs)[0, 0] == 1.0
            s = 0
        else:
            assert np.asarray(ts.final_obs)[divmod(nxt, n)] == 1.0
            s = nxt
        np.testing.assert_array_equal(np.asarray(state.params), mapping)  # kept across resets
    with pytest.raises(ValueError, match="either seed or mapping"):
        bk.examples.deep_sea(n, seed=1, mapping=mapping)
    assert make_jax_env("bellkit/DeepSea-v0").size == 10


def test_bootstrapped_dqn_with_priors_solves_deep_sea_8():
    """Osband et al. (2018): the ensemble with priors finds DeepSea's treasure and keeps it."""
    from benchmarks.dqn_tricks import deepsea_configs

    config = deepsea_configs()["bootstrapped"]
    res = train_many(config, DeepSea(8), [0, 1], 8 * 150, eval_episodes=1)
    for returns in res.episode_return:
        assert len(returns) == 150
        first = np.flatnonzero(returns > 0.5)
        assert first.size and first[0] < 120, first[:1]  # epsilon-greedy: about 2^8 / epsilon episodes
        assert (
            returns[-20:].mean() > 0.8
        )  # it keeps the treasure (0.99 an episode; exploring heads miss some)
    np.testing.assert_allclose(res.eval_returns, 0.99, atol=1e-5)  # the greedy mean of the heads


@pytest.mark.parametrize("size", [0, -3, True, 2.5, 10**7])
def test_deep_sea_refuses_sizes_that_cannot_be(size):
    with pytest.raises(ValueError, match="size|memory"):
        DeepSea(size)
    with pytest.raises(ValueError, match="size|memory"):
        gym.make("bellkit/DeepSea-v0", size=size)
