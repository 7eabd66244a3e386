import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bellkit as bk


@pytest.mark.parametrize(
    "mdp",
    [
        bk.examples.robot_line(),
        bk.examples.gridworld_4x4(),
        bk.examples.random_mdp(50, 3, 4, seed=1),
        bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99),
    ],
    ids=["robot", "grid4", "random-sparse", "frozenlake"],
)
def test_env_checker_passes(mdp):
    env = mdp.to_env(seed=0, max_steps=50)
    check_env(env, skip_render_check=True)
    assert isinstance(env.observation_space, gym.spaces.Discrete)
    assert env.observation_space.n == mdp.n_states and env.action_space.n == mdp.n_actions


def test_robot_starts_at_origin_and_rewards_match():
    m = bk.examples.robot_line()
    env = m.to_env(seed=3)
    s, _ = env.reset()
    assert m.states[int(s)] == 0
    _, r, terminated, truncated, _ = env.step(m.action_index("left"))
    assert r == 1.0 and not terminated and not truncated


def test_empirical_transition_frequencies():
    m = bk.examples.robot_line()
    env = m.to_env(seed=7)
    env.reset()
    s0 = m.state_index(0)
    counts = np.zeros(m.n_states)
    n = 20_000
    for _ in range(n):
        env.unwrapped._state = s0
        s, *_ = env.step(1)
        counts[s] += 1
    # T(0, right, 1) = 0.99: 5 standard errors
    assert abs(counts[m.state_index(1)] / n - 0.99) < 5 * np.sqrt(0.99 * 0.01 / n)


def test_terminal_and_truncation():
    m = bk.examples.gridworld_4x4()
    env = m.to_env(seed=0, max_steps=3)
    env.reset(seed=1)
    env.unwrapped._state = 1
    _, r, terminated, truncated, _ = env.step(m.action_index("west"))
    assert terminated and not truncated and r == -1.0
    env.reset(seed=1)
    env.unwrapped._state = 5
    flags = [env.step(m.action_index("south"))[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_same_seed_same_trajectory():
    m = bk.examples.random_mdp(30, 2, 3, seed=0)

    def roll(seed):
        env = m.to_env(max_steps=100)
        s, _ = env.reset(seed=seed)
        out = [int(s)]
        for t in range(100):
            s, *_ = env.step(t % 2)
            out.append(int(s))
        return out

    assert roll(5) == roll(5)
    assert roll(5) != roll(6)


def test_bad_action_and_step_before_reset():
    env = bk.examples.robot_line().to_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 5"):
        env.step(5)
    g = bk.examples.gambler(goal=10).to_env(strict=True)
    g.reset(seed=0)
    g.unwrapped._state = 1
    with pytest.raises(ValueError, match="not allowed in state 1"):
        g.step(4)
    lenient = bk.examples.gambler(goal=10).to_env()  # the default: a no-op, flagged in info
    lenient.reset(seed=0)
    lenient.unwrapped._state = 1
    s, r, term, trunc, info = lenient.step(4)
    assert (s, r, term, trunc, info["invalid_action"]) == (1, 0.0, False, False, True)
    with pytest.raises(ValueError, match="max_steps"):
        bk.examples.robot_line().to_env(max_steps=0)
