"""Progress bars for long library calls: always on stderr, so stdout stays for results (and JSON)."""

from __future__ import annotations

from typing import Any

__all__ = ["progress_bar"]


def progress_bar(*columns: Any, **kwargs: Any) -> Any:
    """A ``rich.progress.Progress`` drawing on stderr (the default columns when none are given)."""
    from rich.console import Console
    from rich.progress import Progress

    return Progress(*columns, console=Console(stderr=True, highlight=False), **kwargs)
