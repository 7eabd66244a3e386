"""Prioritized replay, C51, QR-DQN and bootstrapped DQN: each rule against its formula or a reference."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from bellkit.deep import DQN, DQNConfig, preset
from bellkit.deep import replay as rb
from bellkit.deep.losses import categorical_loss, categorical_projection, quantile_huber_loss
from bellkit.deep.networks import mlp_q
from bellkit.deep.updates import DQNCore, action_values, vote
from tests.deep.test_agent import same_tree
from tests.deep.test_masks import CFG as MASK_CFG
from tests.deep.test_masks import allowed, chain

TINY = DQNConfig(
    hidden_sizes=(16,), batch_size=16, buffer_size=600, learning_starts=100, train_freq=4,
    gradient_steps=2, target_update_interval=50, exploration_fraction=0.5,
)  # fmt: skip


# -- the sum tree ------------------------------------------------------------------------------------
def flat(tree):
    return np.concatenate([np.asarray(level) for level in tree])


def test_sum_tree_sums_and_samples_in_proportion():
    rng = np.random.default_rng(0)
    n = 1000
    leaves = rb.tree_leaves(n, 1)
    assert (
        leaves == 4096 and rb.tree_leaves(4096, 1) == 65536 and rb.tree_leaves(4095, 1) == 4096
    )  # a padding leaf
    values = rng.gamma(0.5, size=n).astype(np.float32)
    values[rng.random(n) < 0.1] = 0.0  # empty leaves are never drawn
    tree = rb.tree_set(rb.empty_tree(leaves), jnp.arange(n), jnp.asarray(values))
    np.testing.assert_allclose(float(rb.tree_total(tree)), values.sum(), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(tree[-1][:n]), values)
    for upper, lower in itertools.pairwise(tree):  # every node is the sum of its children
        np.testing.assert_allclose(
            np.asarray(upper), np.asarray(lower).reshape(-1, rb.FANOUT).sum(1), rtol=1e-5
        )
    # 10^6 draws against the numpy reference p_i = v_i / sum v (chi-square, 0.1% level)
    keys = jax.random.split(jax.random.key(1), 1000)
    draws = np.asarray(jax.jit(jax.vmap(lambda k: rb.tree_sample(tree, k, 1000)))(keys)).ravel()
    counts = np.bincount(draws, minlength=leaves)
    assert counts[n:].sum() == 0 and counts[:n][values == 0].sum() == 0
    p = values / values.sum()
    used = p > 0
    chi2 = np.sum((counts[:n][used] - 1e6 * p[used]) ** 2 / (1e6 * p[used]))
    assert chi2 < stats.chi2.ppf(0.999, used.sum() - 1), chi2


def test_tree_set_with_repeated_leaves_and_priority_updates():
    tree = rb.empty_tree(rb.tree_leaves(8, 1))
    tree = rb.tree_set(tree, jnp.array([3, 3, 5, 0]), jnp.array([2.0, 2.0, 1.0, 4.0]))
    assert float(rb.tree_total(tree)) == 7.0 and float(tree[-1][3]) == 2.0
    replay = rb.init_replay(8, 1, (1,), jnp.float32, prioritized=True)
    replay = replay._replace(priority=tree)
    new = rb.update_priorities(replay, jnp.array([3, 5]), jnp.array([-0.5, 3.0]), alpha=0.6, eps=1e-6)
    np.testing.assert_allclose(float(new.priority[-1][3]), (0.5 + 1e-6) ** 0.6, rtol=1e-6)
    np.testing.assert_allclose(float(new.max_priority), (3.0 + 1e-6) ** 0.6, rtol=1e-6)
    # a draw never lands on an empty leaf, even for a number at the very top of the total
    edge = rb.tree_set(rb.empty_tree(rb.FANOUT**2), jnp.array([4]), jnp.array([1.0]))
    assert set(np.asarray(rb.tree_sample(edge, jax.random.key(0), 64)).tolist()) == {4}


def _steps(rows, num_envs, seed=0):
    rng = np.random.default_rng(seed)
    return rb.Step(
        obs=jnp.asarray(rng.normal(size=(rows, num_envs, 1)), jnp.float32),
        action=jnp.zeros((rows, num_envs), jnp.int32),
        reward=jnp.ones((rows, num_envs), jnp.float32),
        next_obs=jnp.zeros((rows, num_envs, 1), jnp.float32),
        terminated=jnp.zeros((rows, num_envs), jnp.bool_),
        done=jnp.zeros((rows, num_envs), jnp.bool_),
    )


@pytest.mark.parametrize("n_step", [1, 3])
def test_a_slot_enters_at_max_priority_once_its_window_is_complete(n_step):
    capacity, envs = 6, 2
    replay = rb.init_replay(capacity, envs, (1,), jnp.float32, prioritized=True)
    replay = replay._replace(max_priority=jnp.float32(2.0))
    steps = _steps(9, envs)
    many = jax.jit(rb.add_many, static_argnums=3)
    one_by_one = replay
    for t in range(9):  # one row per call, then all at once: the same tree
        row = jax.tree.map(lambda x, t=t: x[t : t + 1], steps)
        one_by_one = many(one_by_one, row, jnp.int32(1), n_step)
        written = min(t + 1, capacity)
        leaf = np.asarray(one_by_one.priority[-1][: capacity * envs]).reshape(capacity, envs)
        newest = [(t - k) % capacity for k in range(min(n_step - 1, written))]
        for slot in range(capacity):
            complete = slot not in newest and (slot <= t or t >= capacity)
            assert (leaf[slot] == (2.0 if complete else 0.0)).all(), (t, slot, leaf)
    in_blocks = many(many(replay, jax.tree.map(lambda x: x[:4], steps), jnp.int32(4), n_step),
                     jax.tree.map(lambda x: x[4:], steps), jnp.int32(5), n_step)  # fmt: skip
    np.testing.assert_array_equal(flat(in_blocks.priority), flat(one_by_one.priority))
    # rows past count change nothing, the padding leaf included
    partial = many(replay, steps, jnp.int32(2), n_step)
    first_two = many(replay, jax.tree.map(lambda x: x[:2], steps), jnp.int32(2), n_step)
    np.testing.assert_array_equal(flat(partial.priority), flat(first_two.priority))


def test_prioritized_sampling_skips_incomplete_windows_and_weights_as_schaul():
    capacity, n_step = 50, 3
    replay = rb.init_replay(capacity, 1, (1,), jnp.float32, prioritized=True)
    replay = rb.add_many(replay, _steps(20, 1), jnp.int32(20), n_step)
    batch = rb.sample_prioritized(replay, jax.random.key(0), 4096, n_step, 0.9, jnp.float32(0.4))
    starts = np.asarray(batch.leaf)
    assert starts.max() <= 20 - n_step and starts.min() >= 0  # the newest n_step - 1 are not drawn
    np.testing.assert_allclose(np.asarray(batch.weight), 1.0)  # equal priorities: equal weights
    tree = rb.tree_set(replay.priority, jnp.array([0, 1]), jnp.array([4.0, 0.25]))
    w = rb.importance_weights(tree, jnp.array([0, 1]), jnp.int32(18), jnp.float32(0.5))
    total = float(rb.tree_total(tree))
    expected = (18 * np.array([4.0, 0.25]) / total) ** -0.5
    np.testing.assert_allclose(np.asarray(w), expected / expected.max(), rtol=1e-5)


def test_beta_rises_from_its_start_to_one():
    core = DQNCore(TINY.replace(prioritized=True, priority_beta=0.4), (1,), jnp.float32, 2)
    got = [float(core.priority_beta(jnp.int32(t), 1000)) for t in (0, 500, 1000, 2000)]
    np.testing.assert_allclose(got, [0.4, 0.7, 1.0, 1.0], rtol=1e-6)


# -- C51 and QR-DQN ---------------------------------------------------------------------------------
def test_categorical_projection_by_hand():
    support = jnp.array([0.0, 1.0, 2.0])
    probs = jnp.array([[0.2, 0.5, 0.3]] * 3)
    reward = jnp.array([0.5, 5.0, 0.25])
    discount = jnp.array([0.5, 0.9, 0.0])
    m = np.asarray(categorical_projection(support, probs, reward, discount))
    # row 0: Tz = 0.5, 1.0, 1.5 -> 0.2 split 0.1/0.1; 0.5 on z1; 0.3 split 0.15/0.15
    np.testing.assert_allclose(m[0], [0.1, 0.75, 0.15], atol=1e-7)
    np.testing.assert_allclose(m[1], [0.0, 0.0, 1.0], atol=1e-7)  # clipped to v_max
    np.testing.assert_allclose(m[2], [0.75, 0.25, 0.0], atol=1e-7)  # terminal: all mass at r
    np.testing.assert_allclose(m.sum(axis=1), 1.0, rtol=1e-6)
    # atoms exactly on support points keep their mass (Algorithm 1's l == u case)
    exact = categorical_projection(support, probs[:1], jnp.array([1.0]), jnp.array([1.0]))
    np.testing.assert_allclose(np.asarray(exact[0]), [0.0, 0.2, 0.8], atol=1e-7)
    logits = jnp.log(jnp.array([[0.1, 0.75, 0.15]]))
    np.testing.assert_allclose(
        float(categorical_loss(logits, jnp.asarray(m[:1]))[0]), stats.entropy(m[0]), rtol=1e-5
    )


def test_quantile_huber_loss_against_its_formula():
    rng = np.random.default_rng(3)
    theta = rng.normal(size=(2, 4)).astype(np.float32) * 2
    target = rng.normal(size=(2, 5)).astype(np.float32) * 2
    got = np.asarray(quantile_huber_loss(jnp.asarray(theta), jnp.asarray(target), kappa=1.0))
    tau = (np.arange(4) + 0.5) / 4
    want = np.zeros(2)
    for b in range(2):
        for i in range(4):
            for j in range(5):
                u = target[b, j] - theta[b, i]
                huber = 0.5 * u**2 if abs(u) <= 1 else abs(u) - 0.5
                want[b] += abs(tau[i] - (u < 0)) * huber / 5
    np.testing.assert_allclose(got, want, rtol=1e-5)


def test_action_values_agree_on_host_and_device():
    out = np.random.default_rng(0).normal(size=(3, 2, 7)).astype(np.float32)
    for kind in ("c51", "qr"):
        cfg = DQNConfig(distributional=kind, n_atoms=7, v_min=-3, v_max=3)
        support = DQNCore(cfg, (1,), jnp.float32, 2).support
        host = action_values(cfg, out, support, np)
        device = np.asarray(action_values(cfg, jnp.asarray(out), jnp.asarray(support), jnp))
        np.testing.assert_allclose(host, device, rtol=1e-5, atol=1e-6)
    probs = np.exp(out) / np.exp(out).sum(-1, keepdims=True)
    support = np.linspace(-3, 3, 7, dtype=np.float32)
    c51 = DQNConfig(distributional="c51", n_atoms=7, v_min=-3, v_max=3)
    host_c51 = action_values(c51, out, support, np)  # the mean of the softmax over the support
    assert host_c51.shape == (3, 2)
    np.testing.assert_allclose(host_c51, probs @ support, rtol=1e-5)


def test_dueling_distributional_head_combines_atom_by_atom():
    cfg = DQNConfig(hidden_sizes=(8,), dueling=True, distributional="qr", n_atoms=5)
    core = DQNCore(cfg, (3,), jnp.float32, 4)
    net = core.network(jax.random.key(0))
    obs = np.random.default_rng(0).normal(size=(6, 3)).astype(np.float32)
    out = np.asarray(jax.vmap(net)(jnp.asarray(obs)))
    assert out.shape == (6, 4, 5)
    w = net.weights
    h = np.maximum(obs @ np.asarray(w.hidden[0][0]).T + np.asarray(w.hidden[0][1]), 0)
    adv = (h @ np.asarray(w.advantage[0]).T + np.asarray(w.advantage[1])).reshape(6, 4, 5)
    val = (h @ np.asarray(w.value[0]).T + np.asarray(w.value[1])).reshape(6, 1, 5)
    np.testing.assert_allclose(out, val + adv - adv.mean(axis=1, keepdims=True), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        mlp_q(core.host_weights(np.asarray(core.params_of(net))), obs, np), out, rtol=1e-5, atol=1e-6
    )


VARIANTS = {
    "c51": preset("c51", TINY, n_atoms=11, v_min=0.0, v_max=20.0),
    "qr-dqn": preset("qr-dqn", TINY, n_atoms=8),
    "rainbow-lite": preset("rainbow-lite", TINY, n_atoms=11, v_min=0.0, v_max=20.0),
    "qr-per-double-dueling-3step": TINY.replace(
        distributional="qr", n_atoms=8, prioritized=True, double_dqn=True, dueling=True, n_step=3
    ),
    "per": preset("per", TINY),
    "bootstrapped": preset("bootstrapped", TINY, ensemble=3),
}


# each is a compilation of its own (seconds each on a cold cache): the combinations cover every piece
@pytest.mark.parametrize("name", ["rainbow-lite", "qr-per-double-dueling-3step", "bootstrapped"])
def test_each_variant_resumes_bit_for_bit(tmp_path, name):
    config = VARIANTS[name]
    whole = DQN("CartPole-v1", config, seed=3).learn(700)
    ckpt = tmp_path / "run.ckpt"
    DQN("CartPole-v1", config, seed=3).learn(
        700, checkpoint=ckpt, callback=lambda a, info: info.env_steps < 417
    )
    resumed = DQN.resume(ckpt)
    assert resumed._env_steps == 417
    resumed.learn(700)
    assert same_tree(resumed.state, whole.state)
    assert resumed.episode_returns == whole.episode_returns
    assert np.isfinite([loss for _, loss in whole.losses]).all()
    if config.prioritized:  # the priorities moved off their entry value
        leaves = np.asarray(whole.state.replay.priority[-1])
        assert len(np.unique(leaves[leaves > 0])) > 10


@pytest.mark.parametrize("name", ["rainbow-lite", "qr-per-double-dueling-3step", "bootstrapped"])
def test_variants_with_action_masks_never_take_a_forbidden_action(name):
    base = VARIANTS[name]
    config = MASK_CFG.replace(**{k: getattr(base, k) for k in (
        "distributional", "n_atoms", "v_min", "v_max", "prioritized", "double_dqn", "dueling", "n_step",
        "ensemble", "prior_scale", "bootstrap_p")})  # fmt: skip
    agent = DQN(chain(), config, seed=0).learn(600)  # the env raises on a forbidden action
    assert agent.core.masked and len(agent.episode_returns) > 5
    for cell in range(7):
        obs = np.eye(8, dtype=np.float32)[cell]
        assert allowed(cell)[agent.predict(obs, action_mask=allowed(cell))]


# -- bootstrapped DQN with priors -------------------------------------------------------------------
def test_bootstrap_masks_do_not_depend_on_how_steps_are_stored():
    core = DQNCore(preset("bootstrapped", TINY, ensemble=4, bootstrap_p=0.3), (1,), jnp.float32, 2)
    state = core.init(jax.random.key(0))
    rows = _steps(8, 1)
    together = core.store_many(state, rows, jnp.int32(8))
    apart = state
    for t in range(8):
        apart = core.store(apart, jax.tree.map(lambda x, t=t: x[t], rows))
    np.testing.assert_array_equal(np.asarray(together.replay.boot_mask), np.asarray(apart.replay.boot_mask))
    many = np.asarray(core.bootstrap_masks(state.boot_key, jnp.int32(0), 20_000))
    assert many.shape == (20_000, 1, 4)
    np.testing.assert_allclose(many.mean(), 0.3, atol=0.01)


def test_heads_act_per_episode_priors_stay_fixed_and_each_head_learns_alone():
    config = preset("bootstrapped", TINY, ensemble=4)
    agent = DQN("CartPole-v1", config, seed=1).learn(1_500)
    start = DQN("CartPole-v1", config, seed=1)
    state, fresh = agent.state, start.state
    assert state.params.shape[0] == 4 and state.prior_params.shape == state.params.shape
    np.testing.assert_array_equal(np.asarray(state.prior_params), np.asarray(fresh.prior_params))
    assert not np.array_equal(np.asarray(state.params), np.asarray(fresh.params))
    assert len({np.asarray(p).tobytes() for p in state.params}) == 4  # distinct heads
    # heads: drawn only when an episode starts (the callback runs after the next act is chosen)
    heads = []
    rerun = DQN("CartPole-v1", config, seed=1)
    rerun.learn(600, callback=lambda a, info: heads.append((info.env_steps, int(a._heads[0]))) or True)
    changes = [step for (_, before), (step, after) in itertools.pairwise(heads) if after != before]
    assert len(changes) > 3 and set(changes) <= set(rerun.episode_ends)
    # evaluation: the mean of the heads' values, or their vote
    obs = np.random.default_rng(0).normal(size=(5, 4)).astype(np.float32)
    q = np.stack([
        np.asarray(jax.vmap(agent.core.model(state.params[k]))(obs))
        + 3.0 * np.asarray(jax.vmap(agent.core.model(state.prior_params[k]))(obs)) for k in range(4)
    ])  # fmt: skip
    np.testing.assert_array_equal(agent.predict(obs), np.argmax(q.mean(axis=0), axis=1))
    np.testing.assert_allclose(agent.q_values(obs), q.mean(axis=0), rtol=1e-5, atol=1e-5)
    voter = agent.core.__class__(config.replace(ensemble_eval="vote"), (4,), jnp.float32, 2)
    np.testing.assert_array_equal(
        np.asarray(voter.greedy(state.params, obs, state.prior_params)), np.asarray(vote(jnp.asarray(q)))
    )


def test_vote_takes_the_lowest_action_on_ties():
    q = jnp.array([[[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]], [[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]]])
    assert int(vote(q)[0]) == 1
    assert int(vote(q[:3])[0]) == 0


def test_an_ensemble_model_file_round_trips(tmp_path):
    agent = DQN("CartPole-v1", preset("bootstrapped", TINY, ensemble=3), seed=0).learn(400)
    path = agent.save(tmp_path / "boot.safetensors")
    loaded = DQN.load(path)
    obs = np.zeros((3, 4), np.float32)
    np.testing.assert_array_equal(loaded.q_values(obs), agent.q_values(obs))
    np.testing.assert_array_equal(np.asarray(loaded.state.prior_params), np.asarray(agent.state.prior_params))


# -- the configuration --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"distributional": "iqn"}, "distributional must be 'none', 'c51' or 'qr'"),
        ({"distributional": "c51", "v_min": 1.0, "v_max": 1.0}, "v_min < v_max"),
        ({"n_atoms": 0}, "n_atoms"),
        ({"priority_alpha": -1}, "priority_alpha must be >= 0"),
        ({"priority_beta": 1.5}, r"priority_beta must be in \[0, 1\]"),
        ({"priority_eps": 0}, "priority_eps must be > 0"),
        ({"bootstrap_p": 0}, r"bootstrap_p must be in \(0, 1\]"),
        ({"prior_scale": float("nan")}, "prior_scale"),
        ({"ensemble": 2, "distributional": "c51"}, "ensemble = 2 needs distributional = 'none'"),
        ({"ensemble_eval": "max"}, "ensemble_eval"),
        ({"prioritized": "yes"}, "prioritized must be true or false"),
        ({"adam_eps": 0.0}, "adam_eps must be > 0"),
    ],
)
def test_bad_values_name_the_field(changes, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig().replace(**changes)


def test_presets():
    assert preset("dqn") == DQNConfig()
    rainbow = preset("rainbow-lite")
    assert (rainbow.distributional, rainbow.prioritized, rainbow.n_step, rainbow.dueling, rainbow.double_dqn) == (
        "c51", True, 3, True, True)  # fmt: skip
    assert preset("bootstrapped").ensemble == 10 and preset("bootstrapped").prior_scale == 3.0
    assert preset("c51", n_atoms=21).n_atoms == 21
    with pytest.raises(ValueError, match="unknown DQN preset 'rainbow'; known: dqn, double"):
        preset("rainbow")
    assert DQNConfig.from_dict(rainbow.to_dict()) == rainbow
