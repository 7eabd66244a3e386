"""bellkit's POMDP solvers beside pomdp-solve (exact) and SARSOP (bounded), in the same run.

Build the peers from their repositories first (their licences are not ours; nothing of theirs is
shipped): pomdp-solve (``./configure && make``, C; after a fresh clone ``make ACLOCAL=: AUTOCONF=:
AUTOMAKE=: AUTOHEADER=: MAKEINFO=:`` skips regenerating its build files) and SARSOP (``cd src &&
make``, C++; GCC 10 and later need ``-fcommon`` added to its ``CFLAGS``). Then

    python benchmarks/pomdp.py --pomdp-solve-bin PATH --pomdp-solve-files DIR --sarsop-bin PATH

* **Exact** (``--pomdp-solve-bin``): incremental pruning on pomdp-solve's example files, both to
  the same stopping rule (pomdp-solve's ``-stop_criteria weak`` at ``1e-9``; bellkit's certified
  ``tol``): epochs, vectors, ``V(b0)``, seconds, the ratio.
* **Bounded** (``--sarsop-bin``): SARSOP runs ``--sarsop-time`` seconds (60 by default) on
  Tiger, the 4x3 maze, Tag and RockSample, each written by bellkit's builder as a ``.pomdp`` file
  (the builders equal the collections' files: ``benchmarks/pomdp_models.py``); its lower bound at
  the end is the target. bellkit's HSVI then runs up to twice that time (to SARSOP's final gap), and
  the line gives
  the seconds each took to reach the target (bellkit: ``-`` where it did not), the ratio, the
  seconds bellkit took to prove SARSOP's final gap (``gap s``), and both final intervals. The
  issue's target: bellkit within 2x SARSOP's time.

Each row goes to ``benchmarks/results/pomdp.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bellkit import pomdp

RESULTS = Path(__file__).parent / "results" / "pomdp.jsonl"
EXACT_FILES = ("tiger.95.POMDP", "tiger.aaai.POMDP", "parr95.95.POMDP", "cheese.95.POMDP", "1d.POMDP")
BOUNDED_MODELS = ("tiger", "4x3", "rock-sample:zmdp-4-4", "rock-sample:zmdp-5-5", "tag")


def _record(row: dict[str, object]) -> None:
    RESULTS.parent.mkdir(exist_ok=True)
    with RESULTS.open("a") as fh:
        fh.write(json.dumps(row) + "\n")


def exact(binary: Path, files: Path, limit: float) -> None:
    """pomdp-solve and bellkit's incremental pruning on each example file."""
    print(f"{'file':20} {'pomdp-solve':>34} | {'bellkit':>34} | ratio")
    for name in EXACT_FILES:
        path = files / name
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            done = subprocess.run(
                [str(binary), "-pomdp", str(path), "-o", f"{tmp}/out", "-stop_criteria", "weak",
                 "-stop_delta", "1e-9", "-time_limit", str(int(limit))],
                capture_output=True, text=True, timeout=limit + 60,
            )  # fmt: skip
            peer_s = time.perf_counter() - start
            epochs = re.findall(r"Epoch: (\d+)\.\.\.\s*(\d+) vectors", done.stdout)
            peer = (int(epochs[-1][0]), int(epochs[-1][1])) if epochs else (0, 0)
        model = pomdp.read_pomdp(path)
        start = time.perf_counter()
        mine = pomdp.incremental_pruning(model, tol=1e-9, time_limit=limit)
        own_s = time.perf_counter() - start
        row = {
            "file": name, "pomdp-solve epochs": peer[0], "pomdp-solve vectors": peer[1],
            "pomdp-solve s": peer_s, "bellkit epochs": mine.iterations, "bellkit vectors": mine.n_vectors,
            "bellkit V(b0)": mine.lower, "bellkit s": own_s, "ratio": own_s / peer_s,
        }  # fmt: skip
        _record(row)
        print(
            f"{name:20} {peer[0]:6} epochs {peer[1]:5} vectors {peer_s:8.2f} s | {mine.iterations:6} epochs "
            f"{mine.n_vectors:5} vectors {own_s:8.2f} s | {own_s / peer_s:.2f}x"
        )


def _sarsop_log(text: str) -> tuple[list[tuple[float, float, float]], float]:
    """``(seconds, lower, upper)`` rows of SARSOP's progress table, and half a unit of its last
    printed digit of the final lower bound (SARSOP rounds: 17.924499 is printed 17.9245)."""
    rows, half = [], 0.0
    for line in text.splitlines():
        parts = line.strip().strip("|").split()
        if len(parts) >= 6:
            try:
                rows.append((float(parts[0]), float(parts[3]), float(parts[4])))
            except ValueError:
                continue
            digits = len(parts[3].partition(".")[2])
            half = 0.5 * 10.0**-digits
    return rows, half


