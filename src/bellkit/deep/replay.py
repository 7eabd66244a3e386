"""A replay buffer as a pytree of fixed-size arrays, with n-step returns computed when sampling.

The buffer is laid out time-major: slot ``[t, e]`` holds the transition env ``e`` made at its
``t``-th step (modulo the capacity), so the transitions of one env's trajectory are contiguous and
an n-step return is a gather of ``n`` consecutive slots. The functions are pure and jit-able; the
Gymnasium agent and the compiled trainer share them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class Replay(NamedTuple):
    """Ring-buffer storage (leading axes ``(capacity, num_envs)``) and its write position.

    Attributes:
        obs: Observations ``s_t``.
        action: Actions ``a_t`` (int32).
        reward: Rewards ``r_{t+1}`` (float32).
        next_obs: The observation after the step (the final observation when the episode ended there,
            never the reset observation that follows it).
        terminated: The step ended the episode in a terminal state (no bootstrap).
        done: The step ended the episode, by termination or truncation (n-step sums stop there).
        pos: Next slot to write.
        size: Filled slots per env (at most the capacity).
        next_mask: The actions allowed in ``next_obs`` (``(capacity, num_envs, num_actions)``), or
            None for an env without action masks.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    done: jax.Array
    pos: jax.Array
    size: jax.Array
    next_mask: jax.Array | None = None


