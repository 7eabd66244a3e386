"""Every transition and reward of the exploration test beds, against their sources."""

import numpy as np
import pytest

import bellkit as bk
from bellkit.mdp.registry import resolve


def _T(mdp):
    return np.asarray(mdp.to_dense().T)


def test_riverswim_strehl_littman_every_transition():
    m = bk.examples.riverswim()
    T, L, R = _T(m), 0, 1
    assert (m.n_states, m.n_actions, m.actions) == (6, 2, ("left", "right"))
    for s in range(6):
        assert T[s, L, max(0, s - 1)] == 1.0  # left: one state left, deterministically
    np.testing.assert_array_equal(T[0, R], [0.7, 0.3, 0, 0, 0, 0])
    for s in range(1, 5):
        expected = np.zeros(6)
        expected[[s - 1, s, s + 1]] = [0.1, 0.6, 0.3]
        np.testing.assert_array_equal(T[s, R], expected)
    np.testing.assert_array_equal(T[5, R], [0, 0, 0, 0, 0.7, 0.3])
    np.testing.assert_array_equal(m.initial, [0, 0.5, 0.5, 0, 0, 0])
    paid = m.transition_rewards.toarray().reshape(6, 2, 6)
    expected_paid = np.zeros((6, 2, 6))
    expected_paid[0, L, 0], expected_paid[5, R, 5] = 5.0, 10_000.0
    np.testing.assert_array_equal(paid, expected_paid)  # on the transition, as the source pays
    assert m.R[5, R] == pytest.approx(3000.0) and m.R[0, L] == 5.0  # the planners' expectation
    assert m.gamma == 0.95


def test_riverswim_env_pays_on_the_transition():
    env = bk.examples.riverswim().to_env(seed=3)
    env.reset()
    env.unwrapped._state = 5
    seen = set()
    for _ in range(300):
        s = int(env.unwrapped._state)
        s2, r, *_ = env.step(1)
        seen.add((s, int(s2), r))
        if s2 != 5:
            env.unwrapped._state = 5
    assert seen == {(5, 5, 10_000.0), (5, 4, 0.0)}


def test_riverswim_osband_every_transition():
    m = bk.examples.riverswim("osband")
    T = _T(m)
    for s in range(6):
        assert T[s, 0, max(0, s - 1)] == 1.0
    np.testing.assert_array_equal(T[0, 1], [0.4, 0.6, 0, 0, 0, 0])
    for s in range(1, 5):
        expected = np.zeros(6)
        expected[[s - 1, s, s + 1]] = [0.05, 0.6, 0.35]
        np.testing.assert_allclose(T[s, 1], expected)
    np.testing.assert_array_equal(T[5, 1], [0, 0, 0, 0, 0.4, 0.6])
    R = np.zeros((6, 2))
    R[0, 0], R[5, 1] = 0.005, 1.0
    np.testing.assert_array_equal(m.R, R)
    assert m.transition_rewards is None and m.initial[0] == 1.0
    assert bk.examples.RIVERSWIM_OSBAND_HORIZON == 20 == resolve("riverswim-osband").horizon


def test_six_arms_every_transition():
    m = bk.examples.six_arms()
    T = _T(m)
    reach = [1.0, 0.15, 0.10, 0.05, 0.03, 0.01]
    pay = [50, 133, 300, 800, 1660, 6000]
    for a in range(6):
        assert T[0, a, a + 1] == reach[a] and T[0, a, 0] == pytest.approx(1 - reach[a])
        assert m.R[0, a] == 0
    for arm in range(1, 7):
        stays = [0, 1, 2, 3, 5] if arm == 1 else [arm - 1]
        for a in range(6):
            if a in stays:
                assert T[arm, a, arm] == 1.0 and m.R[arm, a] == pay[arm - 1]
            else:
                assert T[arm, a, 0] == 1.0 and m.R[arm, a] == 0
    assert m.initial[0] == 1.0


def test_published_ceilings():
    assert round(bk.exploration.optimal_total_reward(bk.examples.riverswim(), 5000)) == 3_336_494
    assert round(bk.exploration.optimal_total_reward(bk.examples.six_arms(), 5000)) == 29_400_000


@pytest.mark.parametrize("seed", [None, 0, 7])
def test_deep_sea_against_bsuite_dynamics(seed):
    n = 6
    m = bk.examples.deep_sea(n, seed=seed)
    mapping = np.ones((n, n), int) if seed is None else np.random.RandomState(seed).binomial(1, 0.5, [n, n])
    T = _T(m)
    end = n * n
    for r in range(n):
        for c in range(n):
            s = r * n + c
            for a in range(2):
                right = a == mapping[r, c]
                c2 = min(c + 1, n - 1) if right else max(c - 1, 0)
                nxt = end if r == n - 1 else (r + 1) * n + c2
                assert T[s, a, nxt] == 1.0
                expected = (-0.01 / n + (1.0 if c == n - 1 else 0.0)) if right else 0.0
                assert m.R[s, a] == pytest.approx(expected)
    assert m.terminal[end] and m.initial[0] == 1.0
    # always right: n - 1 moves at 0.01/n each, then 1 - 0.01/n at the bottom right
    assert m.initial @ bk.backward_induction(m, n).V == pytest.approx(1 - 0.01)


def test_transition_rewards_are_checked_and_saved(tmp_path):
    m = bk.examples.riverswim()
    with pytest.raises(ValueError, match="not the expectation of its transition rewards"):
        m.replace(R=np.zeros((6, 2)))
    with pytest.raises(ValueError, match="transition_rewards must have shape"):
        m.replace(transition_rewards=np.zeros((6, 2)))
    with pytest.raises(ValueError, match="finite"):
        bad = m.transition_rewards.toarray().reshape(6, 2, 6)
        bad[0, 0, 0] = np.nan
        m.replace(transition_rewards=bad)
    m.save(tmp_path / "rs.npz")
    back = bk.FiniteMDP.load(tmp_path / "rs.npz")
    assert back == m and back.transition_rewards is not None
    assert back != m.replace(transition_rewards=None, R=m.R)


def test_compiled_learners_pay_transition_rewards():
    """The tabular compiled driver's model pays 10,000 on the stay at 5 and 0 on the slide back."""
    from bellkit.tabular.fast import compiled_model

    m = bk.examples.riverswim()
    model = compiled_model(m)
    row = 5 * 2 + 1
    entries = range(model.indptr[row], model.indptr[row + 1])
    paid = {int(model.indices[k]): float(model.reward[k]) for k in entries}
    assert paid == {4: 0.0, 5: 10_000.0}
    plain = compiled_model(bk.examples.robot_line())  # without transition rewards: R[s, a] on each entry
    assert plain.reward.max() == 100.0
