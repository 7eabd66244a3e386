"""Experience as columns: ``s, a, r, s_next, terminated, truncated``, episode ids, propensities."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from bellkit._extras import import_extra
from bellkit._files import atomic_output, check_input
from bellkit._types import BoolArray, FloatArray, IntArray

__all__ = ["Transitions", "episode_runs"]

_FORMAT, _VERSION = "bellkit.Transitions", 1
_INT_COLUMNS = ("s", "a", "s_next")
_BOOL_COLUMNS = ("terminated", "truncated")


@dataclass(frozen=True, eq=False)
class Transitions:
    """A batch of transitions ``(s, a, r, s_next)``, column by column, validated and read-only.

    Attributes:
        s: State indices ``(n,)``.
        a: Action indices ``(n,)``.
        r: Rewards ``(n,)``.
        s_next: Next-state indices ``(n,)``.
        terminated: The transition ended the episode in a terminal state ``(n,)``.
        truncated: The episode was cut off after this transition (a time limit) ``(n,)``.
        episode: Optional episode id of each transition ``(n,)``.
        propensity: Optional probability ``mu(a | s)`` with which the behaviour took each action
            ``(n,)``, in ``(0, 1]`` (off-policy evaluation reads it).

    Raises:
        ValueError: If the columns differ in length, or a row holds a negative or non-integer index
            or a non-finite reward; the message names the first bad row.
    """

    s: IntArray
    a: IntArray
    r: FloatArray
    s_next: IntArray
    terminated: BoolArray
    truncated: BoolArray
    episode: IntArray | None = None
    propensity: FloatArray | None = None

    def __post_init__(self) -> None:
        cols: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        n = None
        for name, value in cols.items():
            if value is None:
                continue
            arr = np.asarray(value)
            if arr.ndim != 1:
                raise ValueError(f"column {name!r} must be one-dimensional, got shape {arr.shape}")
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise ValueError(f"column {name!r} has {arr.shape[0]} rows but column 's' has {n}")
            if name in _INT_COLUMNS or name == "episode":
                arr = _as_index(arr, name)
            elif name == "propensity":
                arr = np.array(arr, dtype=np.float64)
                bad = np.flatnonzero(~((arr > 0) & (arr <= 1)))
                if bad.size:
                    raise ValueError(f"row {int(bad[0])}: propensity = {arr[bad[0]]} is outside (0, 1]")
            elif name == "r":
                arr = np.array(arr, dtype=np.float64)
                bad = np.flatnonzero(~np.isfinite(arr))
                if bad.size:
                    raise ValueError(f"row {int(bad[0])}: reward r = {arr[bad[0]]} is not finite")
            else:
                arr = _as_bool(arr, name)
            arr = np.array(arr, copy=True)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    # ------------------------------------------------------------------ construction
    @classmethod
    def empty(cls) -> Transitions:
        """No transitions."""
        z = np.zeros(0, dtype=np.int64)
        return cls(z, z, np.zeros(0), z, np.zeros(0, dtype=bool), np.zeros(0, dtype=bool))

    @classmethod
    def concatenate(cls, parts: Sequence[Transitions]) -> Transitions:
        """All of ``parts``, in order (episode ids and propensities kept only if every part has them)."""
        if not parts:
            return cls.empty()
        has_ep = all(p.episode is not None for p in parts)
        has_p = all(p.propensity is not None for p in parts)
        return cls(
            *(
                np.concatenate([getattr(p, c) for p in parts])
                for c in ("s", "a", "r", "s_next", "terminated", "truncated")
            ),
            episode=np.concatenate([p.episode for p in parts]) if has_ep else None,  # type: ignore[misc]
            propensity=np.concatenate([p.propensity for p in parts]) if has_p else None,
        )

    def append(self, other: Transitions) -> Transitions:
        """A new batch: these transitions followed by ``other``'s."""
        return Transitions.concatenate([self, other])

    def __len__(self) -> int:
        return int(self.s.shape[0])

    def __getitem__(self, index: slice | IntArray | BoolArray) -> Transitions:
        """Rows selected by a slice, an index array or a boolean mask; an integer gives one row.

        Raises:
            IndexError: For an integer outside ``[-len, len)``, as a sequence does.
        """
        if isinstance(index, (int, np.integer)) and not isinstance(index, bool):
            n = len(self)
            if not -n <= int(index) < n:
                raise IndexError(f"transition {int(index)} is out of range for {n} transitions")
            i = int(index) % n
            index = slice(i, i + 1)
        return Transitions(
            self.s[index],
            self.a[index],
            self.r[index],
            self.s_next[index],
            self.terminated[index],
            self.truncated[index],
            None if self.episode is None else self.episode[index],
            None if self.propensity is None else self.propensity[index],
        )

    def __repr__(self) -> str:
        episodes = "-" if self.episode is None else str(len(np.unique(self.episode)))
        return f"Transitions(n={len(self)}, episodes={episodes})"

    def validate(self, n_states: int, n_actions: int) -> Transitions:
        """Check every index against the model's sizes; returns ``self``.

        Raises:
            ValueError: Naming the first row with a state or action out of range.
        """
        for name, limit in (("s", n_states), ("a", n_actions), ("s_next", n_states)):
            bad = np.flatnonzero(getattr(self, name) >= limit)
            if bad.size:
                row = int(bad[0])
                raise ValueError(
                    f"row {row}: {name} = {getattr(self, name)[row]} is out of range 0..{limit - 1}"
                )
        return self

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write ``.npz`` or ``.parquet`` (by suffix); neither format can carry code.

        Raises:
            ValueError: For another suffix.
        """
        p = Path(path)
        cols: dict[str, Any] = self._columns()
        if p.suffix == ".npz":
            with atomic_output(p) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, format=np.array(_FORMAT), version=np.array(_VERSION), **cols)
        elif p.suffix == ".parquet":
            pa = import_extra("pyarrow", "Parquet files")
            pq = import_extra("pyarrow.parquet", "Parquet files")
            with atomic_output(p) as tmp:
                pq.write_table(pa.table(cols), tmp)
        else:
            raise ValueError(f"unknown transitions file type {p.suffix!r}; use .npz or .parquet")

    @classmethod
    def load(cls, path: str | Path) -> Transitions:
        """Read ``.npz`` (bellkit's) or ``.parquet`` (any table with these column names).

        Nothing is partially ingested: the whole file is validated before a batch is returned.

        Raises:
            ValueError: If the file is malformed, a column is missing, or a row is invalid.
        """
        p = Path(path)
        if p.suffix == ".npz":
            from bellkit.mdp.io import read_npz

            data: dict[str, Any] = read_npz(p, _FORMAT, _VERSION)
        elif p.suffix == ".parquet":
            pq = import_extra("pyarrow.parquet", "Parquet files")
            check_input(p, "Parquet file")
            try:
                table = pq.read_table(p)
            except Exception as exc:  # pyarrow raises several types for corrupt files
                raise ValueError(f"{p}: not a readable Parquet file ({exc})") from None
            data = {name: table.column(name).to_numpy() for name in table.column_names}
        else:
            if p.exists():  # a folder or a FIFO is named as such, not by its suffix
                check_input(p, "transitions file")
            raise ValueError(f"{p}: unknown transitions file type {p.suffix!r}; use .npz or .parquet")
        missing = [c for c in ("s", "a", "r", "s_next", "terminated", "truncated") if c not in data]
        if missing:
            raise ValueError(f"{p}: missing column(s) {missing}; found {sorted(data)}")
        if len(data["s"]) == 0:  # an empty file is a mistake upstream, never data to learn from
            raise ValueError(f"{p}: the file holds no transitions (0 rows)")
        try:
            return cls(
                data["s"],
                data["a"],
                data["r"],
                data["s_next"],
                data["terminated"],
                data["truncated"],
                data.get("episode"),
                data.get("propensity"),
            )
        except ValueError as exc:
            raise ValueError(f"{p}: {exc}") from None

    # ------------------------------------------------------------------ Minari
    def to_minari(self, dataset_id: str, env: Any = None, **kwargs: Any) -> Any:
        """Write a local Minari dataset (``offline`` extra): :func:`bellkit.estimation.offline.to_minari`."""
        from bellkit.estimation.offline import to_minari

        return to_minari(self, dataset_id, env, **kwargs)

    @classmethod
    def from_minari(cls, dataset: Any) -> Transitions:
        """Read a Minari dataset or local id; see :func:`bellkit.estimation.offline.from_minari`."""
        from bellkit.estimation.offline import from_minari

        return from_minari(dataset)

    def _columns(self) -> dict[str, np.ndarray]:
        cols = {c: getattr(self, c) for c in ("s", "a", "r", "s_next", "terminated", "truncated")}
        if self.episode is not None:
            cols["episode"] = self.episode
        if self.propensity is not None:
            cols["propensity"] = self.propensity
        return cols


def episode_runs(episode: IntArray) -> tuple[IntArray, IntArray]:
    """``(starts, lengths)`` of the runs of equal episode ids, in the order the rows hold them."""
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]]) if episode.size else np.zeros(0, int)
    return np.asarray(starts, dtype=np.int64), np.asarray(
        np.diff(np.r_[starts, episode.size]), dtype=np.int64
    )


def _as_index(arr: np.ndarray, name: str) -> IntArray:
    if arr.dtype == bool:
        raise ValueError(f"column {name!r} must hold integer indices, got booleans")
    if np.issubdtype(arr.dtype, np.integer):
        out = arr.astype(np.int64)
    else:
        try:
            as_float = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"column {name!r} must hold integer indices, got dtype {arr.dtype}") from None
        bad = np.flatnonzero(~np.isfinite(as_float) | (as_float != np.round(as_float)))
        if bad.size:
            row = int(bad[0])
            raise ValueError(f"row {row}: {name} = {arr[row].item()!r} is not an integer index")
        out = as_float.astype(np.int64)
    neg = np.flatnonzero(out < 0)
    if neg.size:
        row = int(neg[0])
        raise ValueError(f"row {row}: {name} = {out[row]} is negative")
    return out


def _as_bool(arr: np.ndarray, name: str) -> BoolArray:
    if arr.dtype == bool:
        return arr
    bad = np.flatnonzero(~np.isin(arr, [0, 1]))
    if bad.size:
        row = int(bad[0])
        raise ValueError(f"row {row}: {name} = {arr[row].item()!r} is not a boolean")
    return arr.astype(bool)
