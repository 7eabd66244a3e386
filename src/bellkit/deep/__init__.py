"""Neural Q-learning: DQN in JAX + optax (``pip install 'bellkit[deep]'``).

``DQN(env, DQNConfig(), seed).learn(steps)`` trains on a Gymnasium env; ``train_many(config, env,
seeds, steps)`` trains many seeds in one compiled call on an environment written in JAX.
"""

from __future__ import annotations

from bellkit._extras import require

require("DQN (bellkit.deep)", "jax", "optax", "equinox")

from bellkit.deep import xla_cache  # noqa: E402

xla_cache.enable()

from bellkit.deep.agent import DQN  # noqa: E402
from bellkit.deep.compiled import ManyResult, train_many  # noqa: E402
from bellkit.deep.config import PRESETS, RL_ZOO, DQNConfig, preset  # noqa: E402
from bellkit.deep.envs import Acrobot, CartPole, DeepSea, MountainCar, make_jax_env  # noqa: E402
from bellkit.deep.hooks import StepInfo  # noqa: E402

__all__ = [
    "DQN",
    "PRESETS",
    "RL_ZOO",
    "Acrobot",
    "CartPole",
    "DQNConfig",
    "DeepSea",
    "ManyResult",
    "MountainCar",
    "StepInfo",
    "make_jax_env",
    "preset",
    "train_many",
]
