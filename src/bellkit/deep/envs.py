"""Environments written in JAX, for the compiled path: reset and step are pure functions.

``CartPole`` reproduces Gymnasium's ``CartPole-v1`` (Barto, Sutton and Anderson 1983; the Euler
integrator, the 12 degree / 2.4 m failure thresholds, reward 1 per step, truncation at 500 steps),
``Acrobot`` ``Acrobot-v1`` (Sutton 1996; the book's dynamics, RK4 over dt = 0.2, reward -1 until
the tip is a link's length above the pivot, 500 steps), ``MountainCar`` ``MountainCar-v0`` (Moore
1990; reward -1 until the car reaches 0.5, 200 steps) and ``DeepSea`` bsuite's deep_sea (the
dynamics of :func:`bellkit.mdp.examples.deep_sea`), all in float32; the tests check each step for
step against Gymnasium's own environments (and DeepSea against the finite model). Gymnasium
computes Acrobot and MountainCar in float64, so a float32 step from the same state agrees to
float32's rounding, not bit for bit. Gymnasium's
``phys2d/CartPole-v1`` is not used: it needs flax, and its ``polemass_length`` is ``masspole +
length`` (0.6) instead of ``masspole * length`` (0.05), so its dynamics differ from CartPole-v1.
gymnax was not used either: it pins gymnasium below 1.4, which bellkit needs.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from bellkit._memory import require_memory
from bellkit.specs import check_count, check_number


class EnvState(NamedTuple):
    """One env's state: its ``physics`` (the dynamic variables), step count, return and key.

    Attributes:
        physics: The dynamic variables (CartPole's ``(x, x_dot, theta, theta_dot)``, ...).
        steps: Steps in the current episode.
        episode_return: Undiscounted return so far in the current episode.
        key: The PRNG key for the next reset.
        params: Per-run constants drawn at the first reset (DeepSea's action mapping), or None.
    """

    physics: jax.Array
    steps: jax.Array
    episode_return: jax.Array
    key: jax.Array
    params: jax.Array | None = None


class TimeStep(NamedTuple):
    """What one step returns (after an automatic reset when the episode ended).

    Attributes:
        obs: Observation to act on next (the reset observation if the episode ended).
        reward: Reward of the step.
        terminated: The episode reached a terminal state.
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


class JaxEnv(ABC):
    """An episodic env as pure functions: ``reset(key)`` and ``step(state, action)`` with autoreset.

    A subclass gives ``initial`` (the first physics of an episode), ``dynamics``, ``observe``,
    ``terminal`` and ``reward``; the episode bookkeeping (step limit, return, reset in the same
    step) is here, once.
    """

    name: str = ""
    obs_shape: tuple[int, ...] = ()
    num_actions: int = 0
    obs_dtype = jnp.float32
    max_episode_steps: int = 0

    @abstractmethod
    def initial(self, key: jax.Array) -> jax.Array:
        """The physics an episode starts from."""
        ...

    def draw_params(self, key: jax.Array) -> jax.Array | None:
        """Per-run constants, drawn once at the first reset (none by default)."""
        return None

    @abstractmethod
    def dynamics(self, physics: jax.Array, action: jax.Array, params: jax.Array | None) -> jax.Array:
        """The physics after one step."""
        ...

    def observe(self, physics: jax.Array) -> jax.Array:
        """The observation of the physics."""
        return physics

    @abstractmethod
    def terminal(self, physics: jax.Array) -> jax.Array:
        """Whether the physics is a terminal state."""
        ...

    @abstractmethod
    def reward(
        self, physics: jax.Array, action: jax.Array, terminated: jax.Array, params: jax.Array | None
    ) -> jax.Array:
        """The reward of acting ``action`` in ``physics`` (``terminated``: the step ends the episode)."""
        ...

    def reset(self, key: jax.Array) -> tuple[EnvState, jax.Array]:
        """A new episode (and, for a new run, the per-run constants)."""
        key, k = jax.random.split(key)
        physics = self.initial(k)
        params = self.draw_params(jax.random.fold_in(k, 1))
        state = EnvState(physics, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.float32), key, params)
        return state, self.observe(physics)

    def step(self, state: EnvState, action: jax.Array) -> tuple[EnvState, TimeStep]:
        """Advance one step; an episode that ends is reset in the same call (the constants kept)."""
        physics = self.dynamics(state.physics, action, state.params)
        terminated = self.terminal(physics)
        reward = jnp.asarray(self.reward(state.physics, action, terminated, state.params), jnp.float32)
        steps = state.steps + 1
        truncated = (steps >= self.max_episode_steps) & ~terminated
        episode_return = state.episode_return + reward
        done = terminated | truncated
        reset_state, reset_obs = self.reset(state.key)
        reset_state = reset_state._replace(params=state.params)
        running = EnvState(physics, steps, episode_return, state.key, state.params)
        new_state = jax.tree.map(lambda r, c: jnp.where(done, r, c), reset_state, running)
        final_obs = self.observe(physics)
        obs = jnp.where(done, reset_obs, final_obs)
        return new_state, TimeStep(
            obs=obs,
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            final_obs=final_obs,
            episode_return=jnp.where(done, episode_return, 0.0),
        )


@dataclass(frozen=True)
class CartPole(JaxEnv):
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

    def initial(self, key: jax.Array) -> jax.Array:
        """Each state variable uniform in [-0.05, 0.05]."""
        return jax.random.uniform(key, (4,), jnp.float32, -0.05, 0.05)

    def dynamics(self, physics: jax.Array, action: jax.Array, params: jax.Array | None = None) -> jax.Array:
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

    def terminal(self, physics: jax.Array) -> jax.Array:
        """The pole fell past 12 degrees or the cart left the track."""
        return (jnp.abs(physics[0]) > self.x_threshold) | (jnp.abs(physics[2]) > self.theta_threshold)

    def reward(
        self, physics: jax.Array, action: jax.Array, terminated: jax.Array, params: jax.Array | None
    ) -> jax.Array:
        """1 for every step, the last included."""
        return jnp.ones((), jnp.float32)


def _wrap(x: jax.Array, low: float, high: float) -> jax.Array:
    """Gymnasium's ``wrap``: ``x`` moved by whole periods into ``[low, high]``."""
    diff = high - low
    return jnp.where(
        x > high,
        x - diff * jnp.ceil((x - high) / diff),
        jnp.where(x < low, x + diff * jnp.ceil((low - x) / diff), x),
    )


@dataclass(frozen=True)
class Acrobot(JaxEnv):
    """Acrobot-v1 as pure JAX functions: two links, torque -1, 0 or 1 on the joint between them.

    The state is ``(theta1, theta2, dtheta1, dtheta2)``; the observation ``(cos theta1, sin theta1,
    cos theta2, sin theta2, dtheta1, dtheta2)``. Gymnasium's "book" dynamics, one RK4 step of
    ``dt`` per action, angles wrapped to [-pi, pi] and velocities clipped to 4 pi and 9 pi.
    """

    max_episode_steps: int = 500
    dt: float = 0.2

    name = "Acrobot-v1"
    obs_shape = (6,)
    num_actions = 3

    def initial(self, key: jax.Array) -> jax.Array:
        """Each state variable uniform in [-0.1, 0.1]."""
        return jax.random.uniform(key, (4,), jnp.float32, -0.1, 0.1)

    @staticmethod
    def derivatives(s: jax.Array, torque: jax.Array) -> jax.Array:
        """``d/dt (theta1, theta2, dtheta1, dtheta2)``: Sutton and Barto's equations, unit masses."""
        m1 = m2 = l1 = i1 = i2 = 1.0
        lc1 = lc2 = 0.5
        g = 9.8
        theta1, theta2, dtheta1, dtheta2 = s[0], s[1], s[2], s[3]
        d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * jnp.cos(theta2)) + i1 + i2
        d2 = m2 * (lc2**2 + l1 * lc2 * jnp.cos(theta2)) + i2
        phi2 = m2 * lc2 * g * jnp.cos(theta1 + theta2 - math.pi / 2.0)
        phi1 = (
            -m2 * l1 * lc2 * dtheta2**2 * jnp.sin(theta2)
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * jnp.sin(theta2)
            + (m1 * lc1 + m2 * l1) * g * jnp.cos(theta1 - math.pi / 2)
            + phi2
        )
        ddtheta2 = (torque + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * jnp.sin(theta2) - phi2) / (
            m2 * lc2**2 + i2 - d2**2 / d1
        )
        ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
        return jnp.stack([dtheta1, dtheta2, ddtheta1, ddtheta2])

    def dynamics(self, physics: jax.Array, action: jax.Array, params: jax.Array | None = None) -> jax.Array:
        """One fourth-order Runge-Kutta step of ``dt``, then the wraps and clips."""
        torque = action.astype(jnp.float32) - 1.0
        h = self.dt
        k1 = self.derivatives(physics, torque)
        k2 = self.derivatives(physics + h / 2 * k1, torque)
        k3 = self.derivatives(physics + h / 2 * k2, torque)
        k4 = self.derivatives(physics + h * k3, torque)
        ns = physics + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return jnp.stack(
            [
                _wrap(ns[0], -math.pi, math.pi),
                _wrap(ns[1], -math.pi, math.pi),
                jnp.clip(ns[2], -4 * math.pi, 4 * math.pi),
                jnp.clip(ns[3], -9 * math.pi, 9 * math.pi),
            ]
        ).astype(jnp.float32)

    def observe(self, physics: jax.Array) -> jax.Array:
        """``(cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2)``."""
        t1, t2 = physics[0], physics[1]
        return jnp.stack([jnp.cos(t1), jnp.sin(t1), jnp.cos(t2), jnp.sin(t2), physics[2], physics[3]])

    def terminal(self, physics: jax.Array) -> jax.Array:
        """The free end is above the bar: ``-cos theta1 - cos(theta1 + theta2) > 1``."""
        return -jnp.cos(physics[0]) - jnp.cos(physics[1] + physics[0]) > 1.0

    def reward(
        self, physics: jax.Array, action: jax.Array, terminated: jax.Array, params: jax.Array | None
    ) -> jax.Array:
        """-1 per step, 0 for the step that reaches the goal."""
        return jnp.where(terminated, 0.0, -1.0)


