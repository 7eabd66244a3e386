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
        priority: Prioritized replay's sum tree (:func:`tree_set`, :func:`tree_sample`; one array per
            level, the leaves last) over the slots
            ``t * num_envs + e``, each leaf ``priority ** alpha`` (0 for a slot whose n-step window is
            not complete yet), or None for uniform sampling.
        max_priority: The largest leaf ever set (new transitions enter with it), or None.
        boot_mask: Which heads of a bootstrapped ensemble each transition trains,
            ``(capacity, num_envs, heads)``, or None.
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
    priority: tuple[jax.Array, ...] | None = None
    max_priority: jax.Array | None = None
    boot_mask: jax.Array | None = None


class Batch(NamedTuple):
    """Sampled transitions with their n-step targets' ingredients.

    Attributes:
        obs: ``s_t``, shape ``(batch, *obs_shape)``.
        action: ``a_t``.
        reward: Discounted reward sum ``sum_k gamma^k r_{t+k+1}`` up to ``n`` steps or the episode's end.
        next_obs: Observation to bootstrap from (``s_{t+m}``, ``m <= n``).
        discount: ``gamma^m`` times 0 if the episode terminated within the window, else 1.
        next_mask: The actions allowed in ``next_obs``, or None without action masks.
        weight: Importance weights of prioritized replay (None: uniform sampling, all 1).
        leaf: The sampled transitions' leaves in the sum tree (for the priority update), or None.
        boot_mask: Which heads each transition trains, ``(batch, heads)``, or None.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    discount: jax.Array
    next_mask: jax.Array | None = None
    weight: jax.Array | None = None
    leaf: jax.Array | None = None
    boot_mask: jax.Array | None = None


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


#: Children per node of prioritized replay's sum tree. A wide tree is shallow: sampling and updating
#: walk 4 levels for a 10^4-slot buffer instead of a binary tree's 14, and each level is one gather
#: of ``FANOUT`` sums, which costs about what one binary level does on a CPU.
FANOUT = 16


def tree_leaves(capacity: int, num_envs: int) -> int:
    """Leaves of the sum tree for a buffer: the first power of :data:`FANOUT` above ``capacity * num_envs``.

    At least one leaf is padding (always 0), which :func:`add_many` writes for rows it drops.
    """
    leaves = FANOUT
    while leaves <= capacity * num_envs:
        leaves *= FANOUT
    return leaves


def empty_tree(leaves: int) -> tuple[jax.Array, ...]:
    """A sum tree of zeros: one array per level, the root's ``(1,)`` first, the leaves' last."""
    levels, size = [], 1
    while size < leaves:
        levels.append(jnp.zeros(size, jnp.float32))
        size *= FANOUT
    levels.append(jnp.zeros(leaves, jnp.float32))
    return tuple(levels)


def tree_total(tree: tuple[jax.Array, ...]) -> jax.Array:
    """The sum of all leaves (the root)."""
    return tree[0][0]


def init_replay(
    capacity: int,
    num_envs: int,
    obs_shape: tuple[int, ...],
    obs_dtype: jnp.dtype,
    mask_actions: int = 0,
    *,
    prioritized: bool = False,
    heads: int = 0,
) -> Replay:
    """An empty buffer with ``capacity`` slots for each of ``num_envs`` envs.

    Args:
        capacity: Slots per env.
        num_envs: Vector envs.
        obs_shape: Shape of one observation.
        obs_dtype: Dtype observations are stored with.
        mask_actions: The number of actions when the env has action masks (0: no masks stored).
        prioritized: Keep a sum tree of priorities (prioritized replay).
        heads: Heads of a bootstrapped ensemble whose masks are stored (0: none).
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
        priority=empty_tree(tree_leaves(capacity, num_envs)) if prioritized else None,
        max_priority=jnp.ones((), jnp.float32) if prioritized else None,
        boot_mask=jnp.zeros((*lead, heads), jnp.bool_) if heads else None,
    )


# -- prioritized replay's sum tree: level k holds FANOUT**k nodes; node i's children are
# i * FANOUT ... i * FANOUT + FANOUT - 1 of level k + 1 ------------------------------------------------
def tree_set(tree: tuple[jax.Array, ...], leaves: jax.Array, values: jax.Array) -> tuple[jax.Array, ...]:
    """Set some leaves and recompute the sums above them.

    A leaf given twice must be given the same value (each sum is recomputed from its children, so
    the sums are right whatever order the writes land in).
    """
    levels = list(tree)
    levels[-1] = levels[-1].at[leaves].set(values.astype(jnp.float32))
    node = leaves
    for k in range(len(levels) - 2, -1, -1):
        node = node // FANOUT
        children = levels[k + 1].reshape(-1, FANOUT)[node]
        levels[k] = levels[k].at[node].set(jnp.sum(children, axis=-1))
    return tuple(levels)


def tree_sample(tree: tuple[jax.Array, ...], key: jax.Array, batch_size: int) -> jax.Array:
    """Leaves drawn in proportion to their values, stratified: one draw per ``1 / batch_size`` of the total.

    Each draw walks down from the root, at each level into the first child whose running sum
    passes its number (never into a child whose sum is 0, so rounding cannot pick an empty leaf).
    """
    u = (jnp.arange(batch_size) + jax.random.uniform(key, (batch_size,))) * (tree_total(tree) / batch_size)
    node = jnp.zeros(batch_size, jnp.int32)
    for level in tree[1:]:
        children = level.reshape(-1, FANOUT)[node]  # (batch, FANOUT)
        running = jnp.cumsum(children, axis=-1)
        last_positive = FANOUT - 1 - jnp.argmax((children > 0)[:, ::-1], axis=-1)
        j = jnp.minimum(jnp.sum(running <= u[:, None], axis=-1), last_positive)
        before = jnp.take_along_axis(running - children, j[:, None], axis=-1)[:, 0]
        u = u - before
        node = node * FANOUT + j.astype(jnp.int32)
    return node


