"""The command line's one output layer: strict JSON, untruncated tables, progress on stderr, safe files.

- :func:`emit_json` writes exactly one RFC 8259 document to stdout: NaN and infinities become
  ``null``, numpy values become plain numbers and lists.
- :func:`console` prints tables and notes; when the stream is not a terminal it is wide enough that
  nothing is cut (no ``…``).
- :func:`show_progress` decides whether bars and spinners appear (on stderr, only when it is a
  terminal, unless ``--progress`` asks), and :func:`status` is a spinner that obeys it.
- :func:`safe_streams` makes stdout and stderr write what their encoding cannot hold (a terminal or
  ``PYTHONIOENCODING=ascii``): ``±`` becomes ``+/-``, an arrow ``->``, anything else a
  backslash escape, so a result is never lost to a ``UnicodeEncodeError``.
- :func:`check_output` checks a file argument before any long work starts; :func:`atomic_output`
  writes it without destroying what was there (both from :mod:`bellkit._files`: regular files are
  replaced atomically, symlinks followed, devices and FIFOs written through).
"""

from __future__ import annotations

import codecs
import contextlib
import sys
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np

from bellkit._files import atomic_output, check_output
from bellkit._json import dumps, jsonable
from bellkit.specs import parse_kwargs

__all__ = [
    "ASCII_FALLBACK",
    "atomic_output",
    "check_output",
    "console",
    "emit_json",
    "fmt_number",
    "jsonable",
    "parse_kwargs",
    "safe_streams",
    "show_progress",
    "status",
]

#: What a character bellkit prints becomes where the stream's encoding cannot hold it.
ASCII_FALLBACK = {
    "±": "+/-",
    "×": "x",
    "…": "...",
    "—": "-",
    "–": "-",
    "≤": "<=",
    "≥": ">=",
    "≈": "~",
    "→": "->",
    "←": "<-",
    "↑": "^",
    "↓": "v",
    "■": "#",
    "·": ".",
    "µ": "u",
    "π": "pi",
    "γ": "gamma",
    "ε": "epsilon",
    "α": "alpha",
}
_ERRORS = "bellkit-ascii"


def _fallback(err: UnicodeError) -> tuple[str, int]:
    if not isinstance(err, UnicodeEncodeError):
        raise err
    bad = err.object[err.start : err.end]
    text = "".join(ASCII_FALLBACK.get(ch, ch.encode("ascii", "backslashreplace").decode()) for ch in bad)
    return text, err.end


codecs.register_error(_ERRORS, _fallback)


def safe_streams() -> None:
    """Make stdout and stderr replace what their encoding cannot hold (see :data:`ASCII_FALLBACK`).

    The one rule for every command: called once by ``bellkit``'s ``main`` before anything prints.
    A stream that cannot be reconfigured (a test's capture buffer) is left as it is.
    """
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None and getattr(stream, "errors", None) in ("strict", None):
            with contextlib.suppress(ValueError, OSError):
                reconfigure(errors=_ERRORS)


#: The width of a console that is not a terminal: wide enough that no table or line is truncated.
_PIPE_WIDTH = 100_000


def console(stderr: bool = False) -> Any:
    """A rich console on stdout (or stderr); not a terminal: no colour codes and no truncation."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    tty = stream.isatty()
    return Console(
        file=stream,
        stderr=stderr,
        highlight=False,
        width=None if tty else _PIPE_WIDTH,
        soft_wrap=not tty,
    )


def print_table(
    title: str,
    columns: Sequence[str],
    rows: Iterable[Sequence[str]],
    *,
    left: Iterable[str] = (),
    header: bool = True,
    edge: bool = True,
    names_rows: bool = False,
    out: Any = None,
) -> None:
    """Print one table of the CLI: every command's tables are this one helper's.

    Args:
        title: The caption, left-justified above the table.
        columns: The column names.
        rows: One sequence of cells per row.
        left: The columns justified left (the others are numbers, justified right).
        header: Whether to show the column names.
        edge: Whether to draw the table's outer border.
        names_rows: The first column names the rows (shown bold).
        out: The console (default :func:`console`); a cell too wide for a terminal wraps, never cut.
    """
    from rich.table import Table

    lefts = set(left)
    table = Table(title=title, title_justify="left", show_header=header, show_edge=edge)
    for i, col in enumerate(columns):
        style = "bold" if names_rows and i == 0 else None
        table.add_column(col, justify="left" if col in lefts else "right", overflow="fold", style=style)
    for row in rows:
        table.add_row(*row)
    (out or console()).print(table)


def fmt_number(x: float, digits: int) -> str:
    """``x`` with at most ``digits`` decimals and no trailing zeros (``0.009``, ``1``, ``89.1``)."""
    text = np.format_float_positional(float(x), precision=digits, unique=True, trim="-")
    return "0" if text in ("-0", "0.") else text


def emit_json(document: Any, indent: int | None = None) -> None:
    """Write one strict RFC 8259 JSON document (and a newline) to stdout."""
    text = dumps(document, indent=indent)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def show_progress(requested: bool | None) -> bool:
    """Whether to show progress: ``--progress`` (True), ``--no-progress`` (False), else if stderr is a tty."""
    if requested is not None:
        return requested
    return sys.stderr.isatty()


@contextlib.contextmanager
def status(requested: bool | None, message: str) -> Iterator[Any]:
    """A spinner with ``message`` on stderr while the block runs (when progress is shown).

    Yields an object with ``update(message)`` (a no-op when hidden).
    """
    if not show_progress(requested):
        yield _NoStatus()
        return
    if not sys.stderr.isatty():  # asked for on a pipe or a file: plain lines, not a spinner
        line = _PlainStatus(message)
        yield line
        line.done()
        return
    with console(stderr=True).status(message) as spinner:
        yield spinner


class _NoStatus:
    def update(self, *_: Any, **__: Any) -> None:
        """Nothing to update."""


class _PlainStatus:
    """A spinner's messages as plain lines on stderr (``--progress`` where stderr is no terminal)."""

    def __init__(self, message: str) -> None:
        import time

        self.message, self.start = message, time.monotonic()
        print(f"{message} ...", file=sys.stderr, flush=True)

    def update(self, message: str = "", *_: Any, **__: Any) -> None:
        """Write the new message as a line."""
        if message and message != self.message:
            self.message = message
            print(f"{message} ...", file=sys.stderr, flush=True)

    def done(self) -> None:
        """The closing line, with the seconds it took."""
        import time

        print(f"{self.message}: done ({time.monotonic() - self.start:.1f} s)", file=sys.stderr, flush=True)
