"""``bellkit view``: serve the interactive explorer of the lecture on localhost."""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Any

from bellkit._interrupt import handled


def add_parser(sub: Any) -> None:
    """Register ``view``."""
    p = sub.add_parser(
        "view",
        help="the lecture in the browser: step value iteration, edit rewards, watch Q-learning",
        description="Start a local web server with an interactive explorer: value iteration one "
        "Bellman backup at a time, gamma and slip sliders, rewards edited by clicking a cell, "
        "Q-learning frames and bandit curves. Every number comes from bellkit's planners and "
        "learners through a JSON API (docs: bellkit view). Needs the 'view' extra. Ctrl-C stops it.",
    )
    p.add_argument(
        "model",
        metavar="MODEL",
        nargs="?",
        default=None,
        help="model to open with (robot-line, gridworld-5x5, FrozenLake-v1, ...; default robot-line)",
    )
    p.add_argument("--port", type=int, default=8765, help="port (0: any free one)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser window")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``bellkit view``."""
    from bellkit.view import api
    from bellkit.view.server import serve

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be in [0, 65535], got {args.port}")
    if args.model is not None:
        try:
            api.plan({"model": args.model})  # the same checks the page's first request meets
        except api.RequestError as exc:
            raise ValueError(f"MODEL {args.model!r}: {exc}") from None
    with contextlib.suppress(KeyboardInterrupt):  # uvicorn has shut down; Ctrl-C is how one stops it
        serve(args.model, args.host, args.port, open_browser=not args.no_browser)
    handled()  # that Ctrl-C was the normal stop, not an interrupt of the command
    print("bellkit view: stopped", file=sys.stderr)
    return 0
