"""``bellkit tour``: the lecture, runnable end to end, written up as a report (Markdown and HTML)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bellkit.tour.report import Section, write_report
from bellkit.tour.sections import SECTIONS

TITLE = "bellkit tour: the lecture on reinforcement learning, computed"


@dataclass(frozen=True)
class TourResult:
    """What the tour produced.

    Attributes:
        sections: The sections run, in order.
        markdown: Path of ``report.md``.
        html: Path of ``report.html`` (self-contained).
        seconds: Wall time.
    """

    sections: tuple[Section, ...]
    markdown: Path
    html: Path
    seconds: float


def run_tour(
    out: str | Path = "bellkit-tour",
    sections: Sequence[int] | None = None,
    quick: bool = False,
    progress: bool = True,
) -> TourResult:
    """Run the tour's sections (all by default) and write the report into ``out``.

    Args:
        out: Report folder (created): ``report.md``, ``figures/``, ``report.html``.
        sections: Section numbers 1..7 to run (default: all).
        quick: Small budgets (seconds instead of minutes), as the test suite uses.
        progress: Show a progress bar per section.

    Raises:
        ValueError: For a section number outside 1..7.
    """
    chosen = list(range(1, len(SECTIONS) + 1)) if not sections else list(sections)
    bad = [n for n in chosen if not 1 <= n <= len(SECTIONS)]
    if bad:
        raise ValueError(f"section {bad[0]} does not exist; the tour has sections 1..{len(SECTIONS)}")
    start = time.perf_counter()
    done: list[Section] = []
    from rich.progress import BarColumn, TaskID, TextColumn, TimeElapsedColumn

    from bellkit._progress import progress_bar

    with progress_bar(
        TextColumn("{task.description:<48}"),
        BarColumn(),
        TextColumn("{task.fields[step]:<28}"),
        TimeElapsedColumn(),
        disable=not progress,
        transient=False,
    ) as bar:
        for n in chosen:
            fn = SECTIONS[n - 1]
            doc = (fn.__doc__ or fn.__name__).strip().splitlines()[0]
            task = bar.add_task(f"{n}. {doc}", total=None, step="")

            def tick(step: str, task: TaskID = task) -> None:
                bar.update(task, step=step, advance=1)

            t0 = time.perf_counter()
            sec = fn(quick, tick)
            sec.seconds = time.perf_counter() - t0
            bar.update(task, total=1, completed=1, step=f"done in {sec.seconds:.1f} s")
            done.append(sec)
    md, page = write_report(done, out, TITLE)
    return TourResult(tuple(done), md, page, time.perf_counter() - start)
