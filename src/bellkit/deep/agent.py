"""``DQN``: the agent on Gymnasium environments (one env or a vector env stepped in Python).

The loop between training phases runs on the host: the steps wait in a small numpy staging area,
actions come from epsilon-greedy coin flips drawn ahead of time on the device
(:meth:`~bellkit.deep.updates.DQNCore.exploration_draws`, the same key splits as acting there) and a
numpy forward pass of the current weights. At each training phase one jitted call stores the
staged steps in the replay buffer, refreshes the target, runs the phase's gradient steps in
``lax.scan`` and draws the next flips, so the device is called once per ``train_freq`` steps, not
once per step, and the numbers are those of acting and storing one step at a time.

Saving writes safetensors (weights) with the configuration as JSON in the file's header; nothing
is pickled. A checkpoint holds the whole run (buffer, optimizer, counters, PRNG key and the
environments' RNG states and actions since their last reset), and a resumed run continues bit for
bit where the checkpoint stopped.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any, NamedTuple

import equinox as eqx
import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from safetensors import safe_open
from safetensors.numpy import save_file

from bellkit._files import atomic_output
from bellkit._types import Seed
from bellkit.choice import masked_greedy
from bellkit.deep import replay as rb
from bellkit.deep.config import DQNConfig
from bellkit.deep.hooks import Callback, StepInfo, make_hooks
from bellkit.deep.host_envs import HostEnvs
from bellkit.deep.networks import MLPWeights, mlp_q
from bellkit.deep.updates import DQNCore, Draws, Params, TrainState, allowed_action
from bellkit.gym_make import check_env_id, make_env
from bellkit.seeding import int_seed
from bellkit.specs import check_number

MODEL_FORMAT = "bellkit-dqn-model"
CHECKPOINT_FORMAT = "bellkit-dqn-checkpoint"
FORMAT_VERSION = 2  # 2: the SHA-256 covers the metadata too

EnvLike = str | gym.Env[Any, Any] | VectorEnv[Any, Any, Any]


#: The numpy bit generators a checkpoint may name (the name is looked up, so it is checked first).
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")


def _bit_generator(state: Any) -> np.random.BitGenerator:
    """A fresh numpy bit generator of the kind ``state`` names, with that state; only allow-listed kinds."""
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in BIT_GENERATORS:
        raise ValueError(f"checkpoint names bit generator {name!r}; allowed: {', '.join(BIT_GENERATORS)}")
    bitgen: np.random.BitGenerator = getattr(np.random, name)()
    bitgen.state = state
    return bitgen


def file_digest(fmt: str, meta_text: str, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over a file's tensors, its format name and its metadata text (format version 2).

    Each tensor contributes its name, dtype, shape and bytes, in name order (all that version 1
    covered); then the format and the metadata, each with its length.
    """
    h = hashlib.sha256()
    for name in sorted(arrays):
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{arr.dtype.str}|{arr.shape}|".encode())
        h.update(arr.tobytes())
    for label, part in (("format", fmt), ("meta", meta_text)):
        data = part.encode()
        h.update(f"|{label}|{len(data)}|".encode())
        h.update(data)
    return h.hexdigest()


# -- the metadata's schema: each field, the test it must pass and what that is in words ----------------
def _is_int(x: Any, low: int = 0) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= low


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_record(x: Any) -> bool:
    return (
        isinstance(x, dict)
        and {"seed", "rng", "actions"} <= set(x)
        and (x["seed"] is None or _is_int(x["seed"]))
        and (x["rng"] is None or isinstance(x["rng"], dict))
        and isinstance(x.get("options"), dict | type(None))
        and isinstance(x["actions"], list)
        and all(_is_int(a) for a in x["actions"])
    )


