"""Reading a file: every loader checks it in one place (``_files.check_input``) and names it.

Issue 41: a FIFO given where a model, a log or a sweep file goes hung every command for good, and
a sweep file of binary bytes ended in "'utf-8' codec can't decode byte 0xaf", naming no file.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

import bellkit as bk
from bellkit.cli.main import main
from bellkit.cli.sweep import load_spec
from bellkit.estimation import Transitions
from bellkit.experiments.store import ResultStore
from bellkit.ope import BanditLog
from bellkit.tabular.io import load_q_table


def _bounded(fn, *args):
    """``fn(*args)`` in a thread; a call still blocked after 30 s fails the test instead of hanging it."""
    box: dict[str, BaseException | object] = {}

    def call() -> None:
        try:
            box["value"] = fn(*args)
        except BaseException as exc:
            box["error"] = exc

    thread = threading.Thread(target=call, daemon=True)
    thread.start()
    thread.join(30)
    assert not thread.is_alive(), f"{fn.__qualname__}{args} still blocked after 30 s"
    if "error" in box:
        raise box["error"]  # type: ignore[misc]
    return box["value"]


LOADERS = {
    "model": (bk.FiniteMDP.load, ".npz"),
    "transitions (npz)": (Transitions.load, ".npz"),
    "transitions (parquet)": (Transitions.load, ".parquet"),
    "bandit log": (BanditLog.load, ".npz"),
    "q-table": (load_q_table, ".npz"),
    "sweep file": (load_spec, ".toml"),
    "results file": (ResultStore, ".sqlite"),
}


def _special(tmp_path: Path, kind: str, suffix: str) -> Path:
    path = tmp_path / f"in-{kind}{suffix}"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        path.symlink_to("/dev/zero")  # endless: read whole, it would fill the memory
    return path


@pytest.mark.parametrize("loader", sorted(LOADERS))
@pytest.mark.parametrize("kind", ["fifo", "folder", "device"])
def test_a_file_that_is_not_a_regular_file_is_refused_naming_it(tmp_path, loader, kind):
    fn, suffix = LOADERS[loader]
    path = _special(tmp_path, kind, suffix)
    what = {"fifo": "FIFO", "folder": "directory", "device": "character device"}[kind]
    with pytest.raises(ValueError, match=f"{path.name} is a {what}, not a"):
        _bounded(fn, path)


@pytest.mark.parametrize("loader", sorted(set(LOADERS) - {"results file"}))  # created when missing
def test_a_missing_file_is_named(tmp_path, loader):
    fn, suffix = LOADERS[loader]
    path = tmp_path / f"absent{suffix}"
    with pytest.raises(FileNotFoundError) as info:
        fn(path)
    assert info.value.filename == str(path) and "no such" in str(info.value)


def test_a_sweep_file_of_binary_bytes_is_named(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_bytes(bytes([0xAF, 0x00, 0xFF]))
    with pytest.raises(
        ValueError, match=r"sweep.toml: not a sweep file \(not UTF-8 text: byte 0xaf at offset 0\)"
    ):
        load_spec(path)


def test_the_command_line_names_the_file_in_one_line(tmp_path, capsys):
    fifo = _special(tmp_path, "fifo", ".npz")
    folder = _special(tmp_path, "folder", ".toml")
    junk = tmp_path / "junk.toml"
    junk.write_bytes(bytes(range(128, 256)))
    policy = tmp_path / "pi.npy"
    np.save(policy, np.zeros(16, dtype=np.int64))
    cases = [
        (["solve", str(fifo)], f"{fifo} is a FIFO"),
        (["learn", "q_learning", str(fifo), "--steps", "10", "--seeds", "1"], f"{fifo} is a FIFO"),
        (["estimate", str(fifo), "--states", "2", "--actions", "2"], f"{fifo} is a FIFO"),
        (["ope", str(fifo), "--policy", str(policy)], f"{fifo} is a FIFO"),
        (["ope", str(folder), "--policy", str(policy)], f"{folder} is a directory"),
        (["sweep", str(folder)], f"{folder} is a directory"),
        (["sweep", str(junk)], f"{junk}: not a sweep file (not UTF-8 text"),
        (
            ["collect", "FrozenLake-v1", "--policy", str(fifo), "--out", str(tmp_path / "o.npz")],
            f"{fifo} is a FIFO",
        ),
    ]
    for argv, message in cases:
        code = _bounded(main, argv)
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert message in err and err.count("\n") == 1, (argv, err)