def bounded(binary: Path, seconds: float, models: tuple[str, ...] = BOUNDED_MODELS) -> None:
    """SARSOP's lower bound after ``seconds``, and how long each solver takes to reach it."""
    head = f"{'model':22} {'SARSOP target':>13} {'SARSOP s':>9} {'bellkit s':>9} {'ratio':>7} {'gap s':>7}"
    print(head + "  SARSOP / bellkit final")
    for spec in models:
        model = pomdp.resolve(spec)
        with tempfile.TemporaryDirectory() as tmp:
            pomdp.write_pomdp(model, f"{tmp}/m.pomdp")
            done = subprocess.run(
                [str(binary), f"{tmp}/m.pomdp", "--timeout", str(seconds), "-o", f"{tmp}/m.policy"],
                capture_output=True, text=True, timeout=seconds * 3 + 120,
            )  # fmt: skip
        log, rounding = _sarsop_log(done.stdout)
        if not log:
            print(f"{spec:22} SARSOP gave no log: {done.stdout[-300:]} {done.stderr[-300:]}")
            continue
        target = log[-1][1]
        peer_reach = next(t for t, lo, _ in log if lo >= target)
        rows: list[tuple[float, float, float]] = []

        def note(_k: int, t: float, lo: float, hi: float, _n: int, rows: list = rows) -> None:
            rows.append((t, lo, hi))

        # HSVI's target gap is SARSOP's final one (at least its default precision, 1e-3): a far
        # smaller gap would only make each trial deeper.
        peer_gap = max(log[-1][2] - log[-1][1], 1e-3)
        mine = pomdp.hsvi(model, gap=peer_gap, time_limit=2 * max(seconds, peer_reach), callback=note)
        reach = next((t for t, lo, _ in rows if lo >= target - rounding), None)
        reach_gap = next((t for t, lo, hi in rows if hi - lo <= peer_gap), None)
        ratio = None if reach is None else reach / max(peer_reach, 0.01)  # SARSOP logs to 0.01 s
        row = {
            "model": spec, "SARSOP target": target, "SARSOP s to target": peer_reach,
            "SARSOP final": log[-1][1:], "bellkit s to target": reach, "ratio": ratio,
            "bellkit final": (mine.lower, mine.upper), "SARSOP budget s": seconds,
            "bellkit s to SARSOP's gap": reach_gap, "bellkit s": rows[-1][0] if rows else 0.0,
        }  # fmt: skip
        _record(row)
        reach_text = "-" if reach is None else f"{reach:.2f}"
        ratio_text = "-" if ratio is None else f"{ratio:.1f}x"
        gap_text = "-" if reach_gap is None else f"{reach_gap:.2f}"
        print(
            f"{spec:22} {target:13.5f} {peer_reach:9.2f} {reach_text:>9} {ratio_text:>7} {gap_text:>7}  "
            f"[{log[-1][1]:.4f}, {log[-1][2]:.4f}] / [{mine.lower:.4f}, {mine.upper:.4f}]"
        )


def main() -> int:
    """Run the comparisons the peers' binaries are given for."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pomdp-solve-bin", type=Path, default=None, help="pomdp-solve's src/pomdp-solve")
    p.add_argument("--pomdp-solve-files", type=Path, default=None, help="its examples/pomdp-files")
    p.add_argument("--sarsop-bin", type=Path, default=None, help="SARSOP's src/pomdpsol")
    p.add_argument("--sarsop-time", type=float, default=60.0, help="SARSOP's budget in seconds")
    p.add_argument(
        "--models", default=",".join(BOUNDED_MODELS), help="the bounded comparison's models, comma-separated"
    )
    p.add_argument("--exact-time", type=float, default=300.0, help="each exact solve's limit in seconds")
    args = p.parse_args()
    if args.pomdp_solve_bin is None and args.sarsop_bin is None:
        p.error("give --pomdp-solve-bin (with --pomdp-solve-files) or --sarsop-bin")
    if args.pomdp_solve_bin is not None:
        if args.pomdp_solve_files is None:
            p.error("--pomdp-solve-bin needs --pomdp-solve-files")
        exact(args.pomdp_solve_bin, args.pomdp_solve_files, args.exact_time)
    if args.sarsop_bin is not None:
        bounded(args.sarsop_bin, args.sarsop_time, tuple(m.strip() for m in args.models.split(",")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