_MODEL_FIELDS: dict[str, tuple[Any, str]] = {
    "config": (lambda x: isinstance(x, dict), "an object of DQNConfig fields"),
    "seed": (_is_int, "a non-negative integer"),
    "env_id": (lambda x: x is None or isinstance(x, str), "a string or null"),
    "obs_shape": (
        lambda x: isinstance(x, list) and all(_is_int(d, 1) for d in x),
        "a list of positive integers",
    ),
    "num_actions": (lambda x: _is_int(x, 1), "a positive integer"),
}
_CHECKPOINT_FIELDS: dict[str, tuple[Any, str]] = {
    **_MODEL_FIELDS,
    "total_steps": (lambda x: x is None or _is_int(x, 1), "a positive integer or null"),
    "env_steps": (_is_int, "a non-negative integer"),
    "vec_steps": (_is_int, "a non-negative integer"),
    "running": (lambda x: isinstance(x, list) and all(map(_is_number, x)), "a list of numbers"),
    "episode_returns": (lambda x: isinstance(x, list) and all(map(_is_number, x)), "a list of numbers"),
    "episode_ends": (lambda x: isinstance(x, list) and all(map(_is_int, x)), "a list of integers"),
    "losses": (
        lambda x: (
            isinstance(x, list)
            and all(isinstance(v, list) and len(v) == 2 and _is_int(v[0]) and _is_number(v[1]) for v in x)
        ),
        "a list of [step, loss] pairs",
    ),
    "env_records": (
        lambda x: x is None or (isinstance(x, list) and all(map(_is_record, x))),
        "null or a list of env records {seed, rng, options, actions}",
    ),
    "predict_rng": (lambda x: isinstance(x, dict), "a numpy bit generator state"),
}


def _check_meta(meta: dict[str, Any], fields: dict[str, tuple[Any, str]], path: Path) -> None:
    """Every field the file must carry is there and of its form; else one error naming the field."""
    for name, (valid, form) in fields.items():
        if name not in meta:
            raise ValueError(f"{path}: the metadata has no {name!r}; the file is incomplete or not bellkit's")
        if not valid(meta[name]):
            raise ValueError(f"{path}: metadata {name!r} = {meta[name]!r:.80} is not {form}")
    config = meta["config"]
    try:
        DQNConfig.from_dict(config)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: its configuration is not valid ({exc})") from None
    if fields is _CHECKPOINT_FIELDS:
        n = int(config.get("num_envs", 1))
        if len(meta["running"]) != n:
            raise ValueError(f"{path}: metadata 'running' has {len(meta['running'])} values for {n} envs")
        if meta["env_records"] is not None and len(meta["env_records"]) != n:
            raise ValueError(
                f"{path}: metadata 'env_records' has {len(meta['env_records'])} records for {n} envs"
            )
        if len(meta["episode_ends"]) != len(meta["episode_returns"]):
            raise ValueError(f"{path}: metadata 'episode_ends' and 'episode_returns' differ in length")
        if meta["env_steps"] != meta["vec_steps"] * n:
            raise ValueError(
                f"{path}: metadata env_steps = {meta['env_steps']} is not vec_steps x num_envs "
                f"({meta['vec_steps']} x {n})"
            )


