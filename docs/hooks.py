"""mkdocs hook: the "How bellkit compares" page is benchmarks/README.md, read at build time.

The benchmark tables live beside the scripts that produce them; the site shows the same file, so the
two cannot drift apart.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- benchmarks/README.md is inserted here at build time -->"


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace the marker on compare.md with the benchmark tables."""
    if page.file.src_uri != "compare.md":
        return markdown
    text = (ROOT / "benchmarks" / "README.md").read_text()
    text = re.sub(r"^# .*\n", "", text, count=1)  # the page has its own title
    return markdown.replace(MARKER, text)
