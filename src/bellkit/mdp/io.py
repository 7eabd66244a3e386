"""Files: safe ``.npz`` reading (no pickle, a clear error for anything malformed), and a model's file.

:meth:`FiniteMDP.save <bellkit.mdp.model.FiniteMDP.save>` and ``load`` are :func:`save_model` and
:func:`load_model`.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from bellkit._files import atomic_output, check_input
from bellkit.mdp.validation import hashable

if TYPE_CHECKING:
    from bellkit.mdp.model import FiniteMDP


def read_npz(path: str | Path, fmt: str | tuple[str, ...], version: int) -> dict[str, np.ndarray]:
    """Read every array of a bellkit ``.npz`` file, refusing pickled objects.

    Args:
        path: The file.
        fmt: The expected value of the file's ``format`` field (or the accepted values).
        version: The newest format version this reader understands.

    Returns:
        The arrays by name.

    Raises:
        FileNotFoundError: If the file does not exist.
        ValueError: If it is not an ``.npz`` archive, holds object arrays, or is not of ``fmt``.
    """
    p = check_input(path, ".npz file")
    if not zipfile.is_zipfile(p):
        raise ValueError(f"{p}: not a valid .npz file (not a zip archive)")
    try:
        with np.load(p, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"{p}: not a valid .npz file ({exc})") from None
    except ValueError as exc:  # object arrays need pickle, which we refuse
        raise ValueError(
            f"{p}: refused to load ({exc}); bellkit files never contain pickled objects"
        ) from None
    found = str(data["format"]) if "format" in data else None
    wanted = (fmt,) if isinstance(fmt, str) else fmt
    if found not in wanted:
        raise ValueError(f"{p}: not a {' or '.join(wanted)} file (format field is {found!r})")
    file_version = int(data.get("version", np.array(0)))
    if file_version > version:
        raise ValueError(f"{p}: written by a newer bellkit (format version {file_version} > {version})")
    return data


MODEL_FORMAT = "bellkit.FiniteMDP"
MODEL_FORMAT_VERSION = 1


def save_model(mdp: FiniteMDP, path: str | Path) -> None:
    """Write ``mdp`` to ``.npz`` (no pickle); labels must be JSON-serialisable.

    Raises:
        TypeError: If a label cannot be written as JSON.
    """
    write_npz(path, model_arrays(mdp))


def write_npz(path: str | Path, arrays: dict[str, Any]) -> None:
    """Write ``arrays`` as a compressed ``.npz``, atomically (``_files.atomic_output``)."""
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def labels_array(name: str, labels: Any) -> np.ndarray:
    """Labels as one JSON string array (``TypeError`` naming ``name`` if they are not JSON)."""
    try:
        return np.array(json.dumps(list(labels)))
    except TypeError as exc:
        raise TypeError(f"{name} labels must be JSON-serialisable to save: {exc}") from None


def read_labels(data: dict[str, np.ndarray], name: str, path: str | Path) -> list[Any] | None:
    """The labels :func:`labels_array` wrote under ``name``, or ``None`` where there are none."""
    if name not in data:
        return None
    try:
        return [hashable(x) for x in json.loads(str(data[name]))]
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: field {name!r} is not valid JSON: {exc}") from None


def model_arrays(mdp: FiniteMDP) -> dict[str, Any]:
    """The arrays of ``mdp``'s file (``format`` and ``version`` included)."""
    arrays: dict[str, Any] = {
        "format": np.array(MODEL_FORMAT),
        "version": np.array(MODEL_FORMAT_VERSION),
        "R": mdp.R,
        "gamma": np.array(mdp.gamma),
        "terminal": mdp.terminal,
        "initial": mdp.initial,
    }
    if mdp.is_sparse:
        T = mdp.csr()
        arrays.update(T_data=T.data, T_indices=T.indices, T_indptr=T.indptr)
    else:
        arrays["T"] = mdp.T
    if mdp.allowed is not None:
        arrays["allowed"] = mdp.allowed
    if mdp.uniform is not None:
        arrays["uniform"] = mdp.uniform
    if mdp.transition_rewards is not None:
        Rt = mdp.transition_rewards
        arrays.update(Rt_data=Rt.data, Rt_indices=Rt.indices, Rt_indptr=Rt.indptr)
    if mdp.grid is not None:
        arrays["grid"] = np.array(mdp.grid)
    for name, labels in (("states", mdp._states), ("actions", mdp._actions)):
        if labels is not None:
            arrays[name] = labels_array(name, labels)
    return arrays


def load_model(path: str | Path) -> FiniteMDP:
    """Read a model written by :func:`save_model`; never executes code from the file.

    Raises:
        ValueError: If the file is not a bellkit model or a field is missing or malformed.
    """
    return model_from_arrays(read_npz(path, MODEL_FORMAT, MODEL_FORMAT_VERSION), path)


def model_from_arrays(data: dict[str, np.ndarray], path: str | Path) -> FiniteMDP:
    """The :class:`FiniteMDP` of a file's arrays (:func:`model_arrays`'); errors name ``path``."""
    from bellkit.mdp.model import FiniteMDP

    def need(key: str) -> np.ndarray:
        if key not in data:
            raise ValueError(f"{path}: missing field {key!r} in the saved FiniteMDP")
        return data[key]

    R = need("R")
    if "T" in data:
        T: Any = data["T"]
    else:
        if R.ndim != 2:
            raise ValueError(f"{path}: field 'R' must be 2-D, got shape {R.shape}")
        shape = (R.shape[0] * R.shape[1], R.shape[0])
        try:
            T = sp.csr_array((need("T_data"), need("T_indices"), need("T_indptr")), shape=shape)
        except ValueError as exc:
            raise ValueError(f"{path}: malformed sparse T: {exc}") from None
    transition_rewards = None
    if "Rt_data" in data:
        try:
            transition_rewards = sp.csr_array(
                (need("Rt_data"), need("Rt_indices"), need("Rt_indptr")),
                shape=(R.shape[0] * R.shape[1], R.shape[0]),
            )
        except (ValueError, IndexError) as exc:
            raise ValueError(f"{path}: malformed transition rewards: {exc}") from None
    labels = {name: read_labels(data, name, path) for name in ("states", "actions")}
    return FiniteMDP(
        T,
        R,
        float(need("gamma")),
        terminal=need("terminal"),
        initial=need("initial"),
        allowed=data.get("allowed"),
        uniform=data.get("uniform"),
        transition_rewards=transition_rewards,
        grid=tuple(int(x) for x in data["grid"]) if "grid" in data else None,
        **labels,
    )