class _Replayable(gym.Wrapper[Any, Any, Any, Any]):
    """Records what rebuilds this env's state without pickling it: how it was last reset, then the actions."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.record: dict[str, Any] = {"seed": None, "rng": None, "actions": []}
        masks = getattr(env.unwrapped, "action_masks", None)
        self._action_masks = masks if callable(masks) else None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        rng = None if seed is not None else self.env.unwrapped.np_random.bit_generator.state
        obs, info = self.env.reset(seed=seed, options=options)
        self.record = {"seed": seed, "rng": rng, "options": options, "actions": []}
        return obs, self._with_mask(info)

    def step(self, action: Any) -> Any:
        self.record["actions"].append(int(action))
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._with_mask(info)

    def _with_mask(self, info: dict[str, Any]) -> dict[str, Any]:
        """The info with ``action_mask`` from ``env.action_masks()`` where the env has that method."""
        if self._action_masks is None or "action_mask" in info:
            return info
        return {**info, "action_mask": np.asarray(self._action_masks(), np.bool_)}

    def restore(self, record: dict[str, Any]) -> Any:
        """Put the env back in the state the record describes; returns the current observation."""
        if record["seed"] is not None:
            obs, _ = self.env.reset(seed=record["seed"], options=record.get("options"))
        else:
            state = record["rng"]
            bitgen = _bit_generator(state)
            bitgen.state = state
            self.env.unwrapped.np_random = np.random.Generator(bitgen)
            obs, _ = self.env.reset(options=record.get("options"))
        for a in record["actions"]:
            obs, *_ = self.env.step(a)
        self.record = json.loads(json.dumps(record))
        return obs


def _make_envs(env: EnvLike, num_envs: int) -> tuple[HostEnvs | VectorEnv[Any, Any, Any], str | None]:
    """The envs to train on and the env id when known.

    Envs bellkit makes (from an id) or is given alone are stepped by :class:`HostEnvs`; a Gymnasium
    vector env is used as it is and must reset in the same step (``AutoresetMode.SAME_STEP``).
    """
    if isinstance(env, str):
        env_id = env
        check_env_id(env_id)  # unknown ids fail here, named
        return HostEnvs([_Replayable(make_env(env_id)) for _ in range(num_envs)]), env_id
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
        return HostEnvs([_Replayable(env)]), (env.spec.id if env.spec is not None else None)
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


def _leaves_to_numpy(tree: Any, prefix: str) -> dict[str, np.ndarray]:
    out = {}
    for i, leaf in enumerate(jax.tree.leaves(tree)):
        arr = jax.random.key_data(leaf) if jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key) else leaf
        out[f"{prefix}/{i:04d}"] = np.asarray(arr)
    return out


def _numpy_to_leaves(template: Any, arrays: dict[str, np.ndarray], prefix: str, path: Path) -> Any:
    leaves, treedef = jax.tree.flatten(template)
    new = []
    for i, leaf in enumerate(leaves):
        name = f"{prefix}/{i:04d}"
        if name not in arrays:
            raise ValueError(
                f"{path}: tensor {name!r} is missing; the file does not match this configuration"
            )
        is_key = jnp.issubdtype(leaf.dtype, jax.dtypes.prng_key)
        ref = jax.random.key_data(leaf) if is_key else leaf
        arr = arrays[name]
        if arr.shape != ref.shape or arr.dtype != ref.dtype:
            raise ValueError(
                f"{path}: tensor {name!r} has shape {arr.shape} {arr.dtype}, expected {ref.shape} {ref.dtype}"
            )
        new.append(jax.random.wrap_key_data(jnp.asarray(arr)) if is_key else jnp.asarray(arr))
    extra = sorted(
        k
        for k in arrays
        if k.startswith(prefix + "/") and k not in {f"{prefix}/{i:04d}" for i in range(len(leaves))}
    )
    if extra:
        raise ValueError(
            f"{path}: unexpected tensor(s) {extra[:3]}; the file does not match this configuration"
        )
    return jax.tree.unflatten(treedef, new)


def _read(path: Path, expected: str, verify: bool = True) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A bellkit file's tensors and metadata, checked: format, SHA-256 (when ``verify``), schema."""
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        with safe_open(str(path), "np") as f:
            header = f.metadata() or {}
            arrays = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (safe_open has no __iter__)
    except Exception as exc:  # safetensors raises its own error types for malformed files
        raise ValueError(f"{path}: not a safetensors file ({exc})") from exc
    if header.get("format") != expected:
        raise ValueError(f"{path}: expected a {expected!r} file, found format {header.get('format')!r}")
    if "meta" not in header:
        raise ValueError(
            f"{path}: a safetensors file without bellkit's 'meta' metadata; not written by bellkit"
        )
    try:
        meta: dict[str, Any] = json.loads(header["meta"])
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: its 'meta' metadata is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: its 'meta' metadata is not a JSON object")
    version = meta.get("version")
    if version not in (1, FORMAT_VERSION):
        raise ValueError(f"{path}: format version {version!r} is not supported (1 or {FORMAT_VERSION})")
    if verify:
        digest = header.get("sha256")
        if digest is None or version != FORMAT_VERSION:
            what = (
                "no SHA-256"
                if digest is None
                else f"format version {version}, whose SHA-256 covers the tensors only"
            )
            raise ValueError(
                f"{path}: the file has {what}, so its contents cannot be verified; "
                "load it with verify=False (--no-verify) if you trust it"
            )
        if digest != file_digest(expected, header["meta"], arrays):
            raise ValueError(
                f"{path}: the contents do not match the file's SHA-256; the file is corrupt or edited"
            )
    _check_meta(meta, _CHECKPOINT_FIELDS if expected == CHECKPOINT_FORMAT else _MODEL_FIELDS, path)
    return arrays, meta


