"""DQN's one training rule: the Gymnasium agent and the compiled trainer decide alike."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bellkit.deep import DQN, CartPole, DQNConfig, train_many
from bellkit.deep.updates import DQNCore

TINY = {"hidden_sizes": (16,), "batch_size": 8, "buffer_size": 512, "exploration_fraction": 0.5}
CONFIGS = {
    # train_freq < n_step with learning_starts = 0: the n-step window must fill first.
    "train_freq<n_step, learning_starts=0, 2 envs": DQNConfig(
        **TINY,
        train_freq=1,
        n_step=3,
        learning_starts=0,
        num_envs=2,
        target_update_interval=6,
        gradient_steps=1,
    ),
    "learning_starts not a multiple of the period": DQNConfig(
        **TINY,
        train_freq=4,
        n_step=1,
        learning_starts=10,
        num_envs=1,
        target_update_interval=8,
        gradient_steps=2,
    ),
    "3 envs, n_step 2, soft target": DQNConfig(
        **TINY, train_freq=2, n_step=2, learning_starts=5, num_envs=3, target_update_interval=4, tau=0.5
    ),
}


def _core(cfg: DQNConfig) -> DQNCore:
    return DQNCore(cfg, (4,), jnp.float32, 2)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_the_rule_reads_the_same_on_ints_and_on_traced_arrays(name):
    core = _core(CONFIGS[name])
    n_envs = core.config.num_envs
    traced = jax.jit(lambda v, e: tuple(core.decisions(v, e)))
    for v in range(0, 40):
        plain = core.decisions(v, v * n_envs)
        train, target = traced(jnp.int32(v), jnp.int32(v * n_envs))
        assert (bool(plain.train), bool(plain.update_target)) == (bool(train), bool(target)), v


def test_the_rule_waits_for_a_full_n_step_window():
    core = _core(CONFIGS["train_freq<n_step, learning_starts=0, 2 envs"])
    trains = [v for v in range(1, 10) if core.decisions(v, 2 * v).train]
    assert trains == [3, 4, 5, 6, 7, 8, 9]  # not at 1 and 2: the buffer holds fewer than 3 steps per env


def _expected_training_steps(cfg: DQNConfig, vec_steps: int) -> list[int]:
    core = _core(cfg)
    return [v * cfg.num_envs for v in range(1, vec_steps + 1) if core.decisions(v, v * cfg.num_envs).train]


@pytest.mark.parametrize("name", list(CONFIGS)[:2])
def test_agent_and_compiled_trainer_train_at_the_same_steps(name):
    cfg = CONFIGS[name]
    total = 48 * cfg.num_envs * cfg.train_freq
    agent = DQN("CartPole-v1", cfg, seed=0).learn(total)
    agent_steps = [s for s, _ in agent.losses]
    many = train_many(cfg, CartPole(), [0], total, eval_episodes=1)
    phases = total // cfg.num_envs // cfg.train_freq
    compiled_steps = [
        (i + 1) * cfg.train_freq * cfg.num_envs for i in range(phases) if not math.isnan(many.losses[0, i])
    ]
    expected = _expected_training_steps(cfg, total // cfg.num_envs)
    assert agent_steps == expected
    assert compiled_steps == expected
    assert np.isfinite([loss for _, loss in agent.losses]).all()