class Batch(NamedTuple):
    """Sampled transitions with their n-step targets' ingredients.

    Attributes:
        obs: ``s_t``, shape ``(batch, *obs_shape)``.
        action: ``a_t``.
        reward: Discounted reward sum ``sum_k gamma^k r_{t+k+1}`` up to ``n`` steps or the episode's end.
        next_obs: Observation to bootstrap from (``s_{t+m}``, ``m <= n``).
        discount: ``gamma^m`` times 0 if the episode terminated within the window, else 1.
        next_mask: The actions allowed in ``next_obs``, or None without action masks.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    discount: jax.Array
    next_mask: jax.Array | None = None


class Step(NamedTuple):
    """One call of ``env.step`` on the vector env, as the buffer stores it (leading axis ``num_envs``).

    The fields are numpy arrays on the host (the agent stages steps in them) and jax arrays on the
    device.

    Attributes:
        obs: The observations acted on.
        action: The actions taken.
        reward: The rewards received.
        next_obs: The observations reached (the final ones where an episode ended).
        terminated: Whether each env reached a terminal state.
        done: Whether each env's episode ended (terminated or truncated).
        next_mask: The actions allowed in ``next_obs``, or None without action masks.
    """

    obs: Any
    action: Any
    reward: Any
    next_obs: Any
    terminated: Any
    done: Any
    next_mask: Any = None


def init_replay(
    capacity: int, num_envs: int, obs_shape: tuple[int, ...], obs_dtype: jnp.dtype, mask_actions: int = 0
) -> Replay:
    """An empty buffer with ``capacity`` slots for each of ``num_envs`` envs.

    ``mask_actions``: the number of actions when the env has action masks (0: no masks stored).
    """
    lead = (capacity, num_envs)
    return Replay(
        obs=jnp.zeros((*lead, *obs_shape), obs_dtype),
        action=jnp.zeros(lead, jnp.int32),
        reward=jnp.zeros(lead, jnp.float32),
        next_obs=jnp.zeros((*lead, *obs_shape), obs_dtype),
        terminated=jnp.zeros(lead, jnp.bool_),
        done=jnp.zeros(lead, jnp.bool_),
        pos=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
        next_mask=jnp.zeros((*lead, mask_actions), jnp.bool_) if mask_actions else None,
    )


def add(
    replay: Replay,
    obs: jax.Array,
    action: jax.Array,
    reward: jax.Array,
    next_obs: jax.Array,
    terminated: jax.Array,
    done: jax.Array,
    next_mask: jax.Array | None = None,
) -> Replay:
    """Write one step of every env (arrays with leading axis ``num_envs``) at the write position."""
    step = Step(obs, action, reward, next_obs, terminated, done, next_mask)
    rows: Step = jax.tree.map(lambda x: jnp.asarray(x)[None], step)
    return add_many(replay, rows, jnp.int32(1))


def add_many(replay: Replay, rows: Step, count: jax.Array) -> Replay:
    """Write the first ``count`` of several steps (leading axes ``(rows, num_envs)``) in order.

    The same as ``count`` calls of :func:`add`: row ``j`` goes to slot ``pos + j`` modulo the
    capacity; the other rows are dropped. At most ``capacity`` rows, so that no two share a slot.
    """
    capacity = replay.action.shape[0]
    j = jnp.arange(rows.action.shape[0])
    slots = jnp.where(j < count, (replay.pos + j) % capacity, capacity)  # out of range: dropped

    def write(store: jax.Array, new: Any) -> jax.Array:
        return store.at[slots].set(jnp.asarray(new).astype(store.dtype), mode="drop")

    return Replay(
        obs=write(replay.obs, rows.obs),
        action=write(replay.action, rows.action),
        reward=write(replay.reward, rows.reward),
        next_obs=write(replay.next_obs, rows.next_obs),
        terminated=write(replay.terminated, rows.terminated),
        done=write(replay.done, rows.done),
        pos=(replay.pos + count) % capacity,
        size=jnp.minimum(replay.size + count, capacity),
        next_mask=None if replay.next_mask is None else write(replay.next_mask, rows.next_mask),
    )


def sample(replay: Replay, key: jax.Array, batch_size: int, n_step: int, gamma: float) -> Batch:
    """Sample ``batch_size`` transitions uniformly and build their n-step returns.

    Start slots are drawn among the filled ones except the newest ``n_step - 1`` of each env, whose
    windows are not complete yet. The buffer must hold at least ``n_step`` steps.
    """
    capacity = replay.action.shape[0]
    num_envs = replay.action.shape[1]
    k_t, k_e = jax.random.split(key)
    valid = replay.size - (n_step - 1)
    oldest = jnp.where(replay.size == capacity, replay.pos, 0)
    logical = jax.random.randint(k_t, (batch_size,), 0, jnp.maximum(valid, 1))
    env = jax.random.randint(k_e, (batch_size,), 0, num_envs)
    return nstep_batch(replay, (oldest + logical) % capacity, env, n_step, gamma)


def nstep_batch(replay: Replay, start: jax.Array, env: jax.Array, n_step: int, gamma: float) -> Batch:
    """The n-step transitions that start at slots ``start`` of envs ``env``.

    ``R = sum_{k<m} gamma^k r_{t+k}`` where ``m`` is ``n_step`` or the number of steps to the end of
    the episode (termination or truncation), whichever comes first; the target bootstraps from the
    observation reached after those ``m`` steps with discount ``gamma^m``, or 0 if the episode
    terminated there.
    """
    capacity = replay.action.shape[0]
    batch_size = start.shape[0]
    offsets = jnp.arange(n_step)
    slots = (start[:, None] + offsets[None, :]) % capacity  # (batch, n)
    rewards = replay.reward[slots, env[:, None]]
    dones = replay.done[slots, env[:, None]]
    # alive[k]: no episode end among steps 0..k-1 of the window
    alive = jnp.concatenate(
        [jnp.ones((batch_size, 1), jnp.bool_), jnp.cumprod(~dones[:, :-1], axis=1).astype(jnp.bool_)], axis=1
    )
    powers = jnp.asarray(gamma, jnp.float32) ** offsets.astype(jnp.float32)
    reward = jnp.sum(jnp.where(alive, rewards * powers, 0.0), axis=1)
    # last step used: the first episode end in the window, or n - 1
    last = jnp.where(jnp.any(dones, axis=1), jnp.argmax(dones, axis=1), n_step - 1)
    last_slot = jnp.take_along_axis(slots, last[:, None], axis=1)[:, 0]
    terminated = replay.terminated[last_slot, env]
    discount = jnp.where(terminated, 0.0, jnp.asarray(gamma, jnp.float32) ** (last + 1).astype(jnp.float32))
    return Batch(
        obs=replay.obs[start, env],
        action=replay.action[start, env],
        reward=reward,
        next_obs=replay.next_obs[last_slot, env],
        discount=discount.astype(jnp.float32),
        next_mask=None if replay.next_mask is None else replay.next_mask[last_slot, env],
    )
