"""DQN files: a SHA-256 of metadata and tensors checked at load, the metadata's schema, allow-listed bit
generators, resume keeps its config and its env."""

import json

import numpy as np
import pytest
from safetensors import safe_open
from safetensors.numpy import save_file

from bellkit.deep import DQN, DQNConfig
from bellkit.deep.agent import BIT_GENERATORS, CHECKPOINT_FORMAT, file_digest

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
        header = f.metadata()
        arrays = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
        assert header["sha256"] == file_digest(header["format"], header["meta"], arrays)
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
    with pytest.raises(ValueError, match="SHA-256"):
        DQN.resume(ckpt)  # an edited file is refused before anything in it is used
    with pytest.raises(ValueError, match="bit generator '__class__'; allowed: PCG64"):
        DQN.resume(ckpt, verify=False)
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


def test_the_digest_covers_the_metadata_and_a_file_without_one_needs_no_verify(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    model = agent.save(tmp_path / "m.safetensors")

    def other_seed(meta):
        meta["seed"] = 7

    _rewrite(model, change_meta=other_seed)
    with pytest.raises(ValueError, match="do not match the file's SHA-256; the file is corrupt or edited"):
        DQN.load(model)
    assert DQN.load(model, verify=False).seed == 7  # the user vouches for it

    def unsigned(header):
        del header["sha256"]

    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")
    _rewrite(ckpt, change_header=unsigned)
    with pytest.raises(ValueError, match=r"has no SHA-256.*verify=False \(--no-verify\)"):
        DQN.resume(ckpt)
    assert DQN.resume(ckpt, verify=False).env_steps == 100


CHECKPOINT_FIELDS = (
    "config", "seed", "env_id", "obs_shape", "num_actions", "total_steps", "env_steps", "vec_steps",
    "running", "episode_returns", "episode_ends", "losses", "env_records", "predict_rng",
)  # fmt: skip


@pytest.mark.parametrize("field", CHECKPOINT_FIELDS)
@pytest.mark.parametrize("how", ["missing", "mistyped"])
def test_an_incomplete_or_mistyped_checkpoint_is_one_value_error_naming_the_field(tmp_path, field, how):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")

    def damage(meta):
        if how == "missing":
            del meta[field]
        else:
            meta[field] = "x" if field != "env_id" else 5

    _rewrite(ckpt, change_meta=damage)
    with pytest.raises(ValueError, match=repr(field)):
        DQN.resume(ckpt, verify=False)


def test_config_values_and_sizes_in_the_metadata_are_checked(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")
    cases = [
        (lambda m: m["config"].update(batch_size=0), "configuration is not valid"),
        (lambda m: m["config"].update(nonsense=1), "unknown DQNConfig field"),
        (lambda m: m.update(running=[0.0, 0.0, 0.0]), "'running' has 3 values for 1 envs"),
        (lambda m: m.update(env_steps=101), "env_steps = 101 is not vec_steps x num_envs"),
        (lambda m: m.update(version=9), "format version 9 is not supported"),
    ]
    for i, (change, message) in enumerate(cases):
        path = tmp_path / f"c{i}.ckpt"
        path.write_bytes(ckpt.read_bytes())
        _rewrite(path, change_meta=change)
        with pytest.raises(ValueError, match=message):
            DQN.resume(path, verify=False)
    assert CHECKPOINT_FORMAT == "bellkit-dqn-checkpoint"


def test_resuming_on_another_env_id_is_refused_naming_both(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(100)
    ckpt = agent.save_checkpoint(tmp_path / "c.ckpt")
    with pytest.raises(ValueError, match="was on 'CartPole-v1' and cannot resume on 'CartPole-v0'"):
        DQN.resume(ckpt, env="CartPole-v0")  # the same spaces, another env
    assert DQN.load(agent.save(tmp_path / "m.safetensors"), env="CartPole-v0").env_id == "CartPole-v0"


def test_a_checkpoint_from_before_ensembles_resumes_exactly(tmp_path):
    """Files written before issue 25 lack the state's last three leaves (prior, heads, bootstrap key)."""
    whole = DQN("CartPole-v1", FAST, seed=4).learn(600)
    ckpt = tmp_path / "old.ckpt"
    DQN("CartPole-v1", FAST, seed=4).learn(
        600, checkpoint=ckpt, callback=lambda a, info: info.env_steps < 301
    )

    def drop_new_leaves(arrays):
        names = sorted(k for k in arrays if k.startswith("state/"))
        for name in names[-3:]:
            del arrays[name]

    _rewrite(ckpt, change_arrays=drop_new_leaves)
    resumed = DQN.resume(ckpt, verify=False)  # the digest no longer matches the edited file
    resumed.learn(600)
    assert resumed.episode_returns == whole.episode_returns
    np.testing.assert_array_equal(np.asarray(resumed.state.params), np.asarray(whole.state.params))
