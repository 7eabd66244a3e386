"""``bellkit tour``: walk the lecture section by section and write a report (Markdown + HTML)."""

from __future__ import annotations

import argparse
from typing import Any

from bellkit.cli.output import check_output, console, emit_json, show_progress


def add_parser(sub: Any) -> None:
    """Register ``tour``."""
    p = sub.add_parser(
        "tour", help="the lecture end to end: bandits to DQN, written up as a report", description=__doc__
    )
    p.add_argument("--out", default="bellkit-tour", help="report folder (default: bellkit-tour)")
    p.add_argument(
        "--section",
        type=int,
        action="append",
        default=None,
        metavar="N",
        help="run only section N (1-7); repeatable",
    )
    p.add_argument("--quick", action="store_true", help="small budgets (seconds), as the tests use")
    p.add_argument(
        "--seed", type=int, default=0, help="accepted for symmetry; every section is seeded with 0"
    )
    p.add_argument("--format", choices=["table", "json"], default="table")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the tour and print a short summary."""
    from pathlib import Path

    from bellkit.tour import run_tour

    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise ValueError(f"--out {args.out!r} is a file; the tour writes a folder")
    check_output(str(Path(args.out) / "report.html") if Path(args.out).is_dir() else None, "--out")

    res = run_tour(args.out, sections=args.section, quick=args.quick, progress=show_progress(args.progress))
    if args.format == "json":
        emit_json(
            {
                "sections": [
                    {"number": s.number, "title": s.title, "summary": s.summary, "seconds": s.seconds}
                    for s in res.sections
                ],
                "markdown": str(res.markdown),
                "html": str(res.html),
                "seconds": res.seconds,
            }
        )
        return 0
    from rich.markup import escape

    out = console()
    for s in res.sections:
        out.print(f"[bold]{s.number}. {escape(s.title)}[/bold] ({s.seconds:.1f} s): {escape(s.summary)}")
    html, markdown = escape(str(res.html)), escape(str(res.markdown))
    out.print(f"report: {html} (self-contained) and {markdown}; {res.seconds:.1f} s in all")
    out.print("explore it interactively: bellkit view (the page opens in your browser)")
    return 0
