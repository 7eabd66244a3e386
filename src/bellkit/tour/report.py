"""The tour's report: sections of paragraphs, tables and figures, as Markdown and as HTML.

The HTML page is self-contained: figures are embedded as base64 PNG, nothing is loaded from outside.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bellkit._files import atomic_output


@dataclass
class Table:
    """A table: a header row and rows of cells (already formatted)."""

    header: list[str]
    rows: list[list[str]]
    caption: str = ""


@dataclass
class Figure:
    """A PNG figure with a caption."""

    name: str
    png: bytes
    caption: str


@dataclass
class Section:
    """One section of the tour: blocks in order, and a one-line summary for the terminal."""

    number: int
    title: str
    blocks: list[str | Table | Figure] = field(default_factory=list)
    summary: str = ""
    seconds: float = 0.0

    def text(self, paragraph: str) -> None:
        """Add a paragraph (Markdown inline syntax: ``code`` and **bold**)."""
        self.blocks.append(paragraph)

    def table(self, header: list[str], rows: list[list[Any]], caption: str = "") -> None:
        """Add a table."""
        self.blocks.append(Table(header, [[str(c) for c in r] for r in rows], caption))

    def figure(self, fig: Any, name: str, caption: str) -> None:
        """Add a matplotlib figure (rendered to PNG and closed)."""
        import matplotlib.pyplot as plt

        buf = io.BytesIO()
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        self.blocks.append(Figure(name, buf.getvalue(), caption))


#: Where ``bellkit view`` serves the interactive explorer by default.
VIEW_URL = "http://127.0.0.1:8765/"
_VIEW_NOTE = (
    "To watch these tables move, run `bellkit view` and open {link}: value iteration one Bellman "
    "backup at a time on the robot's line, rewards edited by clicking a cell, gamma and slip "
    "sliders, Q-learning's frames (the alpha = 1 story is one button) and bandit curves, every "
    'number from the same planners and learners as this report (docs: the page "bellkit view").'
)


def to_markdown(sections: list[Section], title: str, figure_dir: str = "figures") -> str:
    """The report as Markdown, figures referenced as ``figures/NAME.png``."""
    out = [f"# {title}", "", _VIEW_NOTE.format(link=f"[{VIEW_URL}]({VIEW_URL})"), ""]
    for s in sections:
        out += [f"## {s.number}. {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, str):
                out += [b, ""]
            elif isinstance(b, Table):
                if b.caption:
                    out += [f"*{b.caption}*", ""]
                out.append("| " + " | ".join(b.header) + " |")
                out.append("|" + "|".join("---" for _ in b.header) + "|")
                out += ["| " + " | ".join(r) + " |" for r in b.rows]
                out.append("")
            else:
                out += [f"![{b.caption}]({figure_dir}/{b.name}.png)", "", f"*{b.caption}*", ""]
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape, then render ``code`` and **bold**."""
    parts = text.split("`")
    rendered = []
    for i, part in enumerate(parts):
        if i % 2:
            rendered.append(f"<code>{html.escape(part)}</code>")
        else:
            chunks = html.escape(part).split("**")
            rendered.append("".join(f"<strong>{c}</strong>" if j % 2 else c for j, c in enumerate(chunks)))
    return "".join(rendered)


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 58rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; }
table { border-collapse: collapse; margin: 0.5rem 0 1.2rem; font-size: 0.92rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.6rem; text-align: right; }
th { background: #f3f3f3; }
td:first-child, th:first-child { text-align: left; }
figure { margin: 1rem 0; } img { max-width: 100%; } figcaption { color: #555; font-size: 0.9rem; }
code { background: #f3f3f3; padding: 0 0.2rem; }
"""


def to_html(sections: list[Section], title: str) -> str:
    """The report as one HTML page with every figure embedded."""
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8"><link rel="icon" href="data:,">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        '<p class="view">'
        + _inline(_VIEW_NOTE.format(link="@@LINK@@")).replace(
            "@@LINK@@", f'<a id="view-link" href="{VIEW_URL}">{VIEW_URL}</a>'
        )
        + "</p>",
    ]
    for s in sections:
        out.append(f'<h2 id="section-{s.number}">{s.number}. {html.escape(s.title)}</h2>')
        for b in s.blocks:
            if isinstance(b, str):
                out.append(f"<p>{_inline(b)}</p>")
            elif isinstance(b, Table):
                cap = f"<caption>{_inline(b.caption)}</caption>" if b.caption else ""
                head = "".join(f"<th>{_inline(h)}</th>" for h in b.header)
                body = "".join(
                    "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in b.rows
                )
                out.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
            else:
                data = base64.b64encode(b.png).decode()
                out.append(
                    f'<figure><img alt="{html.escape(b.caption)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{_inline(b.caption)}</figcaption></figure>"
                )
    out.append("</body></html>")
    return "\n".join(out)


def write_report(sections: list[Section], folder: str | Path, title: str) -> tuple[Path, Path]:
    """Write ``report.md`` (+ ``figures/``) and ``report.html`` into ``folder``."""
    out = Path(folder)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    for s in sections:
        for b in s.blocks:
            if isinstance(b, Figure):
                with atomic_output(figs / f"{b.name}.png") as tmp:
                    tmp.write_bytes(b.png)
    md, page = out / "report.md", out / "report.html"
    for path, text in ((md, to_markdown(sections, title)), (page, to_html(sections, title))):
        with atomic_output(path) as tmp:
            tmp.write_text(text)
    return md, page