@dataclass(frozen=True)
class MountainCar(JaxEnv):
    """MountainCar-v0 as pure JAX functions: push left, nothing or right; ``(position, velocity)``."""

    max_episode_steps: int = 200

    name = "MountainCar-v0"
    obs_shape = (2,)
    num_actions = 3

    def initial(self, key: jax.Array) -> jax.Array:
        """Position uniform in [-0.6, -0.4], velocity 0."""
        position = jax.random.uniform(key, (), jnp.float32, -0.6, -0.4)
        return jnp.stack([position, jnp.float32(0.0)])

    def dynamics(self, physics: jax.Array, action: jax.Array, params: jax.Array | None = None) -> jax.Array:
        """One step of the car: ``v += (a - 1) 0.001 - 0.0025 cos(3 x)`` clipped to 0.07, ``x += v``.

        The position is clipped to [-1.2, 0.6] and the car stops at the left wall.
        """
        position, velocity = physics[0], physics[1]
        velocity = velocity + (action.astype(jnp.float32) - 1.0) * 0.001 + jnp.cos(3 * position) * (-0.0025)
        velocity = jnp.clip(velocity, -0.07, 0.07)
        position = jnp.clip(position + velocity, -1.2, 0.6)
        velocity = jnp.where((position == -1.2) & (velocity < 0), 0.0, velocity)
        return jnp.stack([position, velocity]).astype(jnp.float32)

    def terminal(self, physics: jax.Array) -> jax.Array:
        """The car reached the flag at 0.5 (with any velocity >= 0)."""
        return (physics[0] >= 0.5) & (physics[1] >= 0.0)

    def reward(
        self, physics: jax.Array, action: jax.Array, terminated: jax.Array, params: jax.Array | None
    ) -> jax.Array:
        """-1 per step."""
        return -jnp.ones((), jnp.float32)


