"""DQN's files: weights and whole runs in safetensors, checked before anything is built from them.

A model file (:func:`save_model`) holds the online weights; a checkpoint (:func:`save_checkpoint`)
the whole run: the training state (buffer, optimizer, PRNG key), the host's counters, the next
actions and the environments' RNG states and actions since their last reset, so that
:func:`resume_run` continues bit for bit. The metadata is JSON in the file's header, checked field
by field against a schema, and a SHA-256 covers metadata and tensors; nothing is pickled.
:class:`~bellkit.deep.agent.DQN`'s ``save``, ``load``, ``save_checkpoint`` and ``resume`` are these.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from safetensors import safe_open
from safetensors.numpy import save

from bellkit._files import atomic_output, check_input
from bellkit.deep.bookkeeping import RunCounts
from bellkit.deep.config import DQNConfig
from bellkit.deep.host_envs import BIT_GENERATORS, Replayable, bit_generator

if TYPE_CHECKING:
    from bellkit.deep.agent import DQN, EnvLike

__all__ = [
    "BIT_GENERATORS",
    "CHECKPOINT_FORMAT",
    "FORMAT_VERSION",
    "MODEL_FORMAT",
    "file_digest",
    "load_model",
    "resume_run",
    "save_checkpoint",
    "save_model",
]

MODEL_FORMAT = "bellkit-dqn-model"
CHECKPOINT_FORMAT = "bellkit-dqn-checkpoint"
FORMAT_VERSION = 2  # 2: the SHA-256 covers the metadata too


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
    check_input(path, "safetensors file")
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
    # safetensors' save_file writes its own temporary file (mode 0600) and renames it over ours:
    # serialise to bytes instead, and let the one writer set the mode and move the file into place.
    blob = save(arrays, metadata=metadata)
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        fh.write(blob)


def _meta(agent: DQN) -> dict[str, Any]:
    return {
        "config": agent.config.to_dict(),
        "seed": agent.seed,
        "env_id": agent.env_id,
        "obs_shape": list(agent.obs_shape),
        "num_actions": agent.num_actions,
    }


def save_model(agent: DQN, path: str | Path) -> Path:
    """Write the online weights and the configuration (safetensors + JSON header; no pickle)."""
    out = Path(path)
    state = agent.state
    if agent.core.heads > 1:  # an ensemble: every head's flat weights and the fixed priors
        arrays = {
            "ensemble/params": np.asarray(state.params),
            "ensemble/prior": np.asarray(state.prior_params),
        }
    else:
        arrays = _leaves_to_numpy(eqx.filter(agent.core.model(state.params), eqx.is_array), "params")
    _write(out, arrays, MODEL_FORMAT, _meta(agent))
    return out


def load_model(cls: type[DQN], path: str | Path, env: EnvLike | None = None, verify: bool = True) -> DQN:
    """:meth:`DQN.load <bellkit.deep.agent.DQN.load>`: an agent of class ``cls`` with the saved weights."""
    p = Path(path)
    arrays, meta = _read(p, MODEL_FORMAT, verify)
    agent = _from_meta(cls, meta, env, p)
    state = agent.state
    if agent.core.heads > 1:
        template = {"params": state.params, "prior": state.prior_params}
        found = {k.removeprefix("ensemble/"): v for k, v in arrays.items()}
        for name, ref in template.items():
            arr = found.get(name)
            if arr is None or arr.shape != ref.shape or arr.dtype != ref.dtype:
                raise ValueError(
                    f"{p}: tensor 'ensemble/{name}' is missing or not {ref.shape} {ref.dtype}; "
                    "the file does not match this configuration"
                )
        params, prior = jnp.asarray(found["params"]), jnp.asarray(found["prior"])
        agent.state = state._replace(params=params, target_params=jnp.copy(params), prior_params=prior)
        return agent
    template = eqx.filter(agent.core.model(state.params), eqx.is_array)
    params = agent.core.params_of(_numpy_to_leaves(template, arrays, "params", p))
    target = jnp.copy(params)  # a separate buffer: the state is donated to jitted calls
    agent.state = state._replace(params=params, target_params=target)
    return agent


def _from_meta(
    cls: type[DQN], meta: dict[str, Any], env: EnvLike | None, path: Path, same_env: bool = False
) -> DQN:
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


def save_checkpoint(agent: DQN, path: str | Path) -> Path:
    """Write the whole run so that :meth:`resume` continues it exactly (atomic replace)."""
    envs = getattr(agent.env, "envs", None)
    records = None
    if envs is not None and all(isinstance(e, Replayable) for e in envs):
        records = [e.record for e in envs]
    meta = {
        **_meta(agent),
        "total_steps": agent.total_steps,
        **agent.counts.to_meta(),
        "env_records": records,
        "predict_rng": agent._predict_rng.bit_generator.state,
    }
    arrays = _leaves_to_numpy(agent.state, "state")
    if agent._obs is not None and agent._action is not None:
        arrays["obs"] = np.asarray(agent._obs)
        arrays["action"] = np.asarray(agent._action)
        if agent._mask is not None:
            arrays["mask"] = np.asarray(agent._mask)
    out = Path(path)
    _write(out, arrays, CHECKPOINT_FORMAT, meta)
    return out


#: The training state's last leaves that checkpoints written before ensembles (issue 25) lack:
#: ``prior_params``, ``heads`` and ``boot_key``.
_ENSEMBLE_LEAVES = 3


def _fill_pre_ensemble_leaves(agent: DQN, arrays: dict[str, np.ndarray]) -> None:
    """Give a checkpoint from before ensembles its last three state leaves, as a run without one has them.

    Without an ensemble those leaves are never read (an empty prior, head 0, an unused key), so the
    fresh state's values are exact and the run continues as it would have; for an ensemble nothing
    is filled and the file is refused as not matching.
    """
    leaves = jax.tree.leaves(agent.state)
    stored = sum(1 for k in arrays if k.startswith("state/"))
    if agent.core.heads != 1 or stored != len(leaves) - _ENSEMBLE_LEAVES:
        return
    fresh = _leaves_to_numpy(agent.state, "state")
    for i in range(stored, len(leaves)):
        arrays[f"state/{i:04d}"] = fresh[f"state/{i:04d}"]


def resume_run(
    cls: type[DQN],
    path: str | Path,
    env: EnvLike | None = None,
    config: DQNConfig | None = None,
    verify: bool = True,
) -> DQN:
    """:meth:`DQN.resume <bellkit.deep.agent.DQN.resume>`: the run in the checkpoint, as a ``cls``."""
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
    agent = _from_meta(cls, meta, env, p, same_env=True)
    _fill_pre_ensemble_leaves(agent, arrays)
    agent.state = _numpy_to_leaves(agent.state, arrays, "state", p)
    agent.total_steps = meta["total_steps"]
    agent.counts = RunCounts.from_meta(meta, agent.config.num_envs)
    agent._predict_rng = np.random.Generator(bit_generator(meta["predict_rng"]))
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
        if records is None or envs is None or not all(isinstance(e, Replayable) for e in envs):
            raise ValueError(
                f"{p}: the environments' state was not recorded (the run used an env bellkit did not "
                "wrap); resume needs the env id"
            )
        for sub, record in zip(envs, records, strict=True):
            sub.restore(record)
    return agent
