"""``DQN``: the agent on Gymnasium environments (one env or a vector env stepped in Python).

The loop between training phases runs on the host: the steps wait in a small numpy staging area,
actions come from epsilon-greedy coin flips drawn ahead of time on the device
(:meth:`~bellkit.deep.updates.DQNCore.exploration_draws`, the same key splits as acting there) and a
numpy forward pass of the current weights. At each training phase one jitted call stores the
staged steps in the replay buffer, refreshes the target, runs the phase's gradient steps in
``lax.scan`` and draws the next flips, so the device is called once per ``train_freq`` steps, not
once per step, and the numbers are those of acting and storing one step at a time.

This module is the loop. Files and checkpoints are :mod:`bellkit.deep.persistence`'s, the host's
counters (steps, returns, losses) :mod:`bellkit.deep.bookkeeping`'s, and the environments bellkit
steps (and records for a checkpoint) :mod:`bellkit.deep.host_envs`'.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from bellkit._types import Seed
from bellkit.choice import masked_greedy
from bellkit.deep import replay as rb
from bellkit.deep.bookkeeping import RunCounts
from bellkit.deep.config import DQNConfig
from bellkit.deep.hooks import Callback, StepInfo, make_hooks
from bellkit.deep.host_envs import HostEnvs, Replayable
from bellkit.deep.networks import MLPWeights, mlp_q
from bellkit.deep.persistence import (
    BIT_GENERATORS,
    CHECKPOINT_FORMAT,
    MODEL_FORMAT,
    file_digest,
    load_model,
    resume_run,
    save_checkpoint,
    save_model,
)
from bellkit.deep.updates import DQNCore, Draws, Params, TrainState, action_values, allowed_action
from bellkit.gym_make import check_env_id, make_env
from bellkit.seeding import int_seed
from bellkit.specs import check_number

# The file formats are bellkit.deep.persistence's, importable from here too.
__all__ = ["BIT_GENERATORS", "CHECKPOINT_FORMAT", "DQN", "MODEL_FORMAT", "file_digest"]

EnvLike = str | gym.Env[Any, Any] | VectorEnv[Any, Any, Any]


def _make_envs(env: EnvLike, num_envs: int) -> tuple[HostEnvs | VectorEnv[Any, Any, Any], str | None]:
    """The envs to train on and the env id when known.

    Envs bellkit makes (from an id) or is given alone are stepped by :class:`HostEnvs`; a Gymnasium
    vector env is used as it is and must reset in the same step (``AutoresetMode.SAME_STEP``).
    """
    if isinstance(env, str):
        env_id = env
        check_env_id(env_id)  # unknown ids fail here, named
        return HostEnvs([Replayable(make_env(env_id)) for _ in range(num_envs)]), env_id
    if isinstance(env, VectorEnv):
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"the vector env's autoreset mode is {mode}; DQN needs AutoresetMode.SAME_STEP "
                "(pass vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP} to gymnasium.make_vec)"
            )
        if env.num_envs != num_envs:
            raise ValueError(f"the vector env has {env.num_envs} envs but DQNConfig.num_envs is {num_envs}")
        return env, (env.spec.id if env.spec is not None else None)
    if isinstance(env, gym.Env):
        if num_envs != 1:
            raise ValueError(f"a single env was given but DQNConfig.num_envs is {num_envs}; pass an env id")
        return HostEnvs([Replayable(env)]), (env.spec.id if env.spec is not None else None)
    raise TypeError(f"env must be a Gymnasium env id, Env or VectorEnv, got {type(env).__name__}")


def _masks(infos: Any) -> np.ndarray:
    """The ``action_mask`` of each env's info, stacked; an env that gives none is an error."""
    try:
        return np.stack([np.asarray(info["action_mask"], np.bool_) for info in infos])
    except KeyError:
        raise ValueError("the env gave an action mask before but not in this info") from None


def _has_masks(envs: HostEnvs | VectorEnv[Any, Any, Any], seed: int) -> bool:
    """Whether the envs give action masks (``info["action_mask"]`` or ``env.action_masks()``).

    A Gymnasium vector env is used without masks. Looking resets the first env (seeded); the run
    resets it again with the same seed before its first step.
    """
    if not isinstance(envs, HostEnvs):
        return False
    _, info = envs.envs[0].reset(seed=seed)
    return "action_mask" in info


