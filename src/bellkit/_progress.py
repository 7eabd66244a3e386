"""Progress bars for long library calls: always on stderr, so stdout stays for results (and JSON).

In Jupyter, rich draws a bar in one output widget (ipywidgets) that it redraws in place, so a cell
holds one bar however often it updates; there the bar is drawn once more as it stops, so that the
widget ends on the final count rather than the last periodic redraw.
"""

from __future__ import annotations

from typing import Any

__all__ = ["progress_bar"]


def progress_bar(*columns: Any, **kwargs: Any) -> Any:
    """A ``rich.progress.Progress`` drawing on stderr (the default columns when none are given)."""
    from rich.console import Console
    from rich.progress import Progress

    class _Progress(Progress):
        def stop(self) -> None:
            if self.live.is_started and self.console.is_jupyter:
                self.refresh()  # rich's Live does not redraw on stop in Jupyter
            super().stop()

    return _Progress(*columns, console=Console(stderr=True, highlight=False), **kwargs)
