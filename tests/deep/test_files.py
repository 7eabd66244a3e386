"""DQN files: tensor digests checked at load, allow-listed bit generators, resume keeps its config."""

import json

import numpy as np
import pytest
from safetensors import safe_open
from safetensors.numpy import save_file

from bellkit.deep import DQN, DQNConfig
from bellkit.deep.agent import BIT_GENERATORS, tensor_digest

FAST = DQNConfig(hidden_sizes=(16,), batch_size=16, buffer_size=500, learning_starts=50, train_freq=4)


def _rewrite(path, change_arrays=None, change_meta=None, change_header=None):
    with safe_open(str(path), "np") as f:
        header = dict(f.metadata())
        arrays = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    if change_arrays:
        change_arrays(arrays)
    meta = json.loads(header["meta"])
    if change_meta:
        change_meta(meta)
    header["meta"] = json.dumps(meta)
    if change_header:
        change_header(header)
    save_file(arrays, str(path), metadata=header)


def test_files_carry_a_digest_that_is_checked(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    model = agent.save(tmp_path / "m.safetensors")
    with safe_open(str(model), "np") as f:
        digest = f.metadata()["sha256"]
        assert digest == tensor_digest({k: f.get_tensor(k) for k in f.keys()})  # noqa: SIM118
    DQN.load(model)  # intact: loads

    def flip(arrays):
        name = sorted(arrays)[0]
        arrays[name] = arrays[name].copy()
        arrays[name].flat[0] += 1.0

    _rewrite(model, change_arrays=flip)
    with pytest.raises(ValueError, match="do not match the file's SHA-256"):
        DQN.load(model)
    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")
    _rewrite(ckpt, change_arrays=flip)
    with pytest.raises(ValueError, match="SHA-256"):
        DQN.resume(ckpt)


def test_bit_generator_names_are_allow_listed(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")

    def evil(meta):
        meta["predict_rng"]["bit_generator"] = "__class__"

    _rewrite(ckpt, change_meta=evil)
    with pytest.raises(ValueError, match="bit generator '__class__'; allowed: PCG64"):
        DQN.resume(ckpt)
    assert "PCG64" in BIT_GENERATORS and "MT19937" in BIT_GENERATORS


def test_resume_refuses_a_different_config_and_accepts_the_same(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(200, checkpoint=tmp_path / "c.ckpt", checkpoint_every=100)
    with pytest.raises(
        ValueError, match=rf"differs in learning_rate \(checkpoint {FAST.learning_rate!r}, asked 0.5\)"
    ):
        DQN.resume(tmp_path / "c.ckpt", config=FAST.replace(learning_rate=0.5))
    same = DQN.resume(tmp_path / "c.ckpt", config=FAST)
    assert same.config == agent.config
    np.testing.assert_array_equal(
        same.predict(np.zeros(4, dtype=np.float32)), agent.predict(np.zeros(4, dtype=np.float32))
    )


def test_unknown_or_mistyped_fields_are_value_errors():
    with pytest.raises(ValueError, match="unknown DQNConfig field\\(s\\): learnin_rate"):
        FAST.replace(learnin_rate=0.1)