def _spaces(vec: HostEnvs | VectorEnv[Any, Any, Any]) -> tuple[tuple[int, ...], int]:
    obs_space, act_space = vec.single_observation_space, vec.single_action_space
    if not isinstance(act_space, gym.spaces.Discrete) or int(act_space.start) != 0:
        raise ValueError(f"DQN needs a Discrete action space starting at 0, got {act_space}")
    if not isinstance(obs_space, gym.spaces.Box):
        raise ValueError(f"DQN needs a Box observation space, got {obs_space}")
    return tuple(int(d) for d in obs_space.shape), int(act_space.n)


# Jitted once per DQNCore (a frozen, hashable dataclass): agents with equal configurations and
# spaces share the compiled code. The training state is donated, so the buffer is updated in place.
@functools.partial(jax.jit, static_argnames=("core",), donate_argnames=("state",))
def _device_phase(
    core: DQNCore,
    state: TrainState,
    keys: jax.Array,
    used: jax.Array,
    steps: rb.Step,
    count: jax.Array,
    target_updates: jax.Array,
    train: jax.Array,
    next_act_steps: jax.Array,
    horizon: jax.Array,
    total_steps: jax.Array,
    heads: jax.Array,
) -> tuple[TrainState, jax.Array, Draws]:
    """The device's part of the steps since the last call, in one dispatch.

    The run's key is ``keys[used]`` (the draws taken since the last call advanced it) and its
    heads ``heads`` (an ensemble's, as the host chose them). Store the steps, refresh the target
    and train when due, then draw the coin flips of the next ``train_freq`` actions (the first
    acts after ``next_act_steps`` environment steps).
    """
    state = state._replace(key=keys[used], heads=heads)
    state, loss = core.catch_up(state, steps, count, target_updates, train, total_steps)
    draws = core.exploration_draws(state.key, next_act_steps, horizon, core.config.train_freq)
    return state, loss, draws


@functools.partial(jax.jit, static_argnames=("core",))
def _init(core: DQNCore, seed: jax.Array) -> TrainState:
    """A fresh run for ``seed``, built in one compiled call (eagerly it is dozens of small ones)."""
    return core.init(jax.random.key(seed))


@functools.partial(jax.jit, static_argnames=("core",))
def _greedy(core: DQNCore, params: Params, obs: jax.Array, prior: Params) -> jax.Array:
    return core.greedy(params, obs, prior)


@functools.partial(jax.jit, static_argnames=("core",))
def _values(core: DQNCore, params: Params, obs: jax.Array, prior: Params) -> jax.Array:
    """``Q(s, .)``: the network's values (an ensemble's mean over its heads)."""
    q = core.values(core.outputs(params, prior, obs))
    return jnp.mean(q, axis=0) if core.heads > 1 else q


class _HostDraws(NamedTuple):
    """Host copies of :class:`~bellkit.deep.updates.Draws`' coin flips, epsilons and heads."""

    explore: np.ndarray
    random_actions: np.ndarray
    epsilon: np.ndarray
    heads: np.ndarray


