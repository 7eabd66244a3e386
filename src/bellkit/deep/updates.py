"""DQN's pure pieces: the Bellman target and loss, a gradient step, the target update, acting.

Each function takes and returns arrays or pytrees of arrays and is named after the math; the agent
(:mod:`bellkit.deep.agent`) and the compiled trainer (:mod:`bellkit.deep.compiled`) are loops over
them. ``DQNCore`` binds them to one configuration and one network shape.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax.flatten_util import ravel_pytree

from bellkit.choice import masked_greedy as masked_greedy  # the host's greedy choice, re-exported
from bellkit.deep import replay as rb
from bellkit.deep.config import DQNConfig
from bellkit.deep.networks import MLPWeights, QNetwork, batched_q

Params = jax.Array  # a QNetwork's weights raveled into one float32 vector (``ravel_pytree`` order)


class TrainState(NamedTuple):
    """Everything a DQN run carries from one step to the next; all leaves are arrays.

    Attributes:
        params: Online network weights.
        target_params: Target network weights.
        opt_state: Adam's moments and count.
        replay: The replay buffer.
        key: PRNG key for exploration and sampling.
        env_steps: Environment steps so far, summed over the vector envs.
        vec_steps: Calls of ``env.step`` so far.
        updates: Gradient steps so far.
    """

    params: Params
    target_params: Params
    opt_state: optax.OptState
    replay: rb.Replay
    key: jax.Array
    env_steps: jax.Array
    vec_steps: jax.Array
    updates: jax.Array


class Decisions(NamedTuple):
    """What the run does after a vector step (booleans, or boolean arrays inside ``jit``).

    Attributes:
        train: Take a training phase now (``updates_per_phase`` gradient steps).
        update_target: Refresh the target network now.
    """

    train: Any
    update_target: Any


class Draws(NamedTuple):
    """Epsilon-greedy's random numbers for several consecutive calls of :meth:`DQNCore.act`.

    Attributes:
        explore: Whether each env acts at random, ``(calls, num_envs)``.
        random_actions: The uniform random action of each env, ``(calls, num_envs)`` (with action
            masks, the uniform numbers that pick one, see :meth:`DQNCore.exploration`).
        epsilon: The exploration rate of each call, ``(calls,)``.
        keys: The PRNG key before each call and after the last, ``(calls + 1,)``.
    """

    explore: jax.Array
    random_actions: jax.Array
    epsilon: jax.Array
    keys: jax.Array


def allowed_action(mask: np.ndarray, uniform: np.ndarray) -> np.ndarray:
    """A uniform choice among each row's allowed actions: the k-th, ``k = floor(uniform * allowed)``.

    Args:
        mask: Allowed actions, ``(n, num_actions)`` booleans (at least one per row).
        uniform: One number in [0, 1) per row.
    """
    counts = mask.sum(axis=1)
    k = np.minimum((uniform * counts).astype(np.int64), counts - 1)
    chosen: np.ndarray = np.argmax(np.cumsum(mask, axis=1) > k[:, None], axis=1).astype(np.int32)
    return chosen


def td_target(batch: rb.Batch, q_next_target: jax.Array, q_next_online: jax.Array | None = None) -> jax.Array:
    """The (n-step) Bellman target ``y = R + discount * Q_target(s', a')``.

    ``a' = argmax Q_target(s', .)`` (DQN), or ``argmax Q_online(s', .)`` when ``q_next_online`` is given
    (Double DQN). ``batch.discount`` already holds ``gamma^m`` and the zero for terminal states. With
    action masks (``batch.next_mask``) the argmax runs over the actions allowed in ``s'`` only.
    """
    chooser = q_next_target if q_next_online is None else q_next_online
    if batch.next_mask is not None:
        chooser = jnp.where(batch.next_mask, chooser, -jnp.inf)
    a_next = jnp.argmax(chooser, axis=-1)
    q_next = jnp.take_along_axis(q_next_target, a_next[:, None], axis=-1)[:, 0]
    return batch.reward + batch.discount * q_next


def bellman_error(kind: str, td: jax.Array) -> jax.Array:
    """Per-sample loss of the TD error ``td = Q(s, a) - y``: optax's Huber (delta 1) or half squared."""
    loss: jax.Array = optax.huber_loss(td, delta=1.0) if kind == "huber" else optax.l2_loss(td)
    return loss


@dataclass(frozen=True)
class DQNCore:
    """DQN's functions for one configuration and one environment shape (no state of its own).

    Attributes:
        config: The hyperparameters.
        obs_shape: Shape of one observation.
        obs_dtype: Dtype observations are stored with.
        num_actions: Number of discrete actions.
        masked: The env has action masks: the buffer keeps each next state's mask and the target's
            max runs over allowed actions.
    """

    config: DQNConfig
    obs_shape: tuple[int, ...]
    obs_dtype: Any
    num_actions: int
    masked: bool = False

    # -- construction ---------------------------------------------------------------------------
    @property
    def optimizer(self) -> optax.GradientTransformation:
        """Gradient clipping to ``max_grad_norm`` then Adam."""
        return optax.chain(
            optax.clip_by_global_norm(self.config.max_grad_norm), optax.adam(self.config.learning_rate)
        )

    def network(self, key: jax.Array) -> QNetwork:
        """A freshly initialised Q-network."""
        obs_dim = 1
        for d in self.obs_shape:
            obs_dim *= d
        return QNetwork(obs_dim, self.num_actions, self.config, key=key)

    @cached_property
    def _structure(self) -> tuple[Any, Any]:
        arrays, static = eqx.partition(self.network(jax.random.key(0)), eqx.is_array)
        return ravel_pytree(arrays)[1], static

    def params_of(self, network: QNetwork) -> Params:
        """A network's weights as one flat vector.

        The training state carries weights (and Adam's moments) this way: a jitted call costs about a
        microsecond per array passed, and Adam and gradient clipping are elementwise or global, so
        the update is the same as on the layered weights.
        """
        flat: Params = ravel_pytree(eqx.filter(network, eqx.is_array))[0]
        return flat

    def model(self, params: Params) -> QNetwork:
        """The network with the given weights."""
        unravel, static = self._structure
        net: QNetwork = eqx.combine(unravel(params), static)
        return net

    def host_weights(self, params: np.ndarray) -> MLPWeights:
        """The weights of a flat parameter vector as numpy arrays, for :func:`mlp_q` on the host."""
        leaves, treedef = self._host_layout
        parts, start = [], 0
        for shape in leaves:
            size = int(np.prod(shape))
            parts.append(params[start : start + size].reshape(shape))
            start += size
        net: QNetwork = eqx.combine(jax.tree.unflatten(treedef, parts), self._structure[1])
        return net.weights

    @cached_property
    def _host_layout(self) -> tuple[list[tuple[int, ...]], Any]:
        arrays = eqx.filter(self.network(jax.random.key(0)), eqx.is_array)
        leaves, treedef = jax.tree.flatten(arrays)
        return [tuple(leaf.shape) for leaf in leaves], treedef

    def init(self, key: jax.Array) -> TrainState:
        """A fresh run: new weights (target = online), empty buffer, zero counters."""
        k_net, k_run = jax.random.split(key)
        params = self.params_of(self.network(k_net))
        cfg = self.config
        return TrainState(
            params=params,
            target_params=jnp.copy(params),  # a separate buffer: the state is donated to jitted calls
            opt_state=self.optimizer.init(params),
            replay=rb.init_replay(
                cfg.capacity_per_env,
                cfg.num_envs,
                self.obs_shape,
                self.obs_dtype,
                self.num_actions if self.masked else 0,
            ),
            key=k_run,
            env_steps=jnp.zeros((), jnp.int32),
            vec_steps=jnp.zeros((), jnp.int32),
            updates=jnp.zeros((), jnp.int32),
        )

    # -- the schedule ---------------------------------------------------------------------------
    def decisions(self, vec_steps: Any, env_steps: Any) -> Decisions:
        """When to train and when to refresh the target, after ``vec_steps`` calls of ``env.step``.

        The one training rule of every DQN driver (the Gymnasium agent and the compiled trainer call
        it with the same counters). Train every ``train_freq`` vector steps once more than
        ``learning_starts`` environment steps are stored and the buffer holds a full n-step window;
        refresh the target every ``target_update_interval`` environment steps (rounded to whole
        vector steps). Works on Python ints and on traced arrays alike.
        """
        cfg = self.config
        target_every = max(cfg.target_update_interval // cfg.num_envs, 1)
        train = (
            (vec_steps % cfg.train_freq == 0) & (env_steps > cfg.learning_starts) & (vec_steps >= cfg.n_step)
        )
        return Decisions(train=train, update_target=vec_steps % target_every == 0)

    # -- learning -------------------------------------------------------------------------------
    def loss(self, params: Params, target_params: Params, batch: rb.Batch) -> tuple[jax.Array, jax.Array]:
        """Mean Bellman loss over the batch, and the mean ``Q(s, a)`` (for logging)."""
        online = self.model(params)
        q = batched_q(online, batch.obs)
        q_sa = jnp.take_along_axis(q, batch.action[:, None], axis=-1)[:, 0]
        q_next_target = batched_q(self.model(target_params), batch.next_obs)
        q_next_online = batched_q(online, batch.next_obs) if self.config.double_dqn else None
        y = jax.lax.stop_gradient(td_target(batch, q_next_target, q_next_online))
        return jnp.mean(bellman_error(self.config.loss, q_sa - y)), jnp.mean(q_sa)

    def gradient_step(self, state: TrainState) -> tuple[TrainState, jax.Array]:
        """Sample a batch, take one clipped Adam step on the Bellman loss; returns the loss."""
        cfg = self.config
        key, k_sample = jax.random.split(state.key)
        batch = rb.sample(state.replay, k_sample, cfg.batch_size, cfg.n_step, cfg.gamma)
        (loss, _), grads = jax.value_and_grad(self.loss, has_aux=True)(
            state.params, state.target_params, batch
        )
        updates, opt_state = self.optimizer.update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        return state._replace(params=params, opt_state=opt_state, key=key, updates=state.updates + 1), loss

    def train_phase(self, state: TrainState) -> tuple[TrainState, jax.Array]:
        """``updates_per_phase`` gradient steps in a row; returns the mean loss."""

        def body(s: TrainState, _: None) -> tuple[TrainState, jax.Array]:
            return self.gradient_step(s)

        state, losses = jax.lax.scan(body, state, None, length=self.config.updates_per_phase)
        return state, jnp.mean(losses)

    def update_target(self, state: TrainState) -> TrainState:
        """``target <- tau online + (1 - tau) target`` (a copy when tau = 1)."""
        if self.config.tau == 1.0:
            return state._replace(target_params=state.params)
        target = optax.incremental_update(state.params, state.target_params, self.config.tau)
        return state._replace(target_params=target)

    # -- acting ---------------------------------------------------------------------------------
    def exploration_horizon(self, total_steps: int) -> int:
        """Environment steps over which epsilon falls: ``exploration_fraction`` of the run (at least 1)."""
        return max(int(self.config.exploration_fraction * total_steps), 1)

    def epsilon(self, env_steps: jax.Array, horizon: jax.Array | int) -> jax.Array:
        """Exploration rate after ``env_steps``: linear from the initial to the final value over ``horizon``.

        ``horizon`` is an argument (not a compile-time constant) so that runs of different lengths
        share the compiled code.
        """
        cfg = self.config
        frac = jnp.minimum(env_steps.astype(jnp.float32) / jnp.asarray(horizon, jnp.float32), 1.0)
        eps = cfg.exploration_initial_eps + frac * (cfg.exploration_final_eps - cfg.exploration_initial_eps)
        return jnp.asarray(eps, jnp.float32)

    def greedy(self, params: Params, obs: jax.Array) -> jax.Array:
        """``argmax_a Q(s, a)`` for a batch of observations (lowest index on ties)."""
        return jnp.argmax(batched_q(self.model(params), obs), axis=-1).astype(jnp.int32)

    def exploration(self, key: jax.Array, epsilon: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
        """Epsilon-greedy's coin flips for ``n`` envs: whether each explores, and its random action.

        With action masks the second value is a uniform number in [0, 1) per env instead, which
        :func:`allowed_action` turns into a uniform choice among the actions allowed then.
        """
        k_explore, k_action = jax.random.split(key)
        explore = jax.random.uniform(k_explore, (n,)) < epsilon
        if self.masked:
            return explore, jax.random.uniform(k_action, (n,))
        random_actions = jax.random.randint(k_action, (n,), 0, self.num_actions).astype(jnp.int32)
        return explore, random_actions

    def epsilon_greedy(self, params: Params, obs: jax.Array, epsilon: jax.Array, key: jax.Array) -> jax.Array:
        """Uniform random action with probability epsilon, else greedy, for each observation."""
        if self.masked:
            raise NotImplementedError("masked epsilon-greedy runs on the host (DQN), not in JAX envs")
        explore, random_actions = self.exploration(key, epsilon, obs.shape[0])
        return jnp.where(explore, random_actions, self.greedy(params, obs)).astype(jnp.int32)

    def behaviour_epsilon(self, env_steps: jax.Array, horizon: jax.Array | int) -> jax.Array:
        """Epsilon to act with after ``env_steps``: 1 (uniform) before ``learning_starts``, as in SB3."""
        eps = self.epsilon(env_steps, horizon)
        return jnp.where(env_steps < self.config.learning_starts, 1.0, eps)

    def act(
        self, state: TrainState, obs: jax.Array, horizon: jax.Array | int
    ) -> tuple[TrainState, jax.Array]:
        """Behaviour actions for a batch of observations; advances the key."""
        key, k_act = jax.random.split(state.key)
        eps = self.behaviour_epsilon(state.env_steps, horizon)
        return state._replace(key=key), self.epsilon_greedy(state.params, obs, eps, k_act)

    def exploration_draws(
        self, key: jax.Array, env_steps: jax.Array, horizon: jax.Array | int, length: int
    ) -> Draws:
        """The coin flips of the next ``length`` calls of :meth:`act`, made ahead of time.

        The ``i``-th call acts after ``env_steps + i * num_envs`` environment steps and splits the key
        as :meth:`act` does, so an agent that takes ``explore[i]`` / ``random_actions[i]`` and the greedy
        action elsewhere acts exactly as :meth:`act` would.

        Returns:
            The flips, the epsilons and the keys before each call and after the last.
        """
        n = self.config.num_envs

        def split(k: jax.Array, _: None) -> tuple[jax.Array, tuple[jax.Array, jax.Array]]:
            k_next, k_act = jax.random.split(k)
            return k_next, (k, k_act)

        last, (keys, act_keys) = jax.lax.scan(split, key, None, length=length)
        eps = self.behaviour_epsilon(env_steps + jnp.arange(length) * n, horizon)
        explore, random_actions = jax.vmap(lambda k, e: self.exploration(k, e, n))(act_keys, eps)
        return Draws(explore, random_actions, eps, jnp.concatenate([keys, last[None]]))

    def maybe_update_target(self, state: TrainState, due: jax.Array) -> TrainState:
        """``update_target`` when ``due``.

        Only the target weights pass through the branch, so the replay buffer is never copied.
        """
        target: Params = jax.lax.cond(
            due, lambda s: self.update_target(s).target_params, lambda s: s.target_params, state
        )
        return state._replace(target_params=target)

    def maybe_train(self, state: TrainState, due: jax.Array) -> tuple[TrainState, jax.Array]:
        """``train_phase`` when ``due`` (loss NaN otherwise), passing only what training changes."""

        def train(s: TrainState) -> tuple[Any, jax.Array]:
            new, loss = self.train_phase(s)
            return (new.params, new.opt_state, new.key, new.updates), loss

        def skip(s: TrainState) -> tuple[Any, jax.Array]:
            return (s.params, s.opt_state, s.key, s.updates), jnp.float32(jnp.nan)

        (params, opt_state, key, updates), loss = jax.lax.cond(due, train, skip, state)
        return state._replace(params=params, opt_state=opt_state, key=key, updates=updates), loss

    # -- storing ---------------------------------------------------------------------------------
    def store(self, state: TrainState, step: rb.Step) -> TrainState:
        """Write one vector step to the buffer and count it."""
        rows: rb.Step = jax.tree.map(lambda x: jnp.asarray(x)[None], step)
        return self.store_many(state, rows, jnp.int32(1))

    def store_many(self, state: TrainState, rows: rb.Step, count: jax.Array) -> TrainState:
        """Write the first ``count`` of several vector steps to the buffer and count them."""
        return state._replace(
            replay=rb.add_many(state.replay, rows, count),
            env_steps=state.env_steps + count * self.config.num_envs,
            vec_steps=state.vec_steps + count,
        )

    def catch_up(
        self, state: TrainState, steps: rb.Step, count: jax.Array, target_updates: jax.Array, train: jax.Array
    ) -> tuple[TrainState, jax.Array]:
        """Store the first ``count`` of several vector steps, refresh the target and train when due.

        ``target_updates`` is how many of those steps refreshed the target and ``train`` whether the
        last one trains (:meth:`decisions` says). The weights do not change between training phases,
        so refreshing the target ``k`` times in a row, then training, is what stepping one at a time
        would have done.
        """
        state = self.store_many(state, steps, count)
        target = jax.lax.fori_loop(
            0, target_updates, lambda _, t: self.update_target(state._replace(target_params=t)).target_params,
            state.target_params,
        )  # fmt: skip
        return self.maybe_train(state._replace(target_params=target), train)
