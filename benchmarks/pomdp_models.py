"""bellkit's POMDP builders against the collections' own files, and the .pomdp reader on all of them.

The peers' files are fetched, never shipped (pomdp-solve's are CC BY-NC; SARSOP's examples come
with APPL's licences; ZMDP's generators are Apache-2.0). Give the clones (a work tree or a bare
mirror):

    python benchmarks/pomdp_models.py --zmdp DIR --sarsop DIR --pomdp-solve DIR

It prints, for each builder, the largest difference from the file entry by entry (``T``, ``Z``,
``R``, ``b0``) and the rows that differ by more than the files' six printed digits; then whether
every example file reads and round-trips (read, write, read: the same arrays bit for bit). ZMDP's
RockSample files are made by running its Perl generators (``perl`` is needed); the 10x10 one
(about 400 MB of text) is left out unless ``--big`` is given.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from bellkit import pomdp

RESULTS = Path(__file__).parent / "results" / "pomdp-models.jsonl"


def _read(repo: Path, path: str) -> str:
    """A file of a clone: from its work tree, or from HEAD of a bare mirror."""
    if (repo / path).is_file():
        return (repo / path).read_text()
    return subprocess.run(
        ["git", "--git-dir", str(repo), "show", f"HEAD:{path}"], capture_output=True, text=True, check=True
    ).stdout


def _list(repo: Path, folder: str, suffix: str) -> list[str]:
    if (repo / folder).is_dir():
        return sorted(str(p.relative_to(repo)) for p in (repo / folder).iterdir() if p.name.endswith(suffix))
    out = subprocess.run(
        ["git", "--git-dir", str(repo), "ls-tree", "--name-only", f"HEAD:{folder}"],
        capture_output=True, text=True, check=True,
    ).stdout.split()  # fmt: skip
    return sorted(f"{folder}/{name}" for name in out if name.endswith(suffix))


def _dense(T: object) -> np.ndarray:
    return T.toarray() if sp.issparse(T) else np.asarray(T)  # type: ignore[union-attr]


def compare(mine: pomdp.FinitePOMDP, theirs: pomdp.FinitePOMDP) -> dict[str, object]:
    """The largest entry differences, and the ``(action, state)`` rows of ``T`` that differ by over 1e-5."""
    sizes = (mine.n_states, mine.n_actions, mine.n_observations)
    if sizes != (theirs.n_states, theirs.n_actions, theirs.n_observations):
        return {"sizes": sizes, "file sizes": (theirs.n_states, theirs.n_actions, theirs.n_observations)}
    dT, rows = 0.0, []
    for a in range(mine.n_actions):
        diff = np.abs(_dense(mine.transition(a)) - _dense(theirs.transition(a))).max(axis=1)
        dT = max(dT, float(diff.max()))
        rows += [(a, int(s)) for s in np.flatnonzero(diff > 1e-5)]
    return {
        "sizes": sizes,
        "max |dT|": dT,
        "max |dZ|": float(np.abs(mine.Z - theirs.Z).max()),
        "max |dR|": float(np.abs(mine.R - theirs.R).max()),
        "max |db0|": float(np.abs(mine.initial - theirs.initial).max()),
        "T rows differing": rows,
    }


def _quiet_parse(text: str, name: str) -> pomdp.FinitePOMDP:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rows normalised within pomdp-solve's tolerance
        return pomdp.parse_pomdp(text, name)


def builders(args: argparse.Namespace) -> list[dict[str, object]]:
    """Each builder beside the file it stands for."""
    cases: list[tuple[str, pomdp.FinitePOMDP, pomdp.FinitePOMDP]] = []
    if args.zmdp is not None:
        sizes = ["4_4", "5_5", "5_7", "7_8", *(["10_10"] if args.big else [])]
        with tempfile.TemporaryDirectory() as tmp:
            for size in sizes:
                gen = Path(tmp) / f"gen_{size}.pl"
                gen.write_text(_read(args.zmdp, f"src/pomdpModels/gen_RockSample_{size}"))
                subprocess.run(["perl", gen.name], cwd=tmp, check=True)
                text = (Path(tmp) / f"RockSample_{size}.pomdp").read_text()
                name = "zmdp-" + size.replace("_", "-")
                cases.append((f"rock_sample({name!r})", pomdp.rock_sample(name), _quiet_parse(text, name)))
    if args.sarsop is not None:
        text = _read(args.sarsop, "examples/POMDP/TagAvoid.pomdp")
        cases.append(("tag()", pomdp.tag(), _quiet_parse(text, "TagAvoid.pomdp")))
    if args.pomdp_solve is not None:
        text = _read(args.pomdp_solve, "examples/pomdp-files/4x3.95.POMDP")
        cases.append(("four_by_three()", pomdp.four_by_three(), _quiet_parse(text, "4x3.95.POMDP")))
        text = _read(args.pomdp_solve, "examples/pomdp-files/tiger.95.POMDP")
        cases.append(("tiger()", pomdp.tiger(), _quiet_parse(text, "tiger.95.POMDP")))
    out = []
    for name, mine, theirs in cases:
        row = {"builder": name, **compare(mine, theirs)}
        out.append(row)
        diff = row.get("T rows differing", [])
        print(
            f"{name:26} S,A,O={row['sizes']}  |dT| {row.get('max |dT|', float('nan')):.2g}  "
            f"|dZ| {row.get('max |dZ|', float('nan')):.2g}  |dR| {row.get('max |dR|', float('nan')):.2g}  "
            f"|db0| {row.get('max |db0|', float('nan')):.2g}  T rows differing: {len(diff)} {diff[:8]}"
        )
    return out


def round_trips(args: argparse.Namespace) -> list[dict[str, object]]:
    """Every example file: read, write, read again; the same arrays bit for bit."""
    files = []
    if args.pomdp_solve is not None:
        files += [(args.pomdp_solve, f) for f in _list(args.pomdp_solve, "examples/pomdp-files", "POMDP")]
    if args.sarsop is not None:
        files += [(args.sarsop, f) for f in _list(args.sarsop, "examples/POMDP", ".pomdp")]
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for repo, f in files:
            try:
                text = _read(repo, f)
            except subprocess.CalledProcessError:
                out.append({"file": f, "result": "absent from the clone"})
                print(f"{f:52} absent from the clone")
                continue
            start = time.perf_counter()
            try:
                model = _quiet_parse(text, Path(f).name)
            except ValueError as exc:
                out.append({"file": f, "result": f"refused: {exc}"})
                print(f"{f:52} refused: {exc}")
                continue
            path = Path(tmp) / "again.pomdp"
            pomdp.write_pomdp(model, path)
            again = pomdp.read_pomdp(path)
            same = all(
                np.array_equal(_dense(model.transition(a)), _dense(again.transition(a)))
                for a in range(model.n_actions)
            ) and all(
                np.array_equal(x, y)
                for x, y in ((model.Z, again.Z), (model.R, again.R), (model.initial, again.initial))
            )
            seconds = time.perf_counter() - start
            result = "round-trips" if same else "DIFFERS after a round trip"
            out.append(
                {
                    "file": f,
                    "sizes": (model.n_states, model.n_actions, model.n_observations),
                    "result": result,
                }
            )
            sizes = f"{model.n_states:6} {model.n_actions:3} {model.n_observations:3}"
            print(f"{f:52} {sizes}  {result} ({seconds:.1f} s)")
    return out


def main() -> int:
    """Run the comparisons and append them to ``benchmarks/results/pomdp-models.jsonl``."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--zmdp", type=Path, default=None, help="a clone of trey0/zmdp")
    p.add_argument("--sarsop", type=Path, default=None, help="a clone of AdaCompNUS/sarsop")
    p.add_argument("--pomdp-solve", type=Path, default=None, help="a clone of cassandra/pomdp-solve")
    p.add_argument("--big", action="store_true", help="also RockSample(10,10) (a 400 MB file)")
    args = p.parse_args()
    if args.zmdp is None and args.sarsop is None and args.pomdp_solve is None:
        p.error("give at least one of --zmdp, --sarsop, --pomdp-solve")
    record = {"builders": builders(args), "round trips": round_trips(args)}
    RESULTS.parent.mkdir(exist_ok=True)
    with RESULTS.open("a") as fh:
        fh.write(json.dumps(record) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