def importance_weights(
    tree: tuple[jax.Array, ...], leaves: jax.Array, valid: jax.Array, beta: jax.Array
) -> jax.Array:
    """Schaul et al.'s ``w_i = (N P(i)) ** -beta``, divided by the batch's largest.

    Args:
        tree: The sum tree.
        leaves: The sampled leaves.
        valid: ``N``, the number of transitions that can be sampled.
        beta: The exponent.
    """
    prob = tree[-1][leaves] / tree_total(tree)
    w = (valid.astype(jnp.float32) * prob) ** -beta
    weights: jax.Array = w / jnp.max(w)
    return weights


def update_priorities(
    replay: Replay, leaves: jax.Array, errors: jax.Array, alpha: float, eps: float
) -> Replay:
    """Give the sampled transitions the priority ``(error + eps) ** alpha``; the maximum follows."""
    assert replay.priority is not None and replay.max_priority is not None
    values = (jnp.abs(errors) + eps) ** alpha
    return replay._replace(
        priority=tree_set(replay.priority, leaves, values),
        max_priority=jnp.maximum(replay.max_priority, jnp.max(values)),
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


def add_many(
    replay: Replay, rows: Step, count: jax.Array, n_step: int = 1, boot_mask: jax.Array | None = None
) -> Replay:
    """Write the first ``count`` of several steps (leading axes ``(rows, num_envs)``) in order.

    The same as ``count`` calls of :func:`add`: row ``j`` goes to slot ``pos + j`` modulo the
    capacity; the other rows are dropped. At most ``capacity`` rows, so that no two share a slot.

    With priorities, a slot enters the tree at the largest priority so far once its ``n_step``
    window is complete (the step ``n_step - 1`` later is written), and at 0 until then. With
    bootstrap masks, ``boot_mask`` (``(rows, num_envs, heads)``) are the rows' masks.
    """
    capacity = replay.action.shape[0]
    j = jnp.arange(rows.action.shape[0])
    slots = jnp.where(j < count, (replay.pos + j) % capacity, capacity)  # out of range: dropped

    def write(store: jax.Array, new: Any) -> jax.Array:
        return store.at[slots].set(jnp.asarray(new).astype(store.dtype), mode="drop")

    priority = replay.priority
    if priority is not None:
        priority = _enter_priorities(replay, j, count, n_step)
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
        priority=priority,
        max_priority=replay.max_priority,
        boot_mask=None if replay.boot_mask is None else write(replay.boot_mask, boot_mask),
    )


def _enter_priorities(replay: Replay, j: jax.Array, count: jax.Array, n_step: int) -> tuple[jax.Array, ...]:
    """The tree after rows ``j < count`` are written, in one :func:`tree_set`.

    Each written slot gets the largest priority if the row ``n_step - 1`` later is written in this
    call too, else 0; the slot ``n_step - 1`` before each written one (if ever written, and not
    written again later in this call) gets the largest priority, its window now complete. No leaf
    gets two different values. Rows not written
    set the padding leaf (the last, never a slot's) to 0, which changes nothing.
    """
    assert replay.priority is not None and replay.max_priority is not None
    capacity, num_envs = replay.action.shape
    pad = replay.priority[-1].shape[0] - 1
    written = j < count
    slot = (replay.pos + j) % capacity
    back = (slot - (n_step - 1)) % capacity
    own = jnp.where(j + n_step - 1 < count, replay.max_priority, 0.0)
    back_exists = written & (jnp.minimum(replay.size + j, capacity) >= n_step - 1)
    # ... unless a later row of this call overwrites it (the buffer wrapped within the call): that
    # row's own value is the slot's
    back_exists &= ~(j - (n_step - 1) + capacity < count)
    env = jnp.arange(num_envs)[None, :]
    own_leaves = jnp.where(written[:, None], slot[:, None] * num_envs + env, pad)
    back_leaves = jnp.where(back_exists[:, None], back[:, None] * num_envs + env, pad)
    own_values = jnp.where(written, own, 0.0)
    back_values = jnp.where(back_exists, replay.max_priority, 0.0)
    leaves = jnp.concatenate([own_leaves.ravel(), back_leaves.ravel()])
    values = jnp.concatenate([jnp.repeat(own_values, num_envs), jnp.repeat(back_values, num_envs)])
    return tree_set(replay.priority, leaves, values)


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


def sample_prioritized(
    replay: Replay, key: jax.Array, batch_size: int, n_step: int, gamma: float, beta: jax.Array
) -> Batch:
    """Sample in proportion to the priorities (the tree's leaves) with importance weights ``beta``.

    Slots whose n-step window is not complete have priority 0 and are never drawn.
    """
    assert replay.priority is not None
    num_envs = replay.action.shape[1]
    leaves = tree_sample(replay.priority, key, batch_size)
    valid = jnp.maximum(replay.size - (n_step - 1), 1) * num_envs
    batch = nstep_batch(replay, leaves // num_envs, leaves % num_envs, n_step, gamma)
    weight = importance_weights(replay.priority, leaves, valid, beta)
    return batch._replace(weight=weight, leaf=leaves)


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
        boot_mask=None if replay.boot_mask is None else replay.boot_mask[start, env],
    )
