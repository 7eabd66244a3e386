"""Nothing half-written, in every output format (issue 41, class 4).

A multi-file output (a Minari dataset) is written under a temporary folder and moved into place
only when complete (``bellkit._files.staged_folder``); a failure or SIGTERM leaves nothing, and the
id stays free. Single files go through ``atomic_output``, DQN's safetensors files included, so
they get the mode the umask gives, as every other output does.
"""

import errno
import os
import stat
import subprocess
import sys

import pytest

import bellkit as bk

minari = pytest.importorskip("minari", reason="the offline extra (minari) is not installed")


def _leftovers(root) -> list[str]:
    parent = root.parent
    return sorted(p.name for p in parent.iterdir() if ".partial-" in p.name)


def test_a_failed_minari_write_leaves_no_dataset_and_the_id_free(tmp_path, monkeypatch):
    root = tmp_path / "datasets"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    data = bk.collect(bk.examples.robot_line(), "random", steps=200, seed=0)
    real = minari.create_dataset_from_buffers

    def full_disk(*args, **kwargs):
        real(*args, **kwargs)  # every file is written, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", full_disk)
    with pytest.raises(OSError, match="No space left"):
        data.to_minari("bellkit/full-v0")
    assert "bellkit/full-v0" not in minari.list_local_datasets()
    assert not (root / "bellkit").exists() and _leftovers(root) == []
    monkeypatch.setattr(minari, "create_dataset_from_buffers", real)
    dataset = data.to_minari("bellkit/full-v0")  # the id was never taken
    assert dataset.total_steps == 200 and "bellkit/full-v0" in minari.list_local_datasets()
    assert bk.Transitions.from_minari("bellkit/full-v0").s.tolist() == data.s.tolist()


SIGTERM_SCRIPT = r"""
import os, signal, sys
import minari
import bellkit as bk
real = minari.create_dataset_from_buffers
def interrupted(*args, **kwargs):
    real(*args, **kwargs)
    os.kill(os.getpid(), signal.SIGTERM)  # as `kill` would, once the files are on disk
minari.create_dataset_from_buffers = interrupted
data = bk.collect(bk.examples.robot_line(), "random", steps=200, seed=0)
data.to_minari(sys.argv[1])
print("not interrupted")
"""


def test_sigterm_during_a_minari_write_leaves_nothing(tmp_path):
    root = tmp_path / "datasets"
    env = {**os.environ, "MINARI_DATASETS_PATH": str(root)}
    out = subprocess.run(
        [sys.executable, "-c", SIGTERM_SCRIPT, "bellkit/t-v0"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 143, (out.returncode, out.stderr)
    assert "not interrupted" not in out.stdout
    assert not (root / "bellkit").exists() and _leftovers(root) == []
    check = "import minari; print('bellkit/t-v0' in minari.list_local_datasets())"
    listed = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, env=env, timeout=120
    )
    assert listed.stdout.strip() == "False", listed.stderr


def test_a_second_dataset_joins_an_existing_namespace(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    data = bk.collect(bk.examples.robot_line(), "random", steps=100, seed=0)
    data.to_minari("bellkit/a-v0")
    data.to_minari("bellkit/b-v0")
    assert {"bellkit/a-v0", "bellkit/b-v0"} <= set(minari.list_local_datasets())
    with pytest.raises(ValueError, match="exists already"):
        data.to_minari("bellkit/a-v0")


def test_dqn_files_get_the_mode_the_umask_gives(tmp_path):
    pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    from bellkit.deep import DQN, DQNConfig

    config = DQNConfig(hidden_sizes=(8,), learning_starts=16, buffer_size=64, batch_size=8)
    agent = DQN("CartPole-v1", config, seed=0).learn(32)
    old = os.umask(0o022)
    try:
        model = agent.save(tmp_path / "m.safetensors")
        checkpoint = agent.save_checkpoint(tmp_path / "c.safetensors")
    finally:
        os.umask(old)
    for path in (model, checkpoint):
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, oct(path.stat().st_mode)
    assert DQN.load(model).config == config
