"""How long each of the lecture's notebooks takes to run top to bottom (the README's "under two minutes").

``make bench-notebooks`` runs every notebook of ``examples/notebooks`` with ``execute.py`` (forced,
so nothing is read back), at the full budget or the test suite's small one (``--quick``), and
prints the seconds beside the 120 s target. ``--cold`` empties numba's cache for the run first
(a new user's first run compiles every kernel). The test suite only checks that each notebook runs.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 120.0


def runner():
    spec = importlib.util.spec_from_file_location(
        "bellkit_notebooks", ROOT / "examples" / "notebooks" / "execute.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the test suite's small budgets")
    parser.add_argument(
        "--cold", action="store_true", help="an empty numba cache (NUMBA_CACHE_DIR) for the run"
    )
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="bellkit-cold-numba-")
    nb = runner()
    rows = []
    print(
        f"machine: {platform.processor()}, {os.cpu_count()} cores; budget {'small' if args.quick else 'full'}"
    )
    for source in nb.sources():
        _, seconds = nb.execute(source, small=args.quick, force=True)
        verdict = "met" if seconds < TARGET_S else "MISSED"
        print(f"{source.stem:<20} {seconds:7.1f} s   target < {TARGET_S:g} s   {verdict}")
        rows.append({"notebook": source.stem, "seconds": seconds, "met": seconds < TARGET_S})
    if args.json:
        Path(args.json).write_text(
            json.dumps({"quick": args.quick, "cold": args.cold, "rows": rows}, indent=1) + "\n"
        )


if __name__ == "__main__":
    main()
