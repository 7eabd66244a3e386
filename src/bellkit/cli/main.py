"""The ``bellkit`` command: parses arguments, calls the library, prints tables, writes files."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from bellkit import __version__


def build_parser() -> argparse.ArgumentParser:
    """The argument parser for every subcommand."""
    from bellkit.cli import bandit, dqn, estimate, learn, solve, sweep, tour

    parser = argparse.ArgumentParser(
        prog="bellkit",
        description="Classic reinforcement learning: bandits, finite MDPs, planning, Q-learning.",
    )
    parser.add_argument("--version", action="version", version=f"bellkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    solve.add_parser(sub)
    learn.add_parser(sub)
    estimate.add_parsers(sub)
    bandit.add_parser(sub)
    dqn.add_parser(sub)
    sweep.add_parser(sub)
    tour.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args))
    except (ValueError, TypeError, KeyError, FileNotFoundError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"bellkit {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