@dataclass(frozen=True)
class DeepSea(JaxEnv):
    """bsuite's DeepSea(N) as pure JAX functions: the dynamics of :func:`bellkit.mdp.examples.deep_sea`.

    The physics is ``(row, column)``; the observation the ``N x N`` one-hot grid (all zeros after the
    last row, as bsuite's). Each run draws its action mapping (which action is "right" in each
    cell) at its first reset, a fair coin per cell from the run's key (bsuite draws it with numpy's
    ``RandomState(seed)``; :class:`bellkit.mdp.deep_sea_env.DeepSeaEnv` does exactly that).

    Attributes:
        size: ``N``, the grid's side and the episode's length.
        move_cost: bsuite's unscaled move cost; "right" costs ``move_cost / N``.
        randomize_actions: Draw the mapping (else action 1 is "right" everywhere).
    """

    size: int = 10
    move_cost: float = 0.01
    randomize_actions: bool = True

    name = "bellkit/DeepSea-v0"
    num_actions = 2

    def __post_init__(self) -> None:
        """Refuse a size that is not a positive integer or whose grids cannot fit in memory."""
        object.__setattr__(self, "size", int(check_count("DeepSea.size", self.size)))
        require_memory(8 * self.size**2, f"DeepSea's {self.size} x {self.size} grid")
        check_number("DeepSea.move_cost", self.move_cost, finite=True)

    @property
    def obs_shape(self) -> tuple[int, ...]:  # type: ignore[override]
        """The one-hot grid, ``(N, N)``."""
        return (self.size, self.size)

    @property
    def max_episode_steps(self) -> int:  # type: ignore[override]
        """``N``: every episode terminates after ``N`` steps."""
        return self.size

    @property
    def optimal_return(self) -> float:
        """The best return: 1 less ``N`` moves right at ``move_cost / N`` each."""
        return 1.0 - self.move_cost

    def initial(self, key: jax.Array) -> jax.Array:
        """The top-left cell."""
        return jnp.zeros((2,), jnp.int32)

    def draw_params(self, key: jax.Array) -> jax.Array:
        """The action that is "right" in each cell, ``(N, N)`` int32."""
        if not self.randomize_actions:
            return jnp.ones((self.size, self.size), jnp.int32)
        return jax.random.bernoulli(key, 0.5, (self.size, self.size)).astype(jnp.int32)

    def _right(self, physics: jax.Array, action: jax.Array, params: jax.Array | None) -> jax.Array:
        assert params is not None
        return action == params[physics[0], physics[1]]

    def dynamics(self, physics: jax.Array, action: jax.Array, params: jax.Array | None) -> jax.Array:
        """One row down; one column right (clipped at N - 1) or left (clipped at 0)."""
        row, col = physics[0], physics[1]
        right = self._right(physics, action, params)
        col = jnp.clip(jnp.where(right, col + 1, col - 1), 0, self.size - 1)
        return jnp.stack([row + 1, col]).astype(jnp.int32)

    def observe(self, physics: jax.Array) -> jax.Array:
        """The one-hot grid of ``(row, column)``; all zeros once past the last row."""
        rows = jnp.arange(self.size)[:, None] == physics[0]
        cols = jnp.arange(self.size)[None, :] == physics[1]
        return (rows & cols).astype(jnp.float32)

    def terminal(self, physics: jax.Array) -> jax.Array:
        """Past the last row."""
        return physics[0] >= self.size

    def reward(
        self, physics: jax.Array, action: jax.Array, terminated: jax.Array, params: jax.Array | None
    ) -> jax.Array:
        """Moving right costs ``move_cost / N``; right in the last column pays 1."""
        right = self._right(physics, action, params)
        treasure = right & (physics[1] == self.size - 1)
        return jnp.where(right, -self.move_cost / self.size, 0.0) + jnp.where(treasure, 1.0, 0.0)


JAX_ENVS: dict[str, type[JaxEnv]] = {
    "CartPole-v1": CartPole,
    "Acrobot-v1": Acrobot,
    "MountainCar-v0": MountainCar,
    "bellkit/DeepSea-v0": DeepSea,
}


def make_jax_env(name: str) -> JaxEnv:
    """The JAX version of a Gymnasium env id (DeepSea at its default size, 10)."""
    if name not in JAX_ENVS:
        raise ValueError(f"no JAX version of {name!r}; compiled training supports {sorted(JAX_ENVS)}")
    return JAX_ENVS[name]()