class DQN:
    """Deep Q-learning (Mnih et al. 2015) on a Gymnasium env: ``DQN(env, config, seed).learn(steps)``.

    Args:
        env: A Gymnasium env id (``config.num_envs`` copies are made), an ``Env`` (num_envs = 1), or a
            ``VectorEnv`` with ``AutoresetMode.SAME_STEP``. Observations must be a ``Box``, actions a
            ``Discrete`` space.
        config: Hyperparameters; the defaults solve CartPole-v1.
        seed: Seeds the network, exploration, replay sampling and the env resets: an int below
            ``2**32`` as it is, any other :data:`~bellkit._types.Seed` through
            :func:`bellkit.seeding.int_seed` (``self.seed`` is the int used).
    """

    def __init__(self, env: EnvLike, config: DQNConfig | None = None, seed: Seed = 0) -> None:
        self.config = config if config is not None else DQNConfig()
        self.seed = int_seed(seed)
        self.env, self.env_id = _make_envs(env, self.config.num_envs)
        self.obs_shape, self.num_actions = _spaces(self.env)
        masked = _has_masks(self.env, self.seed)
        self.core = DQNCore(self.config, self.obs_shape, jnp.float32, self.num_actions, masked)
        self.core.require_memory()  # before any weight or buffer is made
        self.total_steps: int | None = None
        self.counts = RunCounts(self.config.num_envs)
        self._obs: np.ndarray | None = None
        self._action: np.ndarray | None = None
        self._mask: np.ndarray | None = None  # the actions allowed in _obs (envs with action masks)
        self._predict_rng = np.random.default_rng(self.seed)
        self._horizon = np.int32(1)
        self._total = np.int32(1)
        self._new_episode = np.ones(self.config.num_envs, np.bool_)  # whose next act starts an episode
        self._ensemble = self.config.ensemble > 1
        self._support = None if self.config.distributional == "none" else self.core.support
        self.state = _init(self.core, np.uint32(self.seed))

    # -- the training state, and what waits on the host to join it -------------------------------
    @property
    def state(self) -> TrainState:
        """The whole training state, exactly as after acting and storing one step at a time."""
        if self._staged_count or self._pending_targets or self._used:
            self._catch_up(train=False, next_act=self._vec_steps + 1)
        return self._state

    @state.setter
    def state(self, value: TrainState) -> None:
        self._state = value
        n = self.config.num_envs
        # train_freq + 1 steps at most wait between calls of _catch_up, and never more than the
        # buffer holds (a smaller buffer is caught up with when the staging area is full)
        rows = min(self.config.train_freq + 1, self.config.capacity_per_env)
        self._staged = rb.Step(
            obs=np.zeros((rows, n, *self.obs_shape), np.float32),
            action=np.zeros((rows, n), np.int32),
            reward=np.zeros((rows, n), np.float32),
            next_obs=np.zeros((rows, n, *self.obs_shape), np.float32),
            terminated=np.zeros((rows, n), np.bool_),
            done=np.zeros((rows, n), np.bool_),
            next_mask=np.zeros((rows, n, self.num_actions), np.bool_) if self.core.masked else None,
        )
        self._staged_count = 0
        self._pending_targets = 0
        self._draws: _HostDraws | None = None
        self._keys = value.key[None]  # the keys around the current draws (on the device)
        self._block_start = 0  # vector-step count of the act the first draw is for
        self._used = 0  # draws taken so far: the run's key is _keys[_used]
        self._heads = np.asarray(value.heads).copy()  # each env's head (an ensemble's)
        self._host_net: list[tuple[MLPWeights, MLPWeights | None]] | None = None

    def _catch_up(self, train: bool, next_act: int) -> jax.Array:
        """Hand the staged steps to the device (and train if ``train``); draw flips from act ``next_act``."""
        state, loss, draws = _device_phase(
            self.core, self._state, self._keys, np.int32(self._used), self._staged,
            np.int32(self._staged_count), np.int32(self._pending_targets), np.bool_(train),
            np.int32(next_act * self.config.num_envs), self._horizon, self._total, self._heads,
        )  # fmt: skip
        self._state, self._keys = state, draws.keys
        self._draws = _HostDraws(
            *jax.device_get((draws.explore, draws.random_actions, draws.epsilon, draws.heads))
        )
        self._block_start, self._used = next_act, 0
        self._staged_count = self._pending_targets = 0
        if train:
            self._host_net = None
        return jnp.asarray(loss)

    def _choose(self, obs: np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, float]:
        """Epsilon-greedy actions for the act after ``_vec_steps`` steps, and its epsilon.

        With action masks (``mask``, the allowed actions of each env) both the random and the greedy
        actions are among the allowed ones.
        """
        i = self._vec_steps - self._block_start
        if self._draws is None or i >= len(self._draws.epsilon):
            self._catch_up(train=False, next_act=self._vec_steps)
            i = 0
        assert self._draws is not None
        explore, random_actions = self._draws.explore[i], self._draws.random_actions[i]
        epsilon = float(self._draws.epsilon[i])
        self._used = i + 1
        if self._ensemble and self._new_episode.any():
            self._heads = np.where(self._new_episode, self._draws.heads[i], self._heads).astype(np.int32)
        if mask is not None:
            random_actions = allowed_action(mask, random_actions)
        if explore.all():
            return np.array(random_actions, np.int32), epsilon
        greedy = masked_greedy(self._host_values(obs.reshape(len(obs), -1)), mask)
        return np.where(explore, random_actions, greedy).astype(np.int32), epsilon

    def _host_values(self, obs: np.ndarray) -> np.ndarray:
        """``Q(s, .)`` of each env's observation on the host (numpy), under its head for an ensemble.

        The same forward pass as training's (:func:`mlp_q`, :func:`~bellkit.deep.updates.action_values`).
        """
        core = self.core
        if self._host_net is None:
            params = np.asarray(self._state.params)
            if core.heads == 1:
                self._host_net = [(core.host_weights(params), None)]
            else:
                prior = np.asarray(self._state.prior_params)
                with_prior = core.config.prior_scale > 0
                self._host_net = [
                    (core.host_weights(params[k]), core.host_weights(prior[k]) if with_prior else None)
                    for k in range(core.heads)
                ]
        support = self._support
        if not self._ensemble:
            out = mlp_q(self._host_net[0][0], obs, np)
            q: np.ndarray = out if support is None else action_values(core.config, out, support, np)
            return q
        rows = []
        for e, head in enumerate(self._heads.tolist()):
            net, prior_net = self._host_net[head]
            out = mlp_q(net, obs[e], np)
            if prior_net is not None:
                out = out + np.float32(core.config.prior_scale) * mlp_q(prior_net, obs[e], np)
            rows.append(action_values(core.config, out, support, np))
        return np.stack(rows)

    # -- the loop -----------------------------------------------------------------------------------
    @property
    def env_steps(self) -> int:
        """Environment steps so far (summed over the vector envs)."""
        return self.counts.env_steps

    _env_steps = env_steps

    @property
    def _vec_steps(self) -> int:
        return self.counts.vec_steps

    @property
    def episode_returns(self) -> list[float]:
        """The undiscounted return of each finished episode, in the order they ended."""
        return self.counts.episode_returns

    @property
    def episode_ends(self) -> list[int]:
        """The environment step at which each finished episode ended."""
        return self.counts.episode_ends

    @property
    def losses(self) -> list[tuple[int, float]]:
        """``(env_steps, mean loss)`` of each training phase."""
        return self.counts.losses

    def learn(
        self,
        total_steps: int,
        callback: Callback | None = None,
        *,
        progress: bool = False,
        log_dir: str | Path | None = None,
        log_interval: int = 1_000,
        tensorboard: bool = True,
        eval_env: str | gym.Env[Any, Any] | None = None,
        eval_every: int = 0,
        eval_episodes: int = 10,
        checkpoint: str | Path | None = None,
        checkpoint_every: int = 0,
    ) -> DQN:
        """Run until ``total_steps`` environment steps in all (a resumed run continues to the same total).

        The loop is DQN's (Mnih et al. 2015, Algorithm 1): act epsilon-greedily, store the
        transition, and every ``train_freq`` steps take gradient steps on minibatches from the
        replay buffer; every ``target_update_interval`` steps refresh the target network
        (:meth:`~bellkit.deep.updates.DQNCore.decisions` says when). Everything else is a hook
        (:mod:`bellkit.deep.hooks`) run after each step.

        Args:
            total_steps: Length of the run in environment steps (summed over vector envs); the epsilon
                schedule is laid out over it.
            callback: Called after every ``env.step`` with the agent and a :class:`StepInfo`; returning
                ``False`` stops the run.
            progress: Show a progress bar (steps/s, recent return, loss, epsilon).
            log_dir: Write ``progress.csv`` (and TensorBoard scalars) there every ``log_interval`` steps.
            log_interval: Environment steps between log rows.
            tensorboard: Also write TensorBoard event files in ``log_dir``.
            eval_env: Env (or id) for periodic greedy evaluation; defaults to a fresh copy of the env id.
            eval_every: Environment steps between evaluations (0: none).
            eval_episodes: Episodes per evaluation.
            checkpoint: File to keep the latest checkpoint in (written atomically).
            checkpoint_every: Environment steps between checkpoints (0: only at the end of ``learn``).

        Returns:
            The agent itself.
        """
        self._check_total_steps(total_steps)
        hooks = make_hooks(
            self, total_steps, callback=callback, progress=progress, log_dir=log_dir,
            log_interval=log_interval, tensorboard=tensorboard, eval_env=eval_env, eval_every=eval_every,
            eval_episodes=eval_episodes, checkpoint=checkpoint, checkpoint_every=checkpoint_every,
        )  # fmt: skip
        self.total_steps = total_steps
        self._horizon = np.int32(self.core.exploration_horizon(total_steps))
        self._total = np.int32(total_steps)
        try:
            if self._obs is None:
                self._start()
            while self._env_steps < total_steps:
                info = self._step()
                if not hooks.after_step(self, info):
                    break
            if checkpoint is not None:
                self.save_checkpoint(checkpoint)
        finally:
            hooks.close()
        return self

    def _check_total_steps(self, total_steps: int) -> None:
        cfg = self.config
        check_number(
            "total_steps",
            total_steps,
            low=cfg.num_envs,
            integer=True,
            allowed=f"an integer >= num_envs ({cfg.num_envs})",
        )
        if self.total_steps is not None and self._env_steps > 0 and total_steps != self.total_steps:
            raise ValueError(
                f"this run was started with total_steps = {self.total_steps} (the epsilon schedule depends "
                f"on it); continue it with the same value, not {total_steps}"
            )

    def _start(self) -> None:
        """Reset the envs (seeded) and pick the first actions."""
        obs, info = self.env.reset(seed=self.seed)
        self._obs = np.asarray(obs, np.float32)
        self._new_episode = np.ones(self.config.num_envs, np.bool_)
        self._mask = _masks(info) if self.core.masked else None
        self._action, _ = self._choose(self._obs, self._mask)

    def _step(self) -> StepInfo:
        """One ``env.step`` of every env, staged; a training phase when due; the next actions."""
        obs, action = self._obs, self._action
        assert obs is not None and action is not None
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        next_obs = np.asarray(next_obs, np.float32)
        done = terminated | truncated
        ended_envs = np.flatnonzero(done).tolist()
        stored = next_obs
        if ended_envs:  # store the true last observation, not the next episode's first
            stored = next_obs.copy()
            for i in ended_envs:
                stored[i] = info["final_obs"][i]
        mask = next_mask = None
        if self.core.masked:
            mask = next_mask = _masks(info["infos"])
            if ended_envs:  # the final state's mask, not the next episode's first
                next_mask = mask.copy()
                for i in ended_envs:
                    next_mask[i] = _masks([info["infos"][i]["final_info"]])[0]
        row = self._staged_count
        values = (obs, action, reward, stored, terminated, done, next_mask)
        for buffer, value in zip(self._staged, values, strict=True):
            if buffer is not None:
                buffer[row] = value
        self._staged_count += 1
        ended = self.counts.step(reward, ended_envs)
        due = self.core.decisions(self._vec_steps, self._env_steps)
        self._pending_targets += bool(due.update_target)
        step_loss = math.nan
        if due.train:
            step_loss = float(self._catch_up(train=True, next_act=self._vec_steps))
            self.counts.losses.append((self._env_steps, step_loss))
        elif self._staged_count == len(self._staged.action):
            self._catch_up(train=False, next_act=self._vec_steps)
        self._obs, self._mask = next_obs, mask
        if self._ensemble:
            self._new_episode = np.asarray(done, np.bool_)
        self._action, epsilon = self._choose(next_obs, mask)
        return StepInfo(self._env_steps, ended, step_loss, epsilon)

    # -- using the policy ---------------------------------------------------------------------------
    @property
    def params(self) -> Params:
        """The online network's weights."""
        return self._state.params  # the weights change only in training phases, never staged

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``Q(s, .)`` for one observation or a batch."""
        arr = np.asarray(obs, np.float32)
        single = arr.shape == self.obs_shape
        batch = arr[None] if single else arr
        q = np.asarray(_values(self.core, self.params, jnp.asarray(batch), self._state.prior_params))
        return q[0] if single else q

    def predict(
        self, obs: np.ndarray, deterministic: bool = True, action_mask: np.ndarray | None = None
    ) -> int | np.ndarray:
        """The greedy action (or epsilon-greedy with the final epsilon) for one observation or a batch.

        ``action_mask``: the allowed actions (one row per observation), for envs with action masks.
        """
        arr = np.asarray(obs, np.float32)
        single = arr.shape == self.obs_shape
        if not single and arr.shape[1:] != self.obs_shape:
            raise ValueError(f"observation shape {arr.shape} does not match the env's {self.obs_shape}")
        batch = arr[None] if single else arr
        mask = None if action_mask is None else np.asarray(action_mask, np.bool_).reshape(len(batch), -1)
        if mask is None:
            actions = np.asarray(_greedy(self.core, self.params, batch, self._state.prior_params))
        else:
            actions = masked_greedy(self.q_values(batch), mask)
        if not deterministic:
            explore = self._predict_rng.random(len(batch)) < self.config.exploration_final_eps
            if mask is None:
                random_actions = self._predict_rng.integers(self.num_actions, size=len(batch))
            else:
                random_actions = allowed_action(mask, self._predict_rng.random(len(batch)))
            actions = np.where(explore, random_actions, actions)
        return int(actions[0]) if single else actions

    def evaluate(
        self, env: str | gym.Env[Any, Any] | None = None, episodes: int = 10, seed: Seed = 0
    ) -> np.ndarray:
        """Returns of ``episodes`` greedy episodes (resets seeded ``seed, seed + 1, ...``)."""
        target = env if env is not None else self.env_id
        if target is None:
            raise ValueError("evaluate needs env (the training env has no id to copy)")
        made = isinstance(target, str)
        eval_env = Replayable(make_env(target) if isinstance(target, str) else target)
        returns = np.zeros(episodes)
        base = int_seed(seed)
        try:
            for ep in range(episodes):
                obs, info = eval_env.reset(seed=base + ep)
                done = False
                while not done:
                    mask = info.get("action_mask") if self.core.masked else None
                    action = self.predict(obs, action_mask=mask)
                    obs, reward, terminated, truncated, info = eval_env.step(action)
                    returns[ep] += float(reward)
                    done = bool(terminated or truncated)
        finally:
            if made:
                eval_env.close()
        return returns

    # -- files (bellkit.deep.persistence) ---------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the online weights and the configuration (safetensors + JSON header; no pickle)."""
        return save_model(self, path)

    @classmethod
    def load(cls, path: str | Path, env: EnvLike | None = None, *, verify: bool = True) -> DQN:
        """An agent with the saved weights, ready to ``predict`` (or to learn again, with a new buffer).

        Args:
            path: A file written by :meth:`save`.
            env: The env to attach; defaults to the saved env id.
            verify: Check the file's SHA-256 (of its metadata and tensors); a file without one is
                refused unless this is False.

        Raises:
            ValueError: For a file that is not bellkit's, corrupt, edited or unverifiable.
        """
        return load_model(cls, path, env, verify)

    def save_checkpoint(self, path: str | Path) -> Path:
        """Write the whole run so that :meth:`resume` continues it exactly (atomic replace)."""
        return save_checkpoint(self, path)

    @classmethod
    def resume(
        cls,
        path: str | Path,
        env: EnvLike | None = None,
        config: DQNConfig | None = None,
        *,
        verify: bool = True,
    ) -> DQN:
        """The run saved by :meth:`save_checkpoint`, ready to ``learn(total_steps)`` on.

        With an env id (or an env DQN wrapped itself) the environments are put back in the state they
        had, by replaying their actions since their last reset from the recorded RNG state; the run then
        continues exactly as if it had not stopped.

        Args:
            path: The checkpoint.
            env: The env (default: the id saved in the checkpoint).
            config: If given, it must equal the checkpoint's configuration (a resumed run keeps its
                configuration; this guards against believing otherwise).
            verify: Check the file's SHA-256 (of its metadata and tensors); a file without one is
                refused unless this is False.

        Raises:
            ValueError: For a malformed, corrupt, edited or unverifiable file, another env id than the
                run's, or a ``config`` that differs (naming the fields).
        """
        return resume_run(cls, path, env, config, verify)
