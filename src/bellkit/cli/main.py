"""The ``bellkit`` command: parses arguments, calls the library, prints tables, writes files.

This is the command line's one error boundary. A user error (bad input, a missing or unreadable
file, an unknown env id, a directory where a file goes, an infeasible problem: ``ValueError`` and
``OSError`` with their subclasses, and a missing optional extra) prints one line
``bellkit <cmd>: error: ...`` on stderr and exits 2; Ctrl-C prints one line and exits 130; anything
else is a bug and shows its traceback. See docs/errors-and-output.md.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
import zipfile
from collections.abc import Iterator, Sequence
from typing import Any

from bellkit._extras import missing_extra
from bellkit._interrupt import abandoned, handled, install, kept, requested
from bellkit._version import __version__

#: Exit status of a user error (as argparse's own).
EXIT_USAGE = 2
#: Exit status after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130


class HelpFormatter(argparse.HelpFormatter):
    """Shows every option's default and no reStructuredText markup (double backticks)."""

    def _format_action(self, action: argparse.Action) -> str:
        # argparse leaves out the help line of an option without help text, default and all
        shown = action.default is not None and action.default is not argparse.SUPPRESS
        if action.help is None and action.option_strings and action.nargs != 0 and shown:
            action.help = "(default: %(default)s)"
        return super()._format_action(action)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            action.option_strings
            and "default" not in text
            and action.default is not None
            and action.default is not argparse.SUPPRESS
            and action.default is not False
            and action.nargs != 0
        ):
            text += " (default: %(default)s)"
        return text

    def format_help(self) -> str:
        """The help text without RST double backticks."""
        return super().format_help().replace("``", "")


def _parsers(parser: argparse.ArgumentParser) -> Iterator[tuple[argparse.ArgumentParser, bool]]:
    """Every parser below ``parser`` (itself included) and whether it is a leaf (a command that runs)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    yield parser, not subs
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):
            yield from _parsers(child)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser for every subcommand."""
    from bellkit.cli import bandit, dqn, estimate, learn, ope, pomdp, solve, sweep, tour, view

    parser = argparse.ArgumentParser(
        prog="bellkit",
        description="Classic reinforcement learning: bandits, finite MDPs, planning, Q-learning.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"bellkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    solve.add_parser(sub)
    learn.add_parser(sub)
    estimate.add_parsers(sub)
    ope.add_parser(sub)
    pomdp.add_parser(sub)
    bandit.add_parser(sub)
    dqn.add_parser(sub)
    sweep.add_parser(sub)
    tour.add_parser(sub)
    view.add_parser(sub)
    for p, leaf in _parsers(parser):
        p.formatter_class = HelpFormatter
        for action in p._actions:  # a subcommand without a description shows its one-line help
            if isinstance(action, argparse._SubParsersAction):
                helps = {a.dest: a.help for a in action._choices_actions}
                for name, child in action.choices.items():
                    if child.description is None and helps.get(name):
                        child.description = f"{child.prog}: {helps[name]}."
        if leaf and p is not parser:
            group = p.add_mutually_exclusive_group()
            group.add_argument(
                "--progress",
                dest="progress",
                action="store_const",
                const=True,
                default=None,
                help="show progress on stderr even when it is not a terminal",
            )
            group.add_argument(
                "--no-progress",
                dest="progress",
                action="store_const",
                const=False,
                help="no progress bars or spinners (default: shown when stderr is a terminal)",
            )
    return parser


def _command(args: argparse.Namespace) -> str:
    sub = getattr(args, "dqn_command", None) or getattr(args, "pomdp_command", None)
    return f"{args.command} {sub}" if sub else str(args.command)


@contextlib.contextmanager
def _warnings_as_notes(command: str) -> Iterator[None]:
    """Show each warning as one line ``bellkit <cmd>: warning: ...`` on stderr.

    Python's own format adds the file and line that raised it and then that line's source, which
    reads as a crash to a user of the command line; the message is what they need.
    """

    def show(
        message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None
    ) -> None:
        text = " ".join(str(message).split())
        where = "" if category in (UserWarning, RuntimeWarning) else f" ({category.__name__})"
        print(f"bellkit {command}: warning{where}: {text}", file=sys.stderr if file is None else file)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message for a user error, or ``None`` when ``exc`` is a bug."""
    missing = missing_extra(exc)
    if missing is not None:
        return str(missing)
    if isinstance(exc, OSError) and not isinstance(exc, zipfile.BadZipFile):
        if exc.filename is not None and exc.strerror:
            return f"{exc.filename}: {exc.strerror}"
        return str(exc)
    if isinstance(exc, (ValueError, zipfile.BadZipFile)):
        return str(exc)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 finished with a warning, 2 bad input)."""
    if sys.stderr is None:  # stderr closed (``2>&-``): notes and progress have nowhere to go
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 (open for the life of the process)
    if sys.stdout is None:  # started with stdout closed (``>&-``): Python gives None, nothing can print
        if sys.stderr is not None:
            print(
                "bellkit: error: standard output is closed; redirect it (to a file or /dev/null)",
                file=sys.stderr,
            )
        return EXIT_USAGE
    from bellkit.cli.output import safe_streams

    safe_streams()  # an ASCII terminal gets "+/-" for "±": a result is never lost to its encoding
    install()  # every Ctrl-C is recorded, even one a library's callback swallows
    handled()  # from this command on (main may run more than once in a process: the tests)
    try:
        parser = build_parser()  # imports every command's module: Ctrl-C may come meanwhile
    except KeyboardInterrupt:
        print("bellkit: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        with _warnings_as_notes(_command(args)):
            status = int(args.run(args))
        if requested():  # a Ctrl-C that a library swallowed: the work went on, but the user said stop
            raise KeyboardInterrupt
        return status
    except KeyboardInterrupt:
        notes = "".join(f"; {note}" for note in kept())  # what is safe on disk, and how to go on
        print(f"bellkit {_command(args)}: interrupted{notes}", file=sys.stderr)
        if abandoned():  # compiled work still runs in a helper thread: do not wait for it, or
            sys.stdout.flush()  # tear XLA or numba down under it at interpreter exit
            sys.stderr.flush()
            os._exit(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader (head, less) went away: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except Exception as exc:
        message = user_error_message(exc)
        if message is None:
            raise
        line = " ".join(message.split())  # one line, whatever the exception held
        print(f"bellkit {_command(args)}: error: {line}", file=sys.stderr)
        return EXIT_USAGE


def run() -> Any:  # pragma: no cover - the console script and python -m bellkit
    """Exit with :func:`main`'s status."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    run()
