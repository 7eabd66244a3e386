"""Training logs: a CSV file, TensorBoard scalars, and a progress bar, fed the same rows."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from types import TracebackType
from typing import IO, Any

COLUMNS = (
    "step",
    "wall_s",
    "episodes",
    "recent_return",
    "loss",
    "epsilon",
    "steps_per_s",
    "eval_return",
    "eval_std",
)


class Monitor:
    """Writes one row per log interval to ``progress.csv`` and to TensorBoard event files.

    Args:
        log_dir: Folder for ``progress.csv`` and the event files; created if missing.
        tensorboard: Also write TensorBoard scalars (needs ``tensorboardX``, part of ``bellkit[deep]``).
        append: Keep the rows already in ``progress.csv`` (a resumed run).
    """

    def __init__(self, log_dir: str | Path, *, tensorboard: bool = True, append: bool = False) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        path = self.log_dir / "progress.csv"
        fresh = not (append and path.exists())
        self._file: IO[str] = path.open("w" if fresh else "a", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=COLUMNS)
        if fresh:
            self._csv.writeheader()
        self._tb: Any = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(str(self.log_dir))

    def write(self, row: dict[str, float]) -> None:
        """Record one row (missing columns stay empty; NaN values are left out of TensorBoard)."""
        self._csv.writerow({k: ("" if k not in row or _nan(row[k]) else row[k]) for k in COLUMNS})
        self._file.flush()
        if self._tb is not None:
            step = int(row["step"])
            for k, v in row.items():
                if k != "step" and not _nan(v):
                    self._tb.add_scalar(f"dqn/{k}", float(v), step)
            self._tb.flush()

    def close(self) -> None:
        """Flush and close the files."""
        self._file.close()
        if self._tb is not None:
            self._tb.close()

    def __enter__(self) -> Monitor:
        """Use as a context manager."""
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close the files."""
        self.close()


def _nan(v: float) -> bool:
    return isinstance(v, float) and math.isnan(v)
