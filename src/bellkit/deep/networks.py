"""The Q-network: a multilayer perceptron with a plain or a dueling head (equinox)."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp

from bellkit.deep.config import DQNConfig

_ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {"relu": jax.nn.relu, "tanh": jnp.tanh}


class QNetwork(eqx.Module):
    """``Q(s, .)``: one observation in, one value per action out (``jax.vmap`` it for batches).

    Layers are ``equinox.nn.Linear`` with its default initialisation (uniform in +-1/sqrt(fan_in),
    the same as PyTorch's, so results are comparable with Stable-Baselines3's).
    """

    layers: tuple[eqx.nn.Linear, ...]
    value_head: eqx.nn.Linear | None
    advantage_head: eqx.nn.Linear
    activation: str = eqx.field(static=True)

    def __init__(self, obs_dim: int, num_actions: int, config: DQNConfig, *, key: jax.Array) -> None:
        """Build the layers.

        Args:
            obs_dim: Length of the (flattened) observation vector.
            num_actions: Number of discrete actions.
            config: Supplies ``hidden_sizes``, ``activation`` and ``dueling``.
            key: PRNG key for the initial weights.
        """
        sizes = (obs_dim, *config.hidden_sizes)
        keys = jax.random.split(key, len(sizes) + 1)
        pairs = zip(sizes[:-1], sizes[1:], keys[: len(sizes) - 1], strict=True)
        self.layers = tuple(eqx.nn.Linear(n_in, n_out, key=k) for n_in, n_out, k in pairs)
        self.advantage_head = eqx.nn.Linear(sizes[-1], num_actions, key=keys[-2])
        self.value_head = eqx.nn.Linear(sizes[-1], 1, key=keys[-1]) if config.dueling else None
        self.activation = config.activation

    def __call__(self, obs: jax.Array) -> jax.Array:
        """Action values for one observation, shape ``(num_actions,)``."""
        act = _ACTIVATIONS[self.activation]
        h = jnp.ravel(obs).astype(jnp.float32)
        for layer in self.layers:
            h = act(layer(h))
        advantage = self.advantage_head(h)
        if self.value_head is None:
            return advantage
        return self.value_head(h) + advantage - jnp.mean(advantage)


def batched_q(network: QNetwork, obs: jax.Array) -> jax.Array:
    """Action values for a batch of observations, shape ``(batch, num_actions)``."""
    return jax.vmap(network)(obs)
