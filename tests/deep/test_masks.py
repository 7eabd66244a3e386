"""Invalid-action masking: exploration, greedy actions and the target's max see only allowed actions."""

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from bellkit.deep import DQN, DQNConfig
from bellkit.deep.losses import td_target
from bellkit.deep.replay import Batch
from bellkit.deep.updates import allowed_action, masked_greedy
from tests.deep.test_agent import same_tree

CELLS = 8


def allowed(cell: int) -> np.ndarray:
    """Left from any cell but the first; right only from even cells; jump (+3) only from cells 0 and 3."""
    return np.array([cell > 0, cell % 2 == 0, cell in (0, 3)])


class MaskedChain(gym.Env):
    """A chain of cells with a goal at the end (reward 1); a forbidden action raises, so masks matter."""

    observation_space = gym.spaces.Box(0.0, 1.0, (CELLS,), np.float32)
    action_space = gym.spaces.Discrete(3)

    def __init__(self, via_method: bool = False) -> None:
        self.via_method = via_method
        self.cell = 0

    def _obs(self):
        return np.eye(CELLS, dtype=np.float32)[self.cell]

    def _info(self):
        return {} if self.via_method else {"action_mask": allowed(self.cell)}

    def action_masks(self):
        return allowed(self.cell)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell = int(self.np_random.integers(0, 3))
        return self._obs(), self._info()

    def step(self, action):
        if not allowed(self.cell)[action]:
            raise RuntimeError(f"action {action} is forbidden in cell {self.cell}")
        self.cell = min(self.cell + (-1, 1, 3)[action], CELLS - 1)
        done = self.cell == CELLS - 1
        return self._obs(), float(done), done, False, self._info()


CFG = DQNConfig(
    hidden_sizes=(16,), batch_size=16, buffer_size=1_000, learning_starts=100, train_freq=4,
    gradient_steps=1, target_update_interval=50, exploration_fraction=0.5, gamma=0.9,
)  # fmt: skip


def chain(via_method=False):
    return gym.wrappers.TimeLimit(MaskedChain(via_method), max_episode_steps=30)


def test_masked_training_never_takes_a_forbidden_action_and_stores_next_masks():
    agent = DQN(chain(), CFG, seed=0).learn(1_500)  # the env raises on a forbidden action
    assert agent.core.masked and len(agent.episode_returns) > 10
    replay = agent.state.replay
    cells = np.argmax(np.asarray(replay.next_obs[:, 0]), axis=1)
    expected = np.stack([allowed(c) for c in cells])
    np.testing.assert_array_equal(np.asarray(replay.next_mask[:, 0]), expected)
    for cell in range(CELLS - 1):  # greedy actions are allowed ones, from every cell
        obs = np.eye(CELLS, dtype=np.float32)[cell]
        assert allowed(cell)[agent.predict(obs, action_mask=allowed(cell))]
    assert agent.evaluate(chain(), episodes=3).shape == (3,)


def test_masks_from_an_action_masks_method():
    agent = DQN(chain(via_method=True), CFG, seed=1).learn(400)
    assert agent.core.masked and agent._mask is not None


def test_masked_resume_equals_uninterrupted(tmp_path):
    whole = DQN(chain(), CFG, seed=2).learn(1_000)
    ckpt = tmp_path / "masked.ckpt"
    DQN(chain(), CFG, seed=2).learn(1_000, checkpoint=ckpt, callback=lambda a, info: info.env_steps < 613)
    resumed = DQN.resume(ckpt, env=chain())  # the env is put back by replaying its recorded actions
    assert resumed._env_steps == 613 and resumed._mask is not None
    resumed.learn(1_000)
    assert same_tree(resumed.state, whole.state)
    assert resumed.episode_returns == whole.episode_returns
    np.testing.assert_array_equal(resumed._mask, whole._mask)


def test_target_max_runs_over_allowed_actions_only():
    q_next = jnp.array([[1.0, 5.0, 2.0], [3.0, 0.0, 9.0]])
    mask = jnp.array([[True, False, True], [True, True, False]])
    batch = Batch(
        obs=jnp.zeros((2, 1)), action=jnp.zeros(2, jnp.int32), reward=jnp.array([0.5, 0.0]),
        next_obs=jnp.zeros((2, 1)), discount=jnp.array([0.9, 1.0]), next_mask=mask,
    )  # fmt: skip
    np.testing.assert_allclose(td_target(batch, q_next), [0.5 + 0.9 * 2.0, 3.0])
    np.testing.assert_allclose(td_target(batch._replace(next_mask=None), q_next), [0.5 + 0.9 * 5.0, 9.0])
    # Double DQN: the online net picks among allowed actions, the target net values the pick
    online = jnp.array([[0.0, 9.0, 1.0], [0.0, 1.0, 9.0]])
    np.testing.assert_allclose(td_target(batch, q_next, online), [0.5 + 0.9 * 2.0, 0.0])


def test_random_and_greedy_choices_among_allowed_actions():
    mask = np.array([[True, False, True, True]] * 30_000)
    u = np.random.default_rng(0).random(30_000)
    picks = allowed_action(mask, u)
    assert set(picks.tolist()) == {0, 2, 3}
    np.testing.assert_allclose(np.bincount(picks, minlength=4)[[0, 2, 3]] / 30_000, 1 / 3, atol=0.01)
    q = np.array([[1.0, 7.0, 3.0, 2.0]])
    assert masked_greedy(q, mask[:1])[0] == 2 and masked_greedy(q, None)[0] == 1
    assert jax.numpy.argmax(q[0]) == 1
