"""Logged data in and out of Minari, Farama's format for offline RL datasets (the ``offline`` extra).

A Minari episode holds ``T + 1`` observations, ``T`` actions, rewards, terminations and
truncations, and infos recorded at the reset and after each step. bellkit writes the behaviour's
probability of each action into the infos as ``propensity`` (``NaN`` at the reset, which has no
action), because off-policy evaluation needs it, and reads it back into
:attr:`Transitions.propensity`.

Datasets are written in Minari's ``arrow`` format (pyarrow, which the extra brings), and ``propensity``
is stored with shape ``(T + 1, 1)``: Minari 0.5.4's arrow storage cannot read a one-dimensional info
back. Datasets live where Minari keeps them (``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``).
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._extras import import_extra
from bellkit._files import staged_folder
from bellkit._types import FloatArray, Seed
from bellkit.estimation.transitions import Transitions, episode_runs

__all__ = ["check_dataset_id", "collect_to_minari", "from_minari", "to_minari"]

_ID = re.compile(r"^(?:[A-Za-z0-9][\w.-]*/)*[A-Za-z0-9][\w.-]*-v\d+$")
"""``[NAMESPACE/]NAME-vVERSION``; no segment starts with a dot, so no id reaches outside Minari's folder."""


@contextmanager
def _quiet() -> Iterator[None]:
    """Minari warns for each metadata field left empty (author, permalink...); not the user's concern."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".* is set to None", category=UserWarning)
        warnings.filterwarnings("ignore", message=r"env_spec is None", category=UserWarning)
        yield


def _minari() -> Any:
    return import_extra("minari", "Minari datasets")


@contextmanager
def _staged(dataset_id: str) -> Iterator[None]:
    """While the block writes ``dataset_id``, Minari writes under a temporary root beside the real one.

    A Minari dataset is several files (the data, ``metadata.json``, the namespace's metadata). The
    block's writes go to a private folder next to Minari's datasets folder (``MINARI_DATASETS_PATH``
    points there meanwhile); when the block succeeds the dataset (or its new namespace) is renamed
    into the real folder in one step. On an error, SIGTERM or a full disk nothing is moved and the
    temporary folder is removed, so the id never half-exists.
    """
    from minari.storage.datasets_root_dir import get_dataset_path

    root = Path(get_dataset_path())  # the real root (Minari creates it)
    previous = os.environ.get("MINARI_DATASETS_PATH")
    with staged_folder(root) as stage:
        os.environ["MINARI_DATASETS_PATH"] = str(stage)
        try:
            yield
        finally:
            if previous is None:
                os.environ.pop("MINARI_DATASETS_PATH", None)
            else:
                os.environ["MINARI_DATASETS_PATH"] = previous
        namespace = dataset_id.rsplit("/", 1)[0] if "/" in dataset_id else None
        if namespace is not None and not (root / namespace).exists():
            (root / namespace).parent.mkdir(parents=True, exist_ok=True)
            os.rename(stage / namespace, root / namespace)  # a new namespace, with its metadata
        else:
            if (root / dataset_id).exists():
                raise ValueError(
                    f"the Minari dataset {dataset_id!r} exists already; delete it or pick another id"
                )
            os.rename(stage / dataset_id, root / dataset_id)


def check_dataset_id(dataset_id: str) -> str:
    """``dataset_id`` when it is a valid new local id (and Minari is installed).

    Raises:
        ValueError: For an id not of the form ``[NAMESPACE/]NAME-vVERSION`` or one that exists.
        ImportError: Without the ``offline`` extra.
    """
    return _check_id(dataset_id)


def _check_id(dataset_id: str) -> str:
    if not isinstance(dataset_id, str) or not _ID.match(dataset_id):
        raise ValueError(
            f"Minari dataset id {dataset_id!r} must read [NAMESPACE/]NAME-vVERSION, "
            "e.g. bellkit/frozenlake-random-v0"
        )
    minari = _minari()
    if dataset_id in minari.list_local_datasets():
        raise ValueError(f"the Minari dataset {dataset_id!r} exists already; delete it or pick another id")
    return dataset_id


def _episode_bounds(data: Transitions) -> list[tuple[int, int]]:
    """``[start, stop)`` of each episode: by episode id, else cut after each terminal or truncation."""
    n = len(data)
    if data.episode is not None:
        starts = episode_runs(data.episode)[0]
    else:
        ends = np.flatnonzero(data.terminated | data.truncated)
        starts = np.unique(np.r_[0, ends + 1])
        starts = starts[starts < n]
    stops = np.r_[starts[1:], n]
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def to_minari(
    data: Transitions,
    dataset_id: str,
    env: Any = None,
    *,
    n_states: int | None = None,
    n_actions: int | None = None,
    algorithm_name: str | None = None,
    description: str | None = None,
) -> Any:
    """Write ``data`` as a local Minari dataset and return it (``MinariDataset``).

    Args:
        data: Transitions, episode by episode (each episode's ``s`` follows the previous ``s_next``).
        dataset_id: ``[NAMESPACE/]NAME-vVERSION``; must not exist yet.
        env: A Gymnasium id, env or spec to record (``None``: only the spaces are recorded).
        n_states: Size of the ``Discrete`` observation space (default: the largest state + 1).
        n_actions: Size of the ``Discrete`` action space (default: the largest action + 1).
        algorithm_name: Recorded in the dataset's metadata.
        description: Recorded in the dataset's metadata.

    Raises:
        ValueError: For a bad or taken id, no transitions, or an episode whose states do not chain.
    """
    import gymnasium as gym

    minari = _minari()
    from minari.data_collector import EpisodeBuffer

    dataset_id = _check_id(dataset_id)
    if len(data) == 0:
        raise ValueError("no transitions to write")
    S = n_states if n_states is not None else int(max(data.s.max(), data.s_next.max())) + 1
    A = n_actions if n_actions is not None else int(data.a.max()) + 1
    data.validate(S, A)
    buffers = []
    for i, (lo, hi) in enumerate(_episode_bounds(data)):
        s, s_next = data.s[lo:hi], data.s_next[lo:hi]
        broken = np.flatnonzero(s[1:] != s_next[:-1])
        if broken.size:
            row = lo + int(broken[0]) + 1
            raise ValueError(
                f"row {row}: s = {data.s[row]} does not follow the previous s_next {data.s_next[row - 1]}"
            )
        infos = None
        if data.propensity is not None:
            infos = {"propensity": np.r_[np.nan, data.propensity[lo:hi]].reshape(-1, 1)}
        buffers.append(
            EpisodeBuffer(
                id=i,
                observations=np.r_[s, s_next[-1:]].astype(np.int64),
                actions=data.a[lo:hi].astype(np.int64),
                rewards=data.r[lo:hi].tolist(),
                terminations=data.terminated[lo:hi].tolist(),
                truncations=data.truncated[lo:hi].tolist(),
                infos=infos,
            )
        )
    spaces: dict[str, Any] = {}
    if env is None:
        spaces = {"observation_space": gym.spaces.Discrete(S), "action_space": gym.spaces.Discrete(A)}
    with _quiet(), _staged(dataset_id):
        minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=env,
            algorithm_name=algorithm_name,
            description=description,
            data_format="arrow",
            **spaces,
        )
    return minari.load_dataset(dataset_id)


def from_minari(dataset: Any) -> Transitions:
    """Read a Minari dataset (a ``MinariDataset`` or a local id) with Discrete spaces as transitions.

    Episode ids are Minari's episode indices; ``propensity`` is read from the infos when there.

    Raises:
        ValueError: For spaces that are not ``Discrete``, or a dataset that is not there.
    """
    import gymnasium as gym

    minari = _minari()
    if isinstance(dataset, str):
        if dataset not in minari.list_local_datasets():
            raise ValueError(f"no local Minari dataset {dataset!r}; bellkit reads local datasets only")
        dataset = minari.load_dataset(dataset)
    for what in ("observation_space", "action_space"):
        if not isinstance(getattr(dataset, what), gym.spaces.Discrete):
            raise ValueError(f"from_minari needs a Discrete {what}, got {getattr(dataset, what)}")
    parts: dict[str, list[Any]] = {k: [] for k in ("s", "a", "r", "s2", "term", "trunc", "ep", "p")}
    with_p = True
    for ep in dataset.iterate_episodes():
        obs = np.asarray(ep.observations, dtype=np.int64).reshape(-1)
        T = len(ep.actions)
        parts["s"].append(obs[:T])
        parts["s2"].append(obs[1 : T + 1])
        parts["a"].append(np.asarray(ep.actions, dtype=np.int64).reshape(-1))
        parts["r"].append(np.asarray(ep.rewards, dtype=np.float64))
        parts["term"].append(np.asarray(ep.terminations, dtype=bool))
        parts["trunc"].append(np.asarray(ep.truncations, dtype=bool))
        parts["ep"].append(np.full(T, int(ep.id)))
        infos = ep.infos or {}
        if "propensity" in infos:
            parts["p"].append(np.asarray(infos["propensity"], dtype=np.float64).reshape(-1)[1 : T + 1])
        else:
            with_p = False
    if not parts["s"]:
        return Transitions.empty()
    c = {k: np.concatenate(v) for k, v in parts.items() if v}
    return Transitions(
        c["s"], c["a"], c["r"], c["s2"], c["term"], c["trunc"], c["ep"], c["p"] if with_p else None
    )


def collect_to_minari(
    env: Any,
    policy: Any,
    steps: int,
    dataset_id: str,
    seed: Seed = None,
    algorithm_name: str = "bellkit.collect",
) -> Any:
    """:func:`bellkit.collect` through Minari's own ``DataCollector``: a dataset with the env spec.

    The behaviour's probability of each action goes into the infos as ``propensity``. Returns the
    ``MinariDataset``; its transitions equal ``collect(env, policy, steps, seed)``'s.

    Raises:
        ValueError: As :func:`bellkit.collect`, or for a bad or taken id.
    """
    _minari()  # the extra's message when it is missing
    from bellkit.estimation.collect import behavior_probabilities, collect
    from bellkit.gym_make import make_env

    dataset_id = _check_id(dataset_id)
    if isinstance(env, str):
        env = make_env(env)
    S, A = int(env.observation_space.n), int(env.action_space.n)
    probs = behavior_probabilities(policy, S, A)
    if probs is None:
        raise ValueError("a Minari dataset for OPE needs the behaviour's probabilities: give an array policy")
    known: FloatArray = probs

    from minari import DataCollector
    from minari.data_collector.callbacks import StepDataCallback

    class Propensity(StepDataCallback):  # type: ignore[misc]
        """Replaces each step's infos by ``propensity``, ``mu(a | s)`` of the action just taken."""

        def __init__(self) -> None:
            self.state = 0

        def __call__(self, env: Any, obs: Any, info: Any, action: Any = None, **kwargs: Any) -> Any:
            step = super().__call__(env, obs=obs, info=info, action=action, **kwargs)
            p = np.nan if action is None else float(known[self.state, int(action)])
            self.state = int(obs)
            step["info"] = {"propensity": np.array([p])}
            return step

    class Recorder(DataCollector):  # type: ignore[misc]
        """Minari's collector, with its random reseeding at each reset turned off (same seed, same data)."""

        def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
            if seed is None:
                options = {**(options or {}), "minari_autoseed": False}
            return super().reset(seed=seed, options=options)

    recorder = Recorder(env, step_data_callback=Propensity, record_infos=True, data_format="arrow")
    collect(recorder, policy, steps, seed=seed)
    with _quiet(), _staged(dataset_id):
        recorder.create_dataset(dataset_id, algorithm_name=algorithm_name)
    return _minari().load_dataset(dataset_id)
