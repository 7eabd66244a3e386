"""DQN's pure pieces beside its losses: a gradient step, the target update, acting, ``DQNCore``.

Each function takes and returns arrays or pytrees of arrays and is named after the math; the agent
(:mod:`bellkit.deep.agent`) and the compiled trainer (:mod:`bellkit.deep.compiled`) are loops over
them. ``DQNCore`` binds them to one configuration and one network shape.
"""

from __future__ import annotations

import itertools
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
from bellkit.deep.losses import LOSSES, next_action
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
        prior_params: An ensemble's fixed random prior networks, ``(heads, P)`` (empty otherwise).
        heads: The head each env acts with in its current episode (0 without an ensemble).
        boot_key: The key each stored step's bootstrap mask is folded from (with its step count).
    """

    params: Params
    target_params: Params
    opt_state: optax.OptState
    replay: rb.Replay
    key: jax.Array
    env_steps: jax.Array
    vec_steps: jax.Array
    updates: jax.Array
    prior_params: Params
    heads: jax.Array
    boot_key: jax.Array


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
        heads: The head each env would start an episode with at each call, ``(calls, num_envs)``.
    """

    explore: jax.Array
    random_actions: jax.Array
    epsilon: jax.Array
    keys: jax.Array
    heads: jax.Array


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


def action_values(config: DQNConfig, out: Any, support: Any, xp: Any) -> Any:
    """``Q(s, a)`` from the network's outputs.

    As they are, C51's mean ``sum_i p_i z_i``, or the quantiles' mean (``xp`` is ``jax.numpy`` or
    ``numpy``).
    """
    if config.distributional == "c51":
        shifted = out - xp.max(out, axis=-1, keepdims=True)
        e = xp.exp(shifted)
        return (e / xp.sum(e, axis=-1, keepdims=True)) @ support
    if config.distributional == "qr":
        return xp.mean(out, axis=-1)
    return out


