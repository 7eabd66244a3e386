"""Progress bars for long library calls: always on stderr, so stdout stays for results (and JSON).

In Jupyter, rich draws a bar in one output widget (ipywidgets) that it redraws in place, so a cell
holds one bar however often it updates; there the bar is drawn once more as it stops, so that the
widget ends on the final count rather than the last periodic redraw.

When stderr is neither a terminal nor Jupyter (a pipe, a file, a CI log) and progress was asked for,
rich would draw nothing; the bar then writes plain lines instead, ``description: 1,234/10,000 (12%)``,
at most one every :data:`PLAIN_EVERY_S` seconds and once more when it stops.
"""

from __future__ import annotations

import time
from typing import Any

__all__ = ["PLAIN_EVERY_S", "progress_bar"]

#: Seconds between two plain progress lines (stderr not a terminal).
PLAIN_EVERY_S = 2.0


def progress_bar(*columns: Any, **kwargs: Any) -> Any:
    """A ``rich.progress.Progress`` drawing on stderr (the default columns when none are given)."""
    from rich.console import Console
    from rich.progress import Progress

    console = Console(stderr=True, highlight=False)
    plain = not console.is_terminal and not console.is_jupyter

    class _Progress(Progress):
        def __init__(self, *args: Any, **kw: Any) -> None:
            super().__init__(*args, **kw)
            self._last = 0.0
            self._shown: dict[Any, float] = {}

        def _lines(self, force: bool = False) -> None:
            now = time.monotonic()
            if not plain or self.disable or (not force and now - self._last < PLAIN_EVERY_S):
                return
            self._last = now
            for task in self.tasks:
                if self._shown.get(task.id) == task.completed:
                    continue  # a line only for what moved since the last one
                self._shown[task.id] = task.completed
                total = f"/{task.total:,.0f} ({task.percentage:.0f}%)" if task.total else ""
                console.file.write(f"{task.description}: {task.completed:,.0f}{total}\n")
            console.file.flush()

        def update(self, *args: Any, **kw: Any) -> None:
            super().update(*args, **kw)
            self._lines()

        def advance(self, *args: Any, **kw: Any) -> None:
            super().advance(*args, **kw)
            self._lines()

        def stop(self) -> None:
            if self.live.is_started and self.console.is_jupyter:
                self.refresh()  # rich's Live does not redraw on stop in Jupyter
            self._lines(force=True)
            super().stop()

    return _Progress(*columns, console=console, **kwargs)