def _write(path: Path, arrays: dict[str, np.ndarray], fmt: str, meta: dict[str, Any]) -> None:
    """Write atomically: a killed process leaves the previous file intact, never half a file.

    The SHA-256 in the header covers the format and the metadata as well as every tensor.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_text = json.dumps({"version": FORMAT_VERSION, **meta})
    metadata = {"format": fmt, "meta": meta_text, "sha256": file_digest(fmt, meta_text, arrays)}
    with atomic_output(path) as tmp:
        save_file(arrays, str(tmp), metadata=metadata)


# Jitted once per DQNCore (a frozen, hashable dataclass): agents with equal configurations and
# spaces share the compiled code. The training state is donated, so the buffer is updated in place.
@functools.partial(jax.jit, static_argnames=("core",), donate_argnames=("state",))
def _catch_up(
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
) -> tuple[TrainState, jax.Array, Draws]:
    """The device's part of the steps since the last call, in one dispatch.

    The run's key is ``keys[used]`` (the draws taken since the last call advanced it). Store the
    steps, refresh the target and train when due, then draw the coin flips of the next
    ``train_freq`` actions (the first acts after ``next_act_steps`` environment steps).
    """
    state, loss = core.catch_up(state._replace(key=keys[used]), steps, count, target_updates, train)
    draws = core.exploration_draws(state.key, next_act_steps, horizon, core.config.train_freq)
    return state, loss, draws


@functools.partial(jax.jit, static_argnames=("core",))
def _init(core: DQNCore, seed: jax.Array) -> TrainState:
    """A fresh run for ``seed``, built in one compiled call (eagerly it is dozens of small ones)."""
    return core.init(jax.random.key(seed))


@functools.partial(jax.jit, static_argnames=("core",))
def _greedy(core: DQNCore, params: Params, obs: jax.Array) -> jax.Array:
    return core.greedy(params, obs)


class _HostDraws(NamedTuple):
    """Host copies of :class:`~bellkit.deep.updates.Draws`' coin flips and epsilons."""

    explore: np.ndarray
    random_actions: np.ndarray
    epsilon: np.ndarray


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
        self.total_steps: int | None = None
        self.episode_returns: list[float] = []
        self.episode_ends: list[int] = []
        self.losses: list[tuple[int, float]] = []
        self._obs: np.ndarray | None = None
        self._action: np.ndarray | None = None
        self._mask: np.ndarray | None = None  # the actions allowed in _obs (envs with action masks)
        self._running = np.zeros(self.config.num_envs)
        self._env_steps = 0
        self._vec_steps = 0
        self._predict_rng = np.random.default_rng(self.seed)
        self._horizon = np.int32(1)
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
        self._host_net: MLPWeights | None = None

    def _catch_up(self, train: bool, next_act: int) -> jax.Array:
        """Hand the staged steps to the device (and train if ``train``); draw flips from act ``next_act``."""
        state, loss, draws = _catch_up(
            self.core, self._state, self._keys, np.int32(self._used), self._staged,
            np.int32(self._staged_count), np.int32(self._pending_targets), np.bool_(train),
            np.int32(next_act * self.config.num_envs), self._horizon,
        )  # fmt: skip
        self._state, self._keys = state, draws.keys
        self._draws = _HostDraws(*jax.device_get((draws.explore, draws.random_actions, draws.epsilon)))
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
        if mask is not None:
            random_actions = allowed_action(mask, random_actions)
        if explore.all():
            return np.array(random_actions, np.int32), epsilon
        if self._host_net is None:
            self._host_net = self.core.host_weights(np.asarray(self._state.params))
        greedy = masked_greedy(mlp_q(self._host_net, obs.reshape(len(obs), -1), np), mask)
        return np.where(explore, random_actions, greedy).astype(np.int32), epsilon

    # -- the loop -----------------------------------------------------------------------------------
    @property
    def env_steps(self) -> int:
        """Environment steps so far (summed over the vector envs)."""
        return self._env_steps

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
        self._vec_steps += 1
        self._env_steps += self.config.num_envs
        ended = self._end_episodes(reward, ended_envs)
        due = self.core.decisions(self._vec_steps, self._env_steps)
        self._pending_targets += bool(due.update_target)
        step_loss = math.nan
        if due.train:
            step_loss = float(self._catch_up(train=True, next_act=self._vec_steps))
            self.losses.append((self._env_steps, step_loss))
        elif self._staged_count == len(self._staged.action):
            self._catch_up(train=False, next_act=self._vec_steps)
        self._obs, self._mask = next_obs, mask
        self._action, epsilon = self._choose(next_obs, mask)
        return StepInfo(self._env_steps, ended, step_loss, epsilon)

    def _end_episodes(self, reward: np.ndarray, ended_envs: list[int]) -> tuple[float, ...]:
        """Add the rewards to the running returns; record and reset those of the envs whose episode ended."""
        self._running += reward
        if not ended_envs:
            return ()
        ended = []
        for i in ended_envs:
            ended.append(float(self._running[i]))
            self.episode_returns.append(float(self._running[i]))
            self.episode_ends.append(self._env_steps)
            self._running[i] = 0.0
        return tuple(ended)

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
        q = np.asarray(jax.vmap(self.core.model(self.params))(jnp.asarray(batch)))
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
            actions = np.asarray(_greedy(self.core, self.params, batch))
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
        eval_env = _Replayable(make_env(target) if isinstance(target, str) else target)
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

    # -- files --------------------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "seed": self.seed,
            "env_id": self.env_id,
            "obs_shape": list(self.obs_shape),
            "num_actions": self.num_actions,
        }

    def save(self, path: str | Path) -> Path:
        """Write the online weights and the configuration (safetensors + JSON header; no pickle)."""
        out = Path(path)
        layered = eqx.filter(self.core.model(self.state.params), eqx.is_array)
        _write(out, _leaves_to_numpy(layered, "params"), MODEL_FORMAT, self._meta())
        return out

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
        p = Path(path)
        arrays, meta = _read(p, MODEL_FORMAT, verify)
        agent = cls._from_meta(meta, env, p)
        template = eqx.filter(agent.core.model(agent.state.params), eqx.is_array)
        params = agent.core.params_of(_numpy_to_leaves(template, arrays, "params", p))
        target = jnp.copy(params)  # a separate buffer: the state is donated to jitted calls
        agent.state = agent.state._replace(params=params, target_params=target)
        return agent

    @classmethod
    def _from_meta(cls, meta: dict[str, Any], env: EnvLike | None, path: Path, same_env: bool = False) -> DQN:
        target = env if env is not None else meta.get("env_id")
        if target is None:
            raise ValueError(f"{path}: the file names no env id; pass env=")
        if same_env and meta["env_id"] is not None:
            given = target if isinstance(target, str) else getattr(getattr(target, "spec", None), "id", None)
            if given is not None and given != meta["env_id"]:
                raise ValueError(
                    f"{path}: the run was on {meta['env_id']!r} and cannot resume on {given!r}; "
                    "a run continues on the env it was started on"
                )
        agent = cls(target, DQNConfig.from_dict(meta["config"]), seed=int(meta["seed"]))
        if list(agent.obs_shape) != meta["obs_shape"] or agent.num_actions != meta["num_actions"]:
            raise ValueError(
                f"{path}: saved for observations {tuple(meta['obs_shape'])} and "
                f"{meta['num_actions']} actions, "
                f"but the env has {agent.obs_shape} and {agent.num_actions}"
            )
        return agent

    def save_checkpoint(self, path: str | Path) -> Path:
        """Write the whole run so that :meth:`resume` continues it exactly (atomic replace)."""
        envs = getattr(self.env, "envs", None)
        records = None
        if envs is not None and all(isinstance(e, _Replayable) for e in envs):
            records = [e.record for e in envs]
        meta = {
            **self._meta(),
            "total_steps": self.total_steps,
            "env_steps": self._env_steps,
            "vec_steps": self._vec_steps,
            "running": self._running.tolist(),
            "episode_returns": self.episode_returns,
            "episode_ends": self.episode_ends,
            "losses": self.losses,
            "env_records": records,
            "predict_rng": self._predict_rng.bit_generator.state,
        }
        arrays = _leaves_to_numpy(self.state, "state")
        if self._obs is not None and self._action is not None:
            arrays["obs"] = np.asarray(self._obs)
            arrays["action"] = np.asarray(self._action)
            if self._mask is not None:
                arrays["mask"] = np.asarray(self._mask)
        out = Path(path)
        _write(out, arrays, CHECKPOINT_FORMAT, meta)
        return out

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
        p = Path(path)
        arrays, meta = _read(p, CHECKPOINT_FORMAT, verify)
        if config is not None:
            saved = DQNConfig.from_dict(meta["config"]).to_dict()
            wanted = config.to_dict()
            differ = [
                f"{k} (checkpoint {saved[k]!r}, asked {wanted[k]!r})" for k in saved if saved[k] != wanted[k]
            ]
            if differ:
                raise ValueError(
                    f"{p}: a resumed run keeps the checkpoint's configuration, which differs in "
                    + "; ".join(differ)
                )
        agent = cls._from_meta(meta, env, p, same_env=True)
        agent.state = _numpy_to_leaves(agent.state, arrays, "state", p)
        agent.total_steps = meta["total_steps"]
        agent._env_steps = int(meta["env_steps"])
        agent._vec_steps = int(meta["vec_steps"])
        agent._running = np.asarray(meta["running"], dtype=np.float64)
        agent.episode_returns = [float(x) for x in meta["episode_returns"]]
        agent.episode_ends = [int(x) for x in meta["episode_ends"]]
        agent.losses = [(int(s), float(v)) for s, v in meta["losses"]]
        agent._predict_rng = np.random.Generator(_bit_generator(meta["predict_rng"]))
        if "obs" in arrays:
            n = agent.config.num_envs
            expected = {"obs": (n, *agent.obs_shape), "action": (n,), "mask": (n, agent.num_actions)}
            for name, shape in expected.items():
                if name in arrays and arrays[name].shape != shape:
                    raise ValueError(f"{p}: tensor {name!r} has shape {arrays[name].shape}, expected {shape}")
            if "action" not in arrays or not np.issubdtype(arrays["action"].dtype, np.integer):
                raise ValueError(f"{p}: the checkpoint's next actions are missing or not integers")
            agent._obs = arrays["obs"].astype(np.float32)
            agent._action = arrays["action"]
            agent._mask = arrays["mask"].astype(np.bool_) if "mask" in arrays else None
            records = meta["env_records"]
            envs = getattr(agent.env, "envs", None)
            if records is None or envs is None or not all(isinstance(e, _Replayable) for e in envs):
                raise ValueError(
                    f"{p}: the environments' state was not recorded (the run used an env bellkit did not "
                    "wrap); resume needs the env id"
                )
            for sub, record in zip(envs, records, strict=True):
                sub.restore(record)
        return agent
