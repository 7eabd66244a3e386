"""The replay buffer: ring overwrite, uniform sampling, n-step returns on hand-made transitions."""

import jax
import jax.numpy as jnp
import numpy as np

from bellkit.deep import replay as rb


def filled(capacity, steps, num_envs=1):
    """steps: list of (reward, terminated, truncated) for env 0 (other envs copy it)."""
    r = rb.init_replay(capacity, num_envs, (1,), jnp.float32)
    for t, (rew, term, trunc) in enumerate(steps):
        o = jnp.full((num_envs, 1), float(t))
        r = rb.add(
            r,
            o,
            jnp.zeros(num_envs, jnp.int32),
            jnp.full(num_envs, rew),
            o + 0.5,
            jnp.full(num_envs, term),
            jnp.full(num_envs, term or trunc),
        )
    return r


def test_ring_buffer_overwrites_the_oldest():
    r = filled(4, [(float(t), False, False) for t in range(6)])
    assert int(r.size) == 4 and int(r.pos) == 2
    np.testing.assert_array_equal(np.asarray(r.obs[:, 0, 0]), [4, 5, 2, 3])


def test_one_step_batch():
    r = filled(8, [(1.0, False, False), (2.0, True, False), (3.0, False, False)])
    b = rb.nstep_batch(r, jnp.array([0, 1]), jnp.array([0, 0]), 1, 0.9)
    np.testing.assert_allclose(b.reward, [1.0, 2.0])
    np.testing.assert_allclose(b.discount, [0.9, 0.0])
    np.testing.assert_allclose(b.next_obs[:, 0], [0.5, 1.5])


def test_three_step_returns_stop_at_termination_and_truncation():
    # t:      0     1     2(term)  3     4(trunc)  5     6     7
    steps = [(1, 0, 0), (2, 0, 0), (4, 1, 0), (8, 0, 0), (16, 0, 1), (32, 0, 0), (64, 0, 0), (128, 0, 0)]
    r = filled(8, [(float(a), bool(b), bool(c)) for a, b, c in steps])
    g = 0.5
    b = rb.nstep_batch(r, jnp.array([0, 1, 2, 3, 5]), jnp.zeros(5, jnp.int32), 3, g)
    np.testing.assert_allclose(
        b.reward,
        [1 + g * 2 + g**2 * 4, 2 + g * 4, 4, 8 + g * 16, 32 + g * 64 + g**2 * 128],
    )
    # terminated inside the window: no bootstrap; truncated: bootstrap from the final observation
    np.testing.assert_allclose(b.discount, [0.0, 0.0, 0.0, g**2, g**3])
    np.testing.assert_allclose(b.next_obs[:, 0], [2.5, 2.5, 2.5, 4.5, 7.5])


def test_sample_never_starts_a_window_that_crosses_the_write_position():
    steps = [(float(t), False, False) for t in range(11)]  # capacity 8: slots hold t = 3..10
    r = filled(8, steps)
    b = rb.sample(r, jax.random.key(0), 4000, 3, 1.0)
    starts = np.asarray(b.obs[:, 0])
    assert set(np.unique(starts)) == set(range(3, 9))  # t = 9, 10 have no complete window yet
    np.testing.assert_allclose(np.asarray(b.reward), 3 * starts + 3)  # t + (t+1) + (t+2)
    counts = np.bincount(starts.astype(int) - 3)
    assert counts.min() > 4000 / 6 * 0.85  # uniform over the six valid starts


def test_sample_covers_every_env():
    r = filled(8, [(1.0, False, False)] * 5, num_envs=3)
    r = r._replace(action=r.action.at[:, 1].set(1).at[:, 2].set(2))
    b = rb.sample(r, jax.random.key(1), 600, 1, 0.9)
    assert set(np.unique(np.asarray(b.action))) == {0, 1, 2}
