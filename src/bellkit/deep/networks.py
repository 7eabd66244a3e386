"""The Q-network: a multilayer perceptron with a plain or a dueling head (equinox).

The forward pass is written once, :func:`mlp_q`, over the array module it is given: ``jax.numpy``
when training, ``numpy`` when the Gymnasium agent acts on the host with a copy of the weights.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from bellkit.deep.config import DQNConfig

_ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {"relu": jax.nn.relu, "tanh": jnp.tanh}
_NUMPY_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "relu": lambda h: np.maximum(h, np.float32(0.0)),
    "tanh": np.tanh,
}


class MLPWeights(NamedTuple):
    """A Q-network's weights as plain arrays: ``(W, b)`` per layer, ``W`` of shape ``(out, in)``.

    Attributes:
        hidden: The hidden layers, input first.
        advantage: The output layer (the advantage stream of a dueling head).
        value: The dueling head's value stream, or None.
        activation: ``"relu"`` or ``"tanh"``.
        atoms: Outputs per action (C51's atoms, QR-DQN's quantiles; 1 for one value per action).
    """

    hidden: tuple[tuple[Any, Any], ...]
    advantage: tuple[Any, Any]
    value: tuple[Any, Any] | None
    activation: str
    atoms: int = 1


def _linear(layer: tuple[Any, Any], h: Any) -> Any:
    """``W h + b`` for one feature vector ``(in,)`` or a batch of rows ``(batch, in)``."""
    weight, bias = layer
    return h @ weight.T + bias


def mlp_q(weights: MLPWeights, h: Any, xp: Any) -> Any:
    """``Q(s, .)`` for a flat observation ``(obs_dim,)`` or a batch ``(batch, obs_dim)``.

    With ``atoms > 1`` each action has ``atoms`` outputs (a trailing axis): C51's logits or QR-DQN's
    quantiles; a dueling head then combines the streams atom by atom (as Rainbow does).

    Args:
        weights: The network's weights (jax or numpy arrays, as ``xp``).
        h: The observation(s), float32.
        xp: ``jax.numpy`` or ``numpy``.
    """
    act = _ACTIVATIONS[weights.activation] if xp is jnp else _NUMPY_ACTIVATIONS[weights.activation]
    for layer in weights.hidden:
        h = act(_linear(layer, h))
    advantage = _linear(weights.advantage, h)
    atoms = weights.atoms
    if atoms > 1:
        advantage = advantage.reshape(*advantage.shape[:-1], -1, atoms)
    if weights.value is None:
        return advantage
    value = _linear(weights.value, h)
    if atoms > 1:
        value = value.reshape(*value.shape[:-1], 1, atoms)
        return value + advantage - xp.mean(advantage, axis=-2, keepdims=True)
    return value + advantage - xp.mean(advantage, axis=-1, keepdims=True)


class QNetwork(eqx.Module):
    """``Q(s, .)``: one observation in, one value per action out (``jax.vmap`` it for batches).

    Layers are ``equinox.nn.Linear`` with its default initialisation (uniform in +-1/sqrt(fan_in),
    the same as PyTorch's, so results are comparable with Stable-Baselines3's).
    """

    layers: tuple[eqx.nn.Linear, ...]
    value_head: eqx.nn.Linear | None
    advantage_head: eqx.nn.Linear
    activation: str = eqx.field(static=True)
    atoms: int = eqx.field(static=True, default=1)

    def __init__(self, obs_dim: int, num_actions: int, config: DQNConfig, *, key: jax.Array) -> None:
        """Build the layers.

        Args:
            obs_dim: Length of the (flattened) observation vector.
            num_actions: Number of discrete actions.
            config: Supplies ``hidden_sizes``, ``activation``, ``dueling`` and the atoms per action.
            key: PRNG key for the initial weights.
        """
        sizes = (obs_dim, *config.hidden_sizes)
        keys = jax.random.split(key, len(sizes) + 1)
        pairs = zip(sizes[:-1], sizes[1:], keys[: len(sizes) - 1], strict=True)
        self.layers = tuple(eqx.nn.Linear(n_in, n_out, key=k) for n_in, n_out, k in pairs)
        atoms = config.atoms
        self.advantage_head = eqx.nn.Linear(sizes[-1], num_actions * atoms, key=keys[-2])
        self.value_head = eqx.nn.Linear(sizes[-1], atoms, key=keys[-1]) if config.dueling else None
        self.activation = config.activation
        self.atoms = atoms

    @property
    def weights(self) -> MLPWeights:
        """The weights as :class:`MLPWeights`."""
        value = self.value_head
        return MLPWeights(
            hidden=tuple((layer.weight, layer.bias) for layer in self.layers),
            advantage=(self.advantage_head.weight, self.advantage_head.bias),
            value=None if value is None else (value.weight, value.bias),
            activation=self.activation,
            atoms=self.atoms,
        )

    def __call__(self, obs: jax.Array) -> jax.Array:
        """Action values for one observation, ``(num_actions,)`` (``(num_actions, atoms)`` with atoms)."""
        q: jax.Array = mlp_q(self.weights, jnp.ravel(obs).astype(jnp.float32), jnp)
        return q


def batched_q(network: QNetwork, obs: jax.Array) -> jax.Array:
    """Action values for a batch of observations, ``(batch, num_actions)`` (``(..., atoms)`` with atoms)."""
    return jax.vmap(network)(obs)
