"""The Gymnasium agent: learning, determinism, files, checkpoints, bad input."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import jax
import numpy as np
import pytest

from bellkit.deep import DQN, DQNConfig

FAST = DQNConfig(
    hidden_sizes=(32,),
    batch_size=32,
    buffer_size=2_000,
    learning_starts=200,
    train_freq=4,
    gradient_steps=1,
    target_update_interval=100,
    exploration_fraction=0.3,
)


def as_numpy(x):
    if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.asarray(x)


def same_tree(a, b):
    la, lb = [as_numpy(x) for x in jax.tree.leaves(a)], [as_numpy(x) for x in jax.tree.leaves(b)]
    return len(la) == len(lb) and all(np.array_equal(x, y) for x, y in zip(la, lb, strict=True))


def test_learns_cartpole_within_seconds():
    config = DQNConfig(
        hidden_sizes=(64, 64),
        learning_rate=1e-3,
        buffer_size=10_000,
        learning_starts=500,
        train_freq=4,
        gradient_steps=1,
        target_update_interval=500,
        exploration_fraction=0.2,
    )
    agent = DQN("CartPole-v1", config, seed=0).learn(10_000)  # how fast: benchmarks/dqn.py
    returns = agent.evaluate(episodes=10)
    assert returns.mean() >= 100, returns  # a uniform random policy averages about 22


def test_same_seed_same_numbers_and_different_seed_different():
    a = DQN("CartPole-v1", FAST, seed=3).learn(1_500)
    b = DQN("CartPole-v1", FAST, seed=3).learn(1_500)
    c = DQN("CartPole-v1", FAST, seed=4).learn(1_500)
    assert a.episode_returns == b.episode_returns
    assert same_tree(a.params, b.params)
    assert a.episode_returns != c.episode_returns


def test_save_and_load_give_identical_predictions(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=1).learn(1_000)
    path = agent.save(tmp_path / "cartpole.safetensors")
    loaded = DQN.load(path)
    obs = np.random.default_rng(0).normal(size=(64, 4)).astype(np.float32)
    np.testing.assert_array_equal(agent.predict(obs), loaded.predict(obs))
    np.testing.assert_array_equal(agent.q_values(obs), loaded.q_values(obs))
    assert loaded.config == agent.config
    assert b"pickle" not in path.read_bytes()[:200]


def test_load_rejects_wrong_files(tmp_path):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a safetensors file"):
        DQN.load(bad)
    agent = DQN("CartPole-v1", FAST, seed=0)
    ckpt = agent.save_checkpoint(tmp_path / "run.ckpt")
    with pytest.raises(ValueError, match="bellkit-dqn-model"):
        DQN.load(ckpt)
    with pytest.raises(FileNotFoundError, match="missing.safetensors"):
        DQN.load(tmp_path / "missing.safetensors")
    model = agent.save(tmp_path / "m.safetensors")
    with pytest.raises(ValueError, match="saved for observations"):
        DQN.load(model, env="Acrobot-v1")


def test_resume_equals_uninterrupted(tmp_path):
    total = 2_000
    whole = DQN("CartPole-v1", FAST, seed=5).learn(total)
    ckpt = tmp_path / "run.ckpt"
    # stop at 1,337 steps (learn writes a last checkpoint as it returns); the SIGKILL test below
    # covers resuming from a periodic checkpoint
    DQN("CartPole-v1", FAST, seed=5).learn(
        total, checkpoint=ckpt, checkpoint_every=500, callback=lambda agent, info: info.env_steps < 1_337
    )
    resumed = DQN.resume(ckpt)
    assert resumed._env_steps == 1_337
    resumed.learn(total)
    assert same_tree(resumed.state, whole.state)
    assert resumed.episode_returns == whole.episode_returns


SCRIPT = textwrap.dedent(
    """
    import sys
    from bellkit.deep import DQN, DQNConfig
    cfg = DQNConfig(hidden_sizes=(32,), batch_size=32, buffer_size=2000, learning_starts=200, train_freq=4,
                    gradient_steps=1, target_update_interval=100, exploration_fraction=0.3)
    DQN("CartPole-v1", cfg, seed=7).learn(int(sys.argv[2]), checkpoint=sys.argv[1], checkpoint_every=250)
    """
)


def test_sigkill_and_resume_equals_uninterrupted(tmp_path):
    total = 200_000  # the child would take minutes; it is killed after its second checkpoint
    ckpt = tmp_path / "killed.ckpt"
    script = tmp_path / "child.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    child = subprocess.Popen([sys.executable, str(script), str(ckpt), str(total)], env=env)
    try:
        deadline = time.time() + 120
        first = None
        while time.time() < deadline:
            if ckpt.exists():
                stamp = ckpt.stat().st_mtime_ns
                if first is None:
                    first = stamp
                elif stamp != first:
                    break
            time.sleep(0.05)
        else:
            pytest.fail("the child wrote no second checkpoint within 120 s")
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    resumed = DQN.resume(ckpt)
    stopped_at = resumed._env_steps
    assert stopped_at >= 500 and stopped_at % 250 == 0
    # continue both the resumed run and a fresh one to the same point and compare everything
    horizon = stopped_at + 750
    cut = lambda agent, info: info.env_steps < horizon  # noqa: E731
    resumed.learn(total, callback=cut)
    fresh = DQN("CartPole-v1", FAST, seed=7).learn(total, callback=cut)
    assert resumed._env_steps == fresh._env_steps == horizon
    assert same_tree(resumed.state, fresh.state)
    assert resumed.episode_returns == fresh.episode_returns


def test_terminated_and_truncated_are_stored_apart():
    env = gym.make("CartPole-v1", max_episode_steps=20)
    agent = DQN(env, FAST, seed=0).learn(1_500)
    r = agent.state.replay
    n = int(r.size)
    obs, nxt = np.asarray(r.obs[:n, 0]), np.asarray(r.next_obs[:n, 0])
    term, done = np.asarray(r.terminated[:n, 0]), np.asarray(r.done[:n, 0])
    truncated = done & ~term
    assert truncated.sum() > 5 and term.sum() > 5
    # between steps of one episode the next observation is the next step's observation ...
    np.testing.assert_array_equal(nxt[:-1][~done[:-1]], obs[1:][~done[:-1]])
    # ... and at an episode's end it is the final observation, not the reset one
    assert not np.any(np.all(nxt[:-1][done[:-1]] == obs[1:][done[:-1]], axis=1))
    fell = (np.abs(nxt[:, 0]) > 2.4) | (np.abs(nxt[:, 2]) > 12 * 2 * np.pi / 360)
    np.testing.assert_array_equal(fell, term)


def test_vector_envs_and_logging(tmp_path):
    cfg = FAST.replace(num_envs=3, buffer_size=3_000)
    agent = DQN("CartPole-v1", cfg, seed=2).learn(
        1_500, log_dir=tmp_path, log_interval=300, eval_every=750, eval_episodes=2
    )
    assert agent._env_steps == 1_500 and int(agent.state.env_steps) == 1_500
    assert int(agent.state.replay.size) == 500
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert [int(r["step"]) for r in rows] == [300, 600, 750, 900, 1200, 1500]
    assert rows[2]["eval_return"] != "" and rows[0]["eval_return"] == ""
    assert float(rows[-1]["epsilon"]) < float(rows[0]["epsilon"])
    assert list(tmp_path.glob("events.out.tfevents.*"))


def test_predict_shapes_and_stochastic_predict():
    agent = DQN("CartPole-v1", FAST, seed=0)
    assert isinstance(agent.predict(np.zeros(4)), int)
    assert agent.predict(np.zeros((5, 4))).shape == (5,)
    with pytest.raises(ValueError, match="observation shape"):
        agent.predict(np.zeros((5, 3)))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"batch_size": -1}, "batch_size must be a positive integer, got -1"),
        ({"buffer_size": 16, "batch_size": 32}, r"buffer_size \(16\) is smaller than batch_size \(32\)"),
        ({"gamma": 1.5}, r"gamma must be in \[0, 1\]"),
        ({"learning_rate": 0.0}, "learning_rate must be > 0"),
        ({"gradient_steps": 0}, "gradient_steps must be an integer >= 1, or -1"),
        ({"loss": "l1"}, "loss must be 'huber' or 'squared'"),
        ({"tau": 0.0}, r"tau must be in \(0, 1\]"),
        ({"hidden_sizes": ()}, "hidden_sizes must be positive widths"),
        ({"buffer_size": 64, "batch_size": 8, "num_envs": 16, "n_step": 5}, "too few for n_step = 5"),
    ],
)
def test_bad_configs_are_named(changes, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig(**changes)


def test_unknown_config_keys_are_an_error():
    with pytest.raises(ValueError, match="unknown DQNConfig field"):
        DQNConfig.from_dict({"learning_rat": 1e-3})


@pytest.mark.parametrize(
    ("env_id", "message"),
    [("FrozenLake-v1", "needs a Box observation space"), ("Pendulum-v1", "needs a Discrete action space")],
)
def test_unsupported_spaces_are_named(env_id, message):
    with pytest.raises(ValueError, match=message):
        DQN(env_id, FAST)


def test_bad_env_and_arguments():
    with pytest.raises(ValueError, match="num_envs is 2"):
        DQN(gym.make("CartPole-v1"), FAST.replace(num_envs=2))
    vec = gym.make_vec("CartPole-v1", num_envs=1)
    with pytest.raises(ValueError, match="SAME_STEP"):
        DQN(vec, FAST)
    with pytest.raises(ValueError, match="total_steps must be an integer"):
        DQN("CartPole-v1", FAST).learn(0)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        DQN("CartPole-v1", FAST, seed=-1)
    agent = DQN("CartPole-v1", FAST).learn(300)
    with pytest.raises(ValueError, match="total_steps = 300"):
        agent.learn(500)


def test_checkpoint_of_an_unrecorded_env_refuses_to_resume(tmp_path):
    from gymnasium.vector import AutoresetMode

    def make():
        return gym.make_vec(
            "CartPole-v1",
            num_envs=1,
            vectorization_mode="sync",
            vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        )

    agent = DQN(make(), FAST, seed=0).learn(300)
    path = agent.save_checkpoint(tmp_path / "c.ckpt")
    with pytest.raises(ValueError, match="state was not recorded"):
        DQN.resume(path, env=make())


def test_files_are_not_pickles(tmp_path):
    agent = DQN("CartPole-v1", FAST, seed=0).learn(300)
    for path in (agent.save(tmp_path / "m.safetensors"), agent.save_checkpoint(tmp_path / "c.ckpt")):
        head = path.read_bytes()[:2]
        assert head != b"\x80\x04" and head != b"\x80\x05"  # pickle protocol markers
        assert Path(str(path) + ".tmp").exists() is False


def _stepping_the_device_every_step(cfg, seed, total_steps):
    """The reference loop: one jitted call per act, per stored step, per target refresh and per phase.

    This is DQN's loop as the paper writes it, with the device stepped on every ``env.step``: the
    lean host loop must give exactly its numbers.
    """
    from bellkit.deep import replay as rb

    agent = DQN("CartPole-v1", cfg, seed=seed)  # the same envs, core and initial state
    core, envs, state = agent.core, agent.env, agent.state
    n = cfg.num_envs
    horizon = np.int32(core.exploration_horizon(total_steps))
    act, store = jax.jit(core.act), jax.jit(core.store)
    refresh, train = jax.jit(core.maybe_update_target), jax.jit(core.maybe_train)
    obs = np.asarray(envs.reset(seed=seed)[0], np.float32)
    running, returns, losses, vec = np.zeros(n), [], [], 0
    while vec * n < total_steps:
        state, action = act(state, obs, horizon)
        next_obs, reward, terminated, truncated, info = envs.step(np.asarray(action))
        next_obs = np.asarray(next_obs, np.float32)
        done = terminated | truncated
        stored = next_obs.copy()
        for i in np.flatnonzero(done):
            stored[i] = info["final_obs"][i]
        step = rb.Step(obs, np.asarray(action), reward.astype(np.float32), stored, terminated, done, None)
        state = store(state, step)
        vec += 1
        due = core.decisions(vec, vec * n)
        state = refresh(state, np.bool_(due.update_target))
        state, loss = train(state, np.bool_(due.train))
        if due.train:
            losses.append((vec * n, float(loss)))
        running += reward
        for i in np.flatnonzero(done):
            returns.append(float(running[i]))
            running[i] = 0.0
        obs = next_obs
    state, action = act(state, obs, horizon)  # the agent has chosen its next actions too
    return state, returns, losses, np.asarray(action).tolist()


def test_lean_loop_gives_the_numbers_of_stepping_the_device_every_step():
    """The lean host loop (steps staged on the host, flips drawn ahead, numpy greedy actions) against
    the reference loop that calls the device on every step, both run here: the whole training state
    (buffer, weights, Adam, key, counters), the episodes and the losses are the same bit for bit
    (2 envs, 3-step returns, Polyak target, Double DQN, dueling head, squared loss)."""
    cfg = DQNConfig(
        hidden_sizes=(16, 16), batch_size=16, buffer_size=600, learning_starts=50, train_freq=3,
        gradient_steps=2, target_update_interval=30, tau=0.5, n_step=3, num_envs=2, double_dqn=True,
        dueling=True, loss="squared", exploration_fraction=0.5,
    )  # fmt: skip
    agent = DQN("CartPole-v1", cfg, seed=3).learn(1_200)
    state, returns, losses, action = _stepping_the_device_every_step(cfg, 3, 1_200)
    assert len(agent.losses) == 192 and len(agent.episode_returns) > 20  # it trained, episodes ended
    assert agent.episode_returns == returns
    assert agent.losses == losses
    assert same_tree(agent.state, state)
    assert agent._action.tolist() == action


def test_a_buffer_smaller_than_a_training_phase_keeps_the_newest_steps():
    cfg = DQNConfig(
        hidden_sizes=(8,), batch_size=8, buffer_size=40, learning_starts=20, train_freq=64, gradient_steps=2
    )
    agent = DQN("CartPole-v1", cfg, seed=0).learn(300)
    replay = agent.state.replay
    assert int(replay.size) == 40 and int(agent.state.env_steps) == 300
    newest = (int(replay.pos) - 1) % 40
    if not bool(replay.done[newest, 0]):
        np.testing.assert_array_equal(np.asarray(replay.next_obs[newest, 0]), agent._obs[0])
    assert [s for s, _ in agent.losses] == [64, 128, 192, 256]