def vote(q: jax.Array) -> jax.Array:
    """The action most heads' greedy choices agree on (lowest on ties), from ``(heads, batch, actions)``."""
    votes = jnp.sum(jax.nn.one_hot(jnp.argmax(q, axis=-1), q.shape[-1]), axis=0)
    return jnp.argmax(votes, axis=-1)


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
            optax.clip_by_global_norm(self.config.max_grad_norm),
            optax.adam(self.config.learning_rate, eps=self.config.adam_eps),
        )

    def network(self, key: jax.Array) -> QNetwork:
        """A freshly initialised Q-network."""
        obs_dim = 1
        for d in self.obs_shape:
            obs_dim *= d
        return QNetwork(obs_dim, self.num_actions, self.config, key=key)

    def state_bytes(self, runs: int = 1) -> int:
        """Bytes that ``runs`` training states need, estimated before any array is made.

        Per head: the online weights, the target's, Adam's two moments, a gradient and (an ensemble)
        the prior, in float32; the replay buffer's observations (twice), actions, rewards, flags,
        masks and sum tree; and the widest layer's activations for a batch (forward and backward).
        Python ints, so nothing overflows.
        """
        cfg = self.config
        obs = 1
        for d in self.obs_shape:
            obs *= int(d)
        outputs = self.num_actions * cfg.atoms
        widths = [obs, *cfg.hidden_sizes]
        weights = sum(a * b + b for a, b in itertools.pairwise(widths))
        weights += widths[-1] * outputs + outputs + ((widths[-1] + 1) * cfg.atoms if cfg.dueling else 0)
        copies = 6 if cfg.ensemble > 1 else 5
        network = copies * weights * 4 * cfg.ensemble
        slots = cfg.capacity_per_env * cfg.num_envs
        item = int(np.dtype(self.obs_dtype).itemsize)
        per_slot = 2 * obs * item + 4 + 4 + 2 + (self.num_actions if self.masked else 0)
        per_slot += cfg.ensemble if cfg.ensemble > 1 else 0
        replay = slots * per_slot + (
            rb.tree_leaves(cfg.capacity_per_env, cfg.num_envs) * 8 if cfg.prioritized else 0
        )
        activations = 4 * cfg.batch_size * max(widths) * 4 * cfg.ensemble
        return int(runs) * int(network + replay + activations)

    def require_memory(self, runs: int = 1) -> None:
        """Refuse, in one line naming the size and the limit, states that would not fit in memory.

        Raises:
            ValueError: When :meth:`state_bytes` exceeds what this process can allocate now.
        """
        from bellkit._memory import require_memory

        what = f"DQN (hidden_sizes={self.config.hidden_sizes}, buffer_size={self.config.buffer_size}"
        require_memory(self.state_bytes(runs), what + (f", {runs} seeds)" if runs > 1 else ")"))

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

    @property
    def heads(self) -> int:
        """Heads of the ensemble (1: plain DQN)."""
        return self.config.ensemble

    @property
    def support(self) -> np.ndarray:
        """C51's atoms ``z_i``, evenly spaced from ``v_min`` to ``v_max`` (unused otherwise).

        A numpy constant, so that the device and the host's forward pass use the same numbers.
        """
        cfg = self.config
        return np.linspace(cfg.v_min, cfg.v_max, cfg.n_atoms, dtype=np.float32)

    def init(self, key: jax.Array) -> TrainState:
        """A fresh run: new weights (target = online), empty buffer, zero counters.

        An ensemble has ``heads`` networks (weights ``(heads, P)``), each with its own Adam state
        and a fixed random prior network of the same shape.
        """
        k_net, k_run = jax.random.split(key)
        cfg = self.config
        if self.heads == 1:
            params = self.params_of(self.network(k_net))
            opt_state = self.optimizer.init(params)
            prior = jnp.zeros((0,), jnp.float32)
        else:
            nets = jax.random.split(jax.random.fold_in(k_net, 0), self.heads)
            priors = jax.random.split(jax.random.fold_in(k_net, 2), self.heads)
            params = jnp.stack([self.params_of(self.network(k)) for k in nets])
            prior = jnp.stack([self.params_of(self.network(k)) for k in priors])
            opt_state = jax.vmap(self.optimizer.init)(params)
        return TrainState(
            params=params,
            target_params=jnp.copy(params),  # a separate buffer: the state is donated to jitted calls
            opt_state=opt_state,
            replay=rb.init_replay(
                cfg.capacity_per_env,
                cfg.num_envs,
                self.obs_shape,
                self.obs_dtype,
                self.num_actions if self.masked else 0,
                prioritized=cfg.prioritized,
                heads=self.heads if self.heads > 1 else 0,
            ),
            key=k_run,
            env_steps=jnp.zeros((), jnp.int32),
            vec_steps=jnp.zeros((), jnp.int32),
            updates=jnp.zeros((), jnp.int32),
            prior_params=prior,
            heads=jnp.zeros((cfg.num_envs,), jnp.int32),
            boot_key=jax.random.fold_in(k_net, 1),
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
    def outputs(self, params: Params, prior: Params, obs: jax.Array) -> jax.Array:
        """The network's outputs: ``(batch, actions[, atoms])``, or ``(heads, batch, actions)``.

        An ensemble's heads each add ``prior_scale`` times their prior network's output.
        """
        if self.heads == 1:
            return batched_q(self.model(params), obs)
        out = jax.vmap(lambda p: batched_q(self.model(p), obs))(params)
        if self.config.prior_scale:
            fixed = jax.vmap(lambda p: batched_q(self.model(p), obs))(prior)
            out = out + self.config.prior_scale * jax.lax.stop_gradient(fixed)
        return out

    def values(self, out: jax.Array) -> jax.Array:
        """``Q(s, a)`` from :meth:`outputs` (see :func:`action_values`)."""
        q: jax.Array = action_values(self.config, out, jnp.asarray(self.support), jnp)
        return q

    def sample_losses(
        self, out: jax.Array, out_next: jax.Array, target_next: jax.Array, batch: rb.Batch
    ) -> tuple[jax.Array, jax.Array]:
        """One head's loss per sample and the error its priority is made from.

        ``out``, ``out_next``: the online network's outputs at ``s`` and ``s'``; ``target_next``: the
        target network's at ``s'``. The next action is the target's greedy one, or the online
        network's with Double DQN; the rule is DQN's Bellman error (priority ``|TD error|``), C51's
        cross-entropy against :func:`categorical_projection`, or :func:`quantile_huber_loss` (the
        priority is the loss itself for both).
        """
        cfg = self.config
        a_next = next_action(batch, self.values(out_next if cfg.double_dqn else target_next))
        return LOSSES[cfg.distributional](out, target_next, a_next, batch, self.support, cfg.loss)

    def loss(
        self, params: Params, target_params: Params, batch: rb.Batch, prior: Params | None = None
    ) -> tuple[jax.Array, jax.Array]:
        """The batch's loss and each sample's error (for its new priority).

        The mean of the per-sample losses, weighted by the importance weights under prioritized
        replay; an ensemble sums its heads' losses, each masked by the bootstrap mask.
        """
        prior = jnp.zeros((0,), jnp.float32) if prior is None else prior
        out = self.outputs(params, prior, batch.obs)
        target_next = self.outputs(target_params, prior, batch.next_obs)
        out_next = self.outputs(params, prior, batch.next_obs) if self.config.double_dqn else target_next
        weight = 1.0 if batch.weight is None else batch.weight
        if self.heads == 1:
            losses, errors = self.sample_losses(out, out_next, target_next, batch)
            return jnp.mean(weight * losses), errors
        losses, errors = jax.vmap(lambda o, n, t: self.sample_losses(o, n, t, batch))(
            out, out_next, target_next
        )
        mask = jnp.ones_like(losses) if batch.boot_mask is None else batch.boot_mask.T.astype(jnp.float32)
        return jnp.sum(jnp.mean(weight * mask * losses, axis=1)), jnp.mean(errors, axis=0)

    def priority_beta(self, env_steps: jax.Array, total_steps: jax.Array | int) -> jax.Array:
        """Prioritized replay's importance exponent: ``priority_beta`` rising linearly to 1 at the end."""
        beta0 = self.config.priority_beta
        frac = jnp.minimum(env_steps.astype(jnp.float32) / jnp.asarray(total_steps, jnp.float32), 1.0)
        return jnp.asarray(beta0 + frac * (1.0 - beta0), jnp.float32)

    def sample(self, state: TrainState, key: jax.Array, total_steps: jax.Array | int) -> rb.Batch:
        """A minibatch: uniform, or by priority with importance weights."""
        cfg = self.config
        if cfg.prioritized:
            beta = self.priority_beta(state.env_steps, total_steps)
            return rb.sample_prioritized(state.replay, key, cfg.batch_size, cfg.n_step, cfg.gamma, beta)
        return rb.sample(state.replay, key, cfg.batch_size, cfg.n_step, cfg.gamma)

    def gradient_step(
        self, state: TrainState, total_steps: jax.Array | int = 1
    ) -> tuple[TrainState, jax.Array]:
        """Sample a batch, take one clipped Adam step on the loss (each head its own); returns the loss.

        Under prioritized replay the sampled transitions then get their new priorities.
        ``total_steps`` (the run's length) sets the importance exponent's schedule.
        """
        cfg = self.config
        key, k_sample = jax.random.split(state.key)
        batch = self.sample(state, k_sample, total_steps)
        (loss, errors), grads = jax.value_and_grad(self.loss, has_aux=True)(
            state.params, state.target_params, batch, state.prior_params
        )
        update = self.optimizer.update if self.heads == 1 else jax.vmap(self.optimizer.update)
        updates, opt_state = update(grads, state.opt_state, state.params)
        params = optax.apply_updates(state.params, updates)
        replay = state.replay
        if cfg.prioritized:
            assert batch.leaf is not None
            errors = jax.lax.stop_gradient(errors)
            replay = rb.update_priorities(replay, batch.leaf, errors, cfg.priority_alpha, cfg.priority_eps)
        new = state._replace(
            params=params, opt_state=opt_state, key=key, updates=state.updates + 1, replay=replay
        )
        return new, loss

    def train_phase(
        self, state: TrainState, total_steps: jax.Array | int = 1
    ) -> tuple[TrainState, jax.Array]:
        """``updates_per_phase`` gradient steps in a row; returns the mean loss."""

        def body(s: TrainState, _: None) -> tuple[TrainState, jax.Array]:
            return self.gradient_step(s, total_steps)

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

    def greedy(self, params: Params, obs: jax.Array, prior: Params | None = None) -> jax.Array:
        """``argmax_a Q(s, a)`` for a batch of observations (lowest index on ties).

        An ensemble (``prior``: its prior networks) chooses by ``ensemble_eval``: the mean of the
        heads' values or their vote.
        """
        prior = jnp.zeros((0,), jnp.float32) if prior is None else prior
        q = self.values(self.outputs(params, prior, obs))
        if self.heads > 1:
            if self.config.ensemble_eval == "vote":
                return vote(q).astype(jnp.int32)
            q = jnp.mean(q, axis=0)
        return jnp.argmax(q, axis=-1).astype(jnp.int32)

    def head_greedy(self, params: Params, prior: Params, obs: jax.Array, heads: jax.Array) -> jax.Array:
        """Each row's greedy action under its own head (``heads``, one per row).

        Without an ensemble, plain greedy.
        """
        if self.heads == 1:
            return self.greedy(params, obs)
        q = self.values(self.outputs(params, prior, obs))  # (heads, batch, actions)
        mine = jnp.take_along_axis(q, heads[None, :, None], axis=0)[0]
        return jnp.argmax(mine, axis=-1).astype(jnp.int32)

    def exploration(
        self, key: jax.Array, epsilon: jax.Array, n: int
    ) -> tuple[jax.Array, jax.Array, jax.Array]:
        """Epsilon-greedy's coin flips for ``n`` envs, and the heads of episodes that start.

        Whether each env explores, its random action, and the head it takes if an episode starts
        (0 without an ensemble).

        With action masks the second value is a uniform number in [0, 1) per env instead, which
        :func:`allowed_action` turns into a uniform choice among the actions allowed then.
        """
        k_explore, k_action = jax.random.split(key)
        explore = jax.random.uniform(k_explore, (n,)) < epsilon
        if self.heads > 1:
            heads = jax.random.randint(jax.random.fold_in(k_action, 1), (n,), 0, self.heads).astype(jnp.int32)
        else:
            heads = jnp.zeros((n,), jnp.int32)
        if self.masked:
            return explore, jax.random.uniform(k_action, (n,)), heads
        random_actions = jax.random.randint(k_action, (n,), 0, self.num_actions).astype(jnp.int32)
        return explore, random_actions, heads

    def behaviour_epsilon(self, env_steps: jax.Array, horizon: jax.Array | int) -> jax.Array:
        """Epsilon to act with after ``env_steps``: 1 (uniform) before ``learning_starts``, as in SB3."""
        eps = self.epsilon(env_steps, horizon)
        return jnp.where(env_steps < self.config.learning_starts, 1.0, eps)

    def act(
        self,
        state: TrainState,
        obs: jax.Array,
        horizon: jax.Array | int,
        new_episode: jax.Array | None = None,
    ) -> tuple[TrainState, jax.Array]:
        """Behaviour actions for a batch of observations; advances the key.

        An ensemble acts greedily with each env's head; an env whose episode starts now
        (``new_episode``) first draws a new head, uniformly.
        """
        if self.masked:
            raise NotImplementedError("masked epsilon-greedy runs on the host (DQN), not in JAX envs")
        key, k_act = jax.random.split(state.key)
        eps = self.behaviour_epsilon(state.env_steps, horizon)
        explore, random_actions, drawn = self.exploration(k_act, eps, obs.shape[0])
        heads = state.heads if new_episode is None else jnp.where(new_episode, drawn, state.heads)
        greedy = self.head_greedy(state.params, state.prior_params, obs, heads)
        action = jnp.where(explore, random_actions, greedy).astype(jnp.int32)
        return state._replace(key=key, heads=heads), action

    def exploration_draws(
        self, key: jax.Array, env_steps: jax.Array, horizon: jax.Array | int, length: int
    ) -> Draws:
        """The coin flips of the next ``length`` calls of :meth:`act`, made ahead of time.

        The ``i``-th call acts after ``env_steps + i * num_envs`` environment steps and splits the key
        as :meth:`act` does, so an agent that takes ``explore[i]`` / ``random_actions[i]`` /
        ``heads[i]`` and the greedy action elsewhere acts exactly as :meth:`act` would.

        Returns:
            The flips, the epsilons and the keys before each call and after the last.
        """
        n = self.config.num_envs

        def split(k: jax.Array, _: None) -> tuple[jax.Array, tuple[jax.Array, jax.Array]]:
            k_next, k_act = jax.random.split(k)
            return k_next, (k, k_act)

        last, (keys, act_keys) = jax.lax.scan(split, key, None, length=length)
        eps = self.behaviour_epsilon(env_steps + jnp.arange(length) * n, horizon)
        explore, random_actions, heads = jax.vmap(lambda k, e: self.exploration(k, e, n))(act_keys, eps)
        return Draws(explore, random_actions, eps, jnp.concatenate([keys, last[None]]), heads)

    def maybe_update_target(self, state: TrainState, due: jax.Array) -> TrainState:
        """``update_target`` when ``due``.

        Only the target weights pass through the branch, so the replay buffer is never copied.
        """
        target: Params = jax.lax.cond(
            due, lambda s: self.update_target(s).target_params, lambda s: s.target_params, state
        )
        return state._replace(target_params=target)

    def maybe_train(
        self, state: TrainState, due: jax.Array, total_steps: jax.Array | int = 1
    ) -> tuple[TrainState, jax.Array]:
        """``train_phase`` when ``due`` (loss NaN otherwise), passing only what training changes.

        Under prioritized replay that includes the priorities.
        """
        prioritized = self.config.prioritized

        def train(s: TrainState) -> tuple[Any, jax.Array]:
            new, loss = self.train_phase(s, total_steps)
            tree = (new.replay.priority, new.replay.max_priority) if prioritized else None
            return (new.params, new.opt_state, new.key, new.updates, tree), loss

        def skip(s: TrainState) -> tuple[Any, jax.Array]:
            tree = (s.replay.priority, s.replay.max_priority) if prioritized else None
            return (s.params, s.opt_state, s.key, s.updates, tree), jnp.float32(jnp.nan)

        (params, opt_state, key, updates, tree), loss = jax.lax.cond(due, train, skip, state)
        replay = state.replay
        if tree is not None:
            replay = replay._replace(priority=tree[0], max_priority=tree[1])
        new = state._replace(params=params, opt_state=opt_state, key=key, updates=updates, replay=replay)
        return new, loss

    # -- storing ---------------------------------------------------------------------------------
    def store(self, state: TrainState, step: rb.Step) -> TrainState:
        """Write one vector step to the buffer and count it."""
        rows: rb.Step = jax.tree.map(lambda x: jnp.asarray(x)[None], step)
        return self.store_many(state, rows, jnp.int32(1))

    def bootstrap_masks(self, boot_key: jax.Array, vec_steps: jax.Array, rows: int) -> jax.Array | None:
        """The bootstrap masks of the next ``rows`` vector steps, ``(rows, num_envs, heads)``, or None.

        Each head trains on each transition with probability ``bootstrap_p``; the mask of vector
        step ``t`` is drawn from ``fold_in(boot_key, t)``, so it is the same however steps are stored.
        """
        if self.heads == 1:
            return None
        shape = (self.config.num_envs, self.heads)
        keys = jax.vmap(lambda t: jax.random.fold_in(boot_key, t))(vec_steps + jnp.arange(rows))
        masks: jax.Array = jax.vmap(lambda k: jax.random.bernoulli(k, self.config.bootstrap_p, shape))(keys)
        return masks

    def store_many(self, state: TrainState, rows: rb.Step, count: jax.Array) -> TrainState:
        """Write the first ``count`` of several vector steps to the buffer and count them."""
        masks = self.bootstrap_masks(state.boot_key, state.vec_steps, rows.action.shape[0])
        return state._replace(
            replay=rb.add_many(state.replay, rows, count, self.config.n_step, masks),
            env_steps=state.env_steps + count * self.config.num_envs,
            vec_steps=state.vec_steps + count,
        )

    def catch_up(
        self,
        state: TrainState,
        steps: rb.Step,
        count: jax.Array,
        target_updates: jax.Array,
        train: jax.Array,
        total_steps: jax.Array | int = 1,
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
        return self.maybe_train(state._replace(target_params=target), train, total_steps)
