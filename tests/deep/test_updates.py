"""DQN's pure pieces against hand computations."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bellkit.deep import replay as rb
from bellkit.deep.config import DQNConfig
from bellkit.deep.losses import td_target
from bellkit.deep.updates import DQNCore


def tiny_core(**changes):
    cfg = DQNConfig(hidden_sizes=(3,), batch_size=3, buffer_size=8, learning_starts=0, gamma=0.9, **changes)
    return DQNCore(cfg, (2,), jnp.float32, 2)


W1 = np.array([[0.5, -1.0], [1.5, 0.25], [-0.75, 0.8]])
B1 = np.array([0.1, -0.2, 0.3])
W2 = np.array([[1.0, -0.5, 2.0], [0.3, 0.7, -1.2]])
B2 = np.array([0.05, -0.1])
TW1, TB1, TW2, TB2 = W1 * 0.5, B1 + 0.1, W2[::-1].copy(), B2 * 2


def set_params(core, w1, b1, w2, b2):
    net = core.network(jax.random.key(0))
    net = eqx.tree_at(lambda p: p.layers[0].weight, net, jnp.asarray(w1, jnp.float32))
    net = eqx.tree_at(lambda p: p.layers[0].bias, net, jnp.asarray(b1, jnp.float32))
    net = eqx.tree_at(lambda p: p.advantage_head.weight, net, jnp.asarray(w2, jnp.float32))
    net = eqx.tree_at(lambda p: p.advantage_head.bias, net, jnp.asarray(b2, jnp.float32))
    return core.params_of(net)


OBS = np.array([[1.0, 2.0], [-1.0, 0.5], [0.3, -2.0]])
NEXT = np.array([[0.5, 0.5], [2.0, -1.0], [-0.4, 1.0]])
ACTION = np.array([0, 1, 1])
REWARD = np.array([1.0, -2.0, 3.0])
DISCOUNT = np.array([0.9, 0.0, 0.9])


def q_numpy(x, w1, b1, w2, b2):
    return np.maximum(x @ w1.T + b1, 0.0) @ w2.T + b2


def hand_loss_and_grads(kind):
    target_q = q_numpy(NEXT, TW1, TB1, TW2, TB2)
    y = REWARD + DISCOUNT * target_q.max(axis=1)
    pre = OBS @ W1.T + B1
    h = np.maximum(pre, 0.0)
    q = h @ W2.T + B2
    td = q[np.arange(3), ACTION] - y
    if kind == "huber":
        losses = np.where(np.abs(td) <= 1, 0.5 * td**2, np.abs(td) - 0.5)
        dtd = np.clip(td, -1, 1) / 3
    else:
        losses = 0.5 * td**2
        dtd = td / 3
    gw1, gb1, gw2, gb2 = np.zeros_like(W1), np.zeros_like(B1), np.zeros_like(W2), np.zeros_like(B2)
    for i in range(3):
        a = ACTION[i]
        gw2[a] += dtd[i] * h[i]
        gb2[a] += dtd[i]
        dpre = W2[a] * dtd[i] * (pre[i] > 0)
        gw1 += np.outer(dpre, OBS[i])
        gb1 += dpre
    return losses.mean(), (gw1, gb1, gw2, gb2), td


@pytest.mark.parametrize("kind", ["huber", "squared"])
def test_loss_and_gradient_match_a_hand_computation(kind):
    core = tiny_core(loss=kind)
    params = set_params(core, W1, B1, W2, B2)
    target = set_params(core, TW1, TB1, TW2, TB2)
    batch = rb.Batch(
        obs=jnp.asarray(OBS, jnp.float32),
        action=jnp.asarray(ACTION, jnp.int32),
        reward=jnp.asarray(REWARD, jnp.float32),
        next_obs=jnp.asarray(NEXT, jnp.float32),
        discount=jnp.asarray(DISCOUNT, jnp.float32),
    )
    (loss, _), flat_grads = jax.value_and_grad(core.loss, has_aux=True)(params, target, batch)
    grads = core.model(flat_grads)  # the gradient as a network-shaped pytree
    want_loss, (gw1, gb1, gw2, gb2), td = hand_loss_and_grads(kind)
    assert np.abs(td).max() > 1 and np.abs(td).min() < 1  # both branches of the Huber loss are used
    np.testing.assert_allclose(float(loss), want_loss, rtol=1e-5)
    np.testing.assert_allclose(grads.layers[0].weight, gw1, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(grads.layers[0].bias, gb1, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(grads.advantage_head.weight, gw2, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(grads.advantage_head.bias, gb2, rtol=1e-5, atol=1e-6)


def test_dqn_and_double_dqn_targets():
    batch = rb.Batch(
        obs=jnp.zeros((2, 1)),
        action=jnp.zeros(2, jnp.int32),
        reward=jnp.array([1.0, 2.0]),
        next_obs=jnp.zeros((2, 1)),
        discount=jnp.array([0.5, 0.0]),
    )
    q_target = jnp.array([[1.0, 4.0, 2.0], [3.0, 0.0, 9.0]])
    q_online = jnp.array([[5.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(td_target(batch, q_target), [1 + 0.5 * 4, 2.0])
    # Double DQN: the online net picks action 0 (value 1 under the target net) and action 1
    np.testing.assert_allclose(td_target(batch, q_target, q_online), [1 + 0.5 * 1, 2.0])


def test_gradient_step_moves_toward_the_target_and_counts():
    core = tiny_core(learning_rate=1e-2)
    state = core.init(jax.random.key(0))
    for t in range(6):
        o = jnp.array([[t * 0.1, 1.0]])
        state = state._replace(
            replay=rb.add(
                state.replay, o, jnp.array([t % 2]), jnp.array([1.0]), o, jnp.array([True]), jnp.array([True])
            )
        )
    before = None
    step = jax.jit(core.gradient_step)
    for _ in range(200):
        state, loss = step(state)
        before = float(loss) if before is None else before
    assert int(state.updates) == 200
    assert float(loss) < 0.05 * before  # every target is the reward 1 (terminal): Q(s, a) -> 1


def test_hard_and_polyak_target_updates():
    hard = tiny_core()
    s = hard.init(jax.random.key(1))
    s = s._replace(params=s.params + 1.0)
    s2 = hard.update_target(s)
    assert all(
        jnp.array_equal(a, b)
        for a, b in zip(jax.tree.leaves(s2.target_params), jax.tree.leaves(s.params), strict=True)
    )
    soft = tiny_core(tau=0.25)
    s3 = soft.update_target(s)
    for new, old, online in zip(
        jax.tree.leaves(s3.target_params),
        jax.tree.leaves(s.target_params),
        jax.tree.leaves(s.params),
        strict=True,
    ):
        np.testing.assert_allclose(new, 0.25 * online + 0.75 * old, rtol=1e-6)


def test_epsilon_schedule_is_linear_then_flat():
    core = tiny_core(exploration_fraction=0.5, exploration_initial_eps=1.0, exploration_final_eps=0.1)
    horizon = core.exploration_horizon(1000)
    assert horizon == 500
    eps = [float(core.epsilon(jnp.int32(t), horizon)) for t in (0, 250, 500, 900)]
    np.testing.assert_allclose(eps, [1.0, 0.55, 0.1, 0.1], rtol=1e-6)


def test_dueling_head_is_value_plus_centred_advantage():
    cfg = DQNConfig(hidden_sizes=(4,), dueling=True)
    core = DQNCore(cfg, (3,), jnp.float32, 5)
    net = core.network(jax.random.key(2))
    x = jnp.array([0.2, -0.4, 1.0])
    h = jax.nn.relu(net.layers[0](x))
    adv = net.advantage_head(h)
    want = net.value_head(h) + adv - adv.mean()
    np.testing.assert_allclose(net(x), want, rtol=1e-6)
    np.testing.assert_allclose(jnp.mean(net(x)), net.value_head(h)[0], rtol=1e-5)
