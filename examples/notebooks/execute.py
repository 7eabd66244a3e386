"""Run the lecture's notebooks top to bottom and keep what they printed, for the tests and the docs.

The notebooks are jupytext percent-format ``.py`` files (``NN-topic.py`` beside this script).
Each is read with jupytext, run by nbclient in a kernel of this interpreter (so of the project's
venv), and written with its outputs to ``docs/notebooks/NN-topic.ipynb``, which the docs site
renders (mkdocs-jupyter). A notebook is run again only when its text, bellkit's source or the
budget changed: the written notebook records a digest of the three, so ``make docs`` and the
test suite in one ``make test`` run each notebook once. A failing cell raises
:class:`NotebookError`, naming the notebook and the cell.

Run ``python examples/notebooks/execute.py`` (``--quick`` for the test suite's budgets,
``--force`` to run even what is up to date).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
OUT = ROOT / "docs" / "notebooks"
QUICK_ENV = "BELLKIT_QUICK"
"""``BELLKIT_QUICK=1`` makes each notebook use its small budget (the test suite sets it)."""
CELL_TIMEOUT = 600


class NotebookError(RuntimeError):
    """A notebook's cell raised; the message names the notebook and shows the error."""


def sources() -> list[Path]:
    """The notebooks, in lecture order."""
    return sorted(HERE.glob("[0-9][0-9]-*.py"))


def quick() -> bool:
    """Whether the small budgets are asked for (``BELLKIT_QUICK=1``)."""
    return os.environ.get(QUICK_ENV, "") == "1"


def digest(source: Path, small: bool) -> str:
    """What a run's outputs depend on: the notebook's text, bellkit's source, and the budget."""
    h = hashlib.sha256()
    h.update(source.read_bytes())
    h.update(b"quick" if small else b"full")
    for path in sorted((ROOT / "src" / "bellkit").rglob("*.py")):
        h.update(str(path.relative_to(ROOT)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def target(source: Path) -> Path:
    """Where the executed notebook of ``source`` is written."""
    return OUT / f"{source.stem}.ipynb"


def up_to_date(source: Path, small: bool) -> bool:
    """Whether ``source`` was already run with these inputs (and passed)."""
    import nbformat

    out = target(source)
    if not out.is_file():
        return False
    try:
        nb = nbformat.read(out, as_version=4)
    except Exception:  # a partial or foreign file: run again
        return False
    return bool(nb.metadata.get("bellkit", {}).get("digest") == digest(source, small))


def execute(source: Path, small: bool | None = None, force: bool = False) -> tuple[Path, float]:
    """Run ``source`` unless it is up to date; return the executed notebook's path and the seconds.

    Raises:
        NotebookError: If a cell raised (nothing is written then).
    """
    import jupytext
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    small = quick() if small is None else small
    if not force and up_to_date(source, small):
        return target(source), 0.0
    nb = jupytext.read(source)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    env = {
        **os.environ,
        QUICK_ENV: "1" if small else "0",
        "MPLBACKEND": "module://matplotlib_inline.backend_inline",
    }
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(HERE)}},
    )
    start = time.perf_counter()
    try:
        client.execute(env=env)
    except CellExecutionError as err:
        raise NotebookError(f"{source.name}: a cell failed\n{err}") from None
    seconds = time.perf_counter() - start
    nb.metadata["bellkit"] = {"digest": digest(source, small), "quick": small, "seconds": round(seconds, 1)}
    OUT.mkdir(parents=True, exist_ok=True)
    tmp = target(source).with_suffix(f".{os.getpid()}.tmp")
    nbformat.write(nb, tmp)
    tmp.replace(target(source))  # atomic: a reader sees the old notebook or the new one
    return target(source), seconds


def main(argv: list[str] | None = None) -> int:
    """Run the notebooks named (default: all) and print each one's time."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="notebook stems, e.g. 02-robot-line (default: all)")
    parser.add_argument("--quick", action="store_true", help="the test suite's small budgets")
    parser.add_argument("--force", action="store_true", help="run even the notebooks that are up to date")
    args = parser.parse_args(argv)
    chosen = [s for s in sources() if not args.names or s.stem in args.names]
    unknown = set(args.names) - {s.stem for s in chosen}
    if unknown:
        print(f"unknown notebooks: {', '.join(sorted(unknown))}", file=sys.stderr)
        return 2
    for source in chosen:
        try:
            path, seconds = execute(source, small=args.quick or quick(), force=args.force)
        except NotebookError as err:
            print(err, file=sys.stderr)
            return 1
        note = f"{seconds:.1f} s" if seconds else "up to date"
        print(f"{source.name}: {note} -> {path.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
