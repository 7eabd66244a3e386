"""mkdocs hooks: the benchmark tables and the lecture's notebooks, both read at build time.

- The "How bellkit compares" page is benchmarks/README.md: the tables live beside the scripts that
  produce them, and the site shows the same file, so the two cannot drift apart.
- Before the build, every notebook of ``examples/notebooks/`` is run (``execute.py`` there) into
  ``docs/notebooks/``, unless it is up to date, and mkdocs-jupyter renders what it printed. A
  failing cell fails the build.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- benchmarks/README.md is inserted here at build time -->"


def _notebook_runner() -> Any:
    path = ROOT / "examples" / "notebooks" / "execute.py"
    spec = importlib.util.spec_from_file_location("bellkit_notebooks", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def on_pre_build(config: Any) -> None:
    """Run the notebooks that changed (``BELLKIT_QUICK=1``: with their small budgets)."""
    runner = _notebook_runner()
    for source in runner.sources():
        runner.execute(source)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace the marker on compare.md with the benchmark tables."""
    if page.file.src_uri != "compare.md":
        return markdown
    text = (ROOT / "benchmarks" / "README.md").read_text()
    text = re.sub(r"^# .*\n", "", text, count=1)  # the page has its own title
    return markdown.replace(MARKER, text)
