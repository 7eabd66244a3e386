"""Environments written in JAX, for the compiled path: reset and step are pure functions.

``CartPole`` reproduces Gymnasium's ``CartPole-v1`` (Barto, Sutton and Anderson 1983; the Euler
integrator, the 12 degree / 2.4 m failure thresholds, reward 1 per step, truncation at 500 steps)
in float32; the tests check it step for step against Gymnasium's own environment. Gymnasium's
``phys2d/CartPole-v1`` is not used: it needs flax, and its ``polemass_length`` is ``masspole +
length`` (0.6) instead of ``masspole * length`` (0.05), so its dynamics differ from CartPole-v1.
gymnax was not used either: it pins gymnasium below 1.4, which bellkit needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp


class EnvState(NamedTuple):
    """One CartPole's state: physics ``(x, x_dot, theta, theta_dot)``, step count, return, key."""

    physics: jax.Array
    steps: jax.Array
    episode_return: jax.Array
    key: jax.Array


class TimeStep(NamedTuple):
    """What one step returns (after an automatic reset when the episode ended).

    Attributes:
        obs: Observation to act on next (the reset observation if the episode ended).
        reward: Reward of the step.
        terminated: The pole fell or the cart left the track.
        truncated: The step limit was reached.
        final_obs: Observation the step reached (differs from ``obs`` when the episode ended).
        episode_return: Return of the episode that ended at this step (0 when none ended).
    """

    obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    final_obs: jax.Array
    episode_return: jax.Array


@dataclass(frozen=True)
class CartPole:
    """CartPole-v1 as pure JAX functions (``reset(key)``, ``step(state, action)``).

    Attributes:
        max_episode_steps: Truncation limit (500 as in CartPole-v1).
    """

    max_episode_steps: int = 500
    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5
    force_mag: float = 10.0
    tau: float = 0.02
    theta_threshold: float = 12 * 2 * math.pi / 360
    x_threshold: float = 2.4

    name = "CartPole-v1"
    obs_shape = (4,)
    num_actions = 2
    obs_dtype = jnp.float32

    def reset(self, key: jax.Array) -> tuple[EnvState, jax.Array]:
        """A new episode: each state variable uniform in [-0.05, 0.05]."""
        key, k = jax.random.split(key)
        physics = jax.random.uniform(k, (4,), jnp.float32, -0.05, 0.05)
        state = EnvState(physics, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.float32), key)
        return state, physics

    def dynamics(self, physics: jax.Array, action: jax.Array) -> jax.Array:
        """One Euler step of the cart-pole equations of motion (Gymnasium's formulas)."""
        x, x_dot, theta, theta_dot = physics
        total_mass = self.masspole + self.masscart
        polemass_length = self.masspole * self.length
        force = jnp.where(action == 1, self.force_mag, -self.force_mag)
        cos, sin = jnp.cos(theta), jnp.sin(theta)
        temp = (force + polemass_length * theta_dot**2 * sin) / total_mass
        theta_acc = (self.gravity * sin - cos * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * cos**2 / total_mass)
        )
        x_acc = temp - polemass_length * theta_acc * cos / total_mass
        return jnp.stack(
            [
                x + self.tau * x_dot,
                x_dot + self.tau * x_acc,
                theta + self.tau * theta_dot,
                theta_dot + self.tau * theta_acc,
            ]
        ).astype(jnp.float32)

    def step(self, state: EnvState, action: jax.Array) -> tuple[EnvState, TimeStep]:
        """Advance one step; an episode that ends is reset in the same call."""
        physics = self.dynamics(state.physics, action)
        x, theta = physics[0], physics[2]
        terminated = (jnp.abs(x) > self.x_threshold) | (jnp.abs(theta) > self.theta_threshold)
        steps = state.steps + 1
        truncated = steps >= self.max_episode_steps
        reward = jnp.float32(1.0)
        episode_return = state.episode_return + reward
        done = terminated | truncated
        reset_state, reset_obs = self.reset(state.key)
        running = EnvState(physics, steps, episode_return, state.key)
        new_state = jax.tree.map(lambda r, c: jnp.where(done, r, c), reset_state, running)
        obs = jnp.where(done, reset_obs, physics)
        return new_state, TimeStep(
            obs=obs,
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            final_obs=physics,
            episode_return=jnp.where(done, episode_return, 0.0),
        )


JAX_ENVS: dict[str, type[CartPole]] = {"CartPole-v1": CartPole}


def make_jax_env(name: str) -> CartPole:
    """The JAX version of a Gymnasium env id (only ``CartPole-v1`` so far)."""
    if name not in JAX_ENVS:
        raise ValueError(f"no JAX version of {name!r}; compiled training supports {sorted(JAX_ENVS)}")
    return JAX_ENVS[name]()
