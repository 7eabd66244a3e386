"""The exploration agents: extended value iteration against brute force, PSRL's posterior, the two drivers, regret."""

import numpy as np
import pytest
from scipy.optimize import linprog

import bellkit as bk
from bellkit.exploration import kernels as k
from bellkit.exploration.run import gain_vector
from bellkit.tabular.step import seed_state


def _brute_inner(p_hat, eps, V):
    """max p . V over the simplex within L1 distance eps of p_hat, as a linear program in (p, u)."""
    S = len(V)
    c = np.concatenate([-V, np.zeros(S)])
    # p - p_hat <= u, p_hat - p <= u, sum u <= eps
    A_ub = np.block([[np.eye(S), -np.eye(S)], [-np.eye(S), -np.eye(S)], [np.zeros((1, S)), np.ones((1, S))]])
    b_ub = np.concatenate([p_hat, -p_hat, [eps]])
    A_eq = np.concatenate([np.ones(S), np.zeros(S)])[None]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=[(0, 1)] * S + [(0, None)] * S)
    assert res.success
    return -res.fun


@pytest.mark.parametrize("case", range(40))
def test_optimistic_expectation_is_the_brute_force_maximum(case):
    rng = np.random.default_rng(case)
    S = int(rng.integers(2, 7))
    p_hat = rng.dirichlet(np.full(S, 0.5))
    V = rng.normal(size=S) * 10
    if case % 5 == 0:
        V[rng.integers(S)] = V.max()  # ties in V
    eps = float(rng.choice([0.0, 0.05, 0.3, 1.0, 2.5]))
    order = np.argsort(-V, kind="mergesort")
    assert k.optimistic_expectation(p_hat, eps, V, order) == pytest.approx(
        _brute_inner(p_hat, eps, V), abs=1e-8
    )


@pytest.mark.parametrize("gamma", [0.9, 1.0])
@pytest.mark.parametrize("case", range(6))
def test_extended_value_iteration_is_a_fixed_point_of_the_brute_force_optimistic_backup(gamma, case):
    rng = np.random.default_rng(100 + case)
    S, A = 3, 2
    P_hat = rng.dirichlet(np.ones(S), size=(S, A))
    r = rng.random((S, A))
    eps = rng.choice([0.0, 0.2, 0.6], size=(S, A))
    V, Q = np.zeros(S), np.zeros((S, A))
    pinned = np.zeros((S, A), dtype=bool)
    k.extended_value_iteration(P_hat, r, eps, pinned, 0.0, gamma, V, Q, 1e-12, 100_000)
    brute = np.array(
        [[r[s, a] + gamma * _brute_inner(P_hat[s, a], eps[s, a], V) for a in range(A)] for s in range(S)]
    )
    if gamma < 1:
        np.testing.assert_allclose(brute.max(axis=1), V, atol=1e-8)  # V = max_a brute-force backup
    else:
        gain = brute.max(axis=1) - V
        np.testing.assert_allclose(gain, gain[0], atol=1e-8)  # V + g = max_a backup: one optimistic gain
    np.testing.assert_allclose(Q, brute, atol=1e-8)


def test_normal_gamma_posterior_is_the_closed_form_and_sequential():
    x = np.array([3.0, -1.0, 4.5, 2.0, 0.5])
    prior = np.array([1.0, 2.0, 3.0, 4.0])
    mu, kappa, alpha, beta = k.normal_gamma_posterior(len(x), x.sum(), (x**2).sum(), prior)
    m, n = x.mean(), len(x)
    assert kappa == 2.0 + n and alpha == 3.0 + n / 2
    assert mu == pytest.approx((2.0 * 1.0 + n * m) / (2.0 + n))
    assert beta == pytest.approx(4.0 + ((x - m) ** 2).sum() / 2 + 2.0 * n * (m - 1.0) ** 2 / (2 * (2.0 + n)))
    post = prior.copy()
    for xi in x:  # one observation at a time, the posterior as the next prior
        post = np.array(k.normal_gamma_posterior(1, xi, xi * xi, post))
    np.testing.assert_allclose(post, [mu, kappa, alpha, beta])
    assert k.normal_gamma_posterior(0, 0.0, 0.0, prior) == tuple(prior)


def test_posterior_draws_have_the_posterior_means():
    S, A = 3, 1
    N = np.array([[10.0]] * S)
    Nsas = np.zeros((S, A, S))
    Nsas[:, 0] = [6.0, 3.0, 1.0]
    Rsum, R2sum = N * 2.0, N * 4.5  # mean 2, variance 0.5
    st = seed_state(1)
    P, r = np.zeros((S, A, S)), np.zeros((S, A))
    draws_p, draws_r = [], []
    for _ in range(4000):
        k.sample_posterior(N, Nsas, Rsum, R2sum, 1.0, np.array([0.0, 1.0, 1.0, 1.0]), st, P, r)
        draws_p.append(P[0, 0].copy())
        draws_r.append(r[0, 0])
    np.testing.assert_allclose(
        np.mean(draws_p, axis=0), np.array([7, 4, 2]) / 13, atol=0.01
    )  # Dirichlet mean
    mu, *_ = k.normal_gamma_posterior(10, 20.0, 45.0, np.array([0.0, 1.0, 1.0, 1.0]))
    assert np.mean(draws_r) == pytest.approx(mu, abs=0.03)


def test_gamma_draws_have_their_mean_and_variance():
    st = seed_state(5)
    for shape in (0.3, 1.0, 4.0):
        x = np.array([k.gamma_draw(shape, st) for _ in range(20_000)])
        assert x.mean() == pytest.approx(shape, rel=0.05) and x.var() == pytest.approx(shape, rel=0.1)


AGENTS = [
    "mbie",
    "mbie-eb",
    "rmax:4",
    "ce:0.2",
    "psrl",
    "psrl:1:tsde",
    "ucrl2",
    "q-learning:0.2",
    "optimistic-q",
]


@pytest.mark.parametrize("spec", AGENTS)
def test_python_and_compiled_drivers_give_the_same_numbers(spec):
    m = bk.examples.riverswim()
    a = bk.exploration.run(m, spec, 600, seeds=2, seed=4)
    b = bk.exploration.run(m, spec, 600, seeds=2, seed=4, driver="python")
    np.testing.assert_array_equal(a.rewards, b.rewards)
    np.testing.assert_array_equal(a.regret, b.regret)
    np.testing.assert_array_equal(a.policies, b.policies)


@pytest.mark.parametrize("spec", ["ucbvi", "ucbvi:hoeffding", "psrl", "ucrl2", "ce:0.1", "q-learning:0.1"])
def test_episodic_drivers_agree(spec):
    m = bk.examples.riverswim("osband")
    a = bk.exploration.run(m, spec, 400, seeds=2, seed=1, horizon=20)
    b = bk.exploration.run(m, spec, 400, seeds=2, seed=1, horizon=20, driver="python")
    np.testing.assert_array_equal(a.rewards, b.rewards)
    np.testing.assert_array_equal(a.regret, b.regret)


@pytest.mark.parametrize("spec", AGENTS)
def test_regret_is_exact_and_never_negative(spec):
    m = bk.examples.riverswim()
    r = bk.exploration.run(m, spec, 800, seeds=3, seed=0)
    assert r.rewards.shape == r.regret.shape == r.realized_regret.shape == (3, 800)
    assert (np.diff(r.regret, axis=1) >= -1e-6).all()  # g* - g^pi(s) >= 0 every step
    np.testing.assert_array_equal(r.total_reward, r.rewards.sum(axis=1))
    np.testing.assert_allclose(r.realized_regret[:, -1], 800 * r.optimum - r.total_reward)
    assert r.policies.shape == (3, 10, 6) and set(np.unique(r.policies)) <= {0, 1}
    again = bk.exploration.run(m, spec, 800, seeds=3, seed=0)
    np.testing.assert_array_equal(r.rewards, again.rewards)  # same seed, same numbers


def test_optimal_gain_and_multichain_gains():
    m = bk.examples.riverswim()
    g = bk.exploration.optimal_gain(m)
    np.testing.assert_allclose(g, g[0])
    assert g[0] == pytest.approx(bk.exploration.optimal_total_reward(m, 200_000) / 200_000, rel=1e-3)
    six = bk.examples.six_arms().to_dense()
    T = np.asarray(six.T)
    policy = np.array([0, 0, 0, 0, 0, 0, 5])  # the hub reaches arm 1 and stays; arm 6 (if there) stays
    P = T[np.arange(7), policy]
    r = six.R[np.arange(7), policy]
    gains = gain_vector(P, r)
    assert gains[6] == 6000 and gains[0] == pytest.approx(50) and gains[1] == 50
    np.testing.assert_allclose(gains[2:6], 50)  # the other arms return to the hub


def test_negative_rewards_and_terminal_states_restart():
    """An episode that ends restarts: FrozenLake's gain is its goals per step; slow-grid's is -1 always."""
    lake = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)
    g = bk.exploration.optimal_gain(lake)
    np.testing.assert_allclose(g, g[0])
    assert 0 < g[0] < 1
    r = bk.exploration.run(lake, "ucrl2", 3000, seeds=2, seed=0)
    assert (np.diff(r.regret, axis=1) >= -1e-9).all() and r.regret[:, -1].min() > 0
    grid = bk.examples.slow_grid(3, gamma=0.9)  # -1 on every step, the goal's included
    np.testing.assert_allclose(bk.exploration.optimal_gain(grid), -1.0)
    r = bk.exploration.run(grid, "psrl", 500, seeds=2, seed=0)  # r_max is the magnitude, 1
    assert r.ceiling == pytest.approx(-500) and np.isnan(r.summary()["fraction of ceiling"])
    np.testing.assert_allclose(r.regret, 0.0, atol=1e-9)


def test_episodic_policies_are_recorded():
    r = bk.exploration.run(bk.examples.riverswim("osband"), "psrl", 20_000, seeds=2, seed=0, horizon=20)
    assert r.policies.shape == (2, 10, 6) and (r.policies[:, -1, :] == 1).mean() > 0.5  # mostly right


def test_episodic_regret_counts_exact_episode_values():
    m = bk.examples.riverswim("osband")
    r = bk.exploration.run(m, "psrl", 2000, seeds=2, seed=0, horizon=20)
    optimum = float(m.initial @ bk.backward_induction(m.replace(gamma=1.0), 20).V)
    assert r.optimum == pytest.approx(optimum)
    assert (np.diff(r.regret, axis=1) >= -1e-9).all()
    steps_with_regret = np.flatnonzero(np.diff(r.regret[0], prepend=0) > 0) + 1
    assert (steps_with_regret % 20 == 0).all()  # counted at the episodes' last steps
    assert r.ceiling == pytest.approx(100 * optimum)


def test_sublinear_regret_on_osband_riverswim():
    m = bk.examples.riverswim("osband")
    for spec in ("psrl", "ucbvi", "ucrl2"):
        reg = bk.exploration.run(m, spec, 100_000, seeds=3, seed=0, horizon=20).regret.mean(axis=0)
        assert reg[-1] < 1.6 * reg[len(reg) // 2 - 1], spec
    q = bk.exploration.run(m, "q-learning:0.1", 100_000, seeds=3, seed=0, horizon=20).regret.mean(axis=0)
    assert q[-1] > 1.9 * q[len(q) // 2 - 1]  # linear


def test_strehl_littman_riverswim_figure():
    """Their Figure: MBIE ~3.17e6, MBIE-EB ~3.09e6, R-MAX ~3.01e6 over 5000 steps (read off a plot)."""
    m = bk.examples.riverswim()
    for spec, published in (("mbie", 3.17e6), ("mbie-eb", 3.09e6), ("rmax:16", 3.01e6)):
        total = bk.exploration.run(m, spec, 5000, seeds=30, seed=0).total_reward.mean()
        assert abs(total - published) < 0.07 * published, (spec, total)
    q = bk.exploration.run(m, "q-learning:0.1", 5000, seeds=10, seed=0).total_reward.mean()
    assert q < 0.05 * 3.336e6  # epsilon-greedy stays at the left bank


def test_bad_specs_and_options_are_named():
    m = bk.examples.riverswim()
    with pytest.raises(ValueError, match="unknown exploration agent 'e3'"):
        bk.exploration.run(m, "e3", 10)
    with pytest.raises(ValueError, match="delta must be in"):
        bk.exploration.run(m, "mbie:2", 10)
    with pytest.raises(ValueError, match="ucbvi is episodic"):
        bk.exploration.run(m, "ucbvi", 10)
    with pytest.raises(ValueError, match="steps must be a positive integer"):
        bk.exploration.run(m, "psrl", 0)
    with pytest.raises(ValueError, match="driver must be"):
        bk.exploration.run(m, "psrl", 10, driver="gpu")
    with pytest.raises(ValueError, match="needs the model's gamma < 1"):
        bk.exploration.run(m.replace(gamma=1.0), "mbie", 10)
    with pytest.raises(ValueError, match="r_max must be > 0"):
        bk.exploration.run(m, "mbie", 10, r_max=-1.0)
    with pytest.raises(ValueError, match="nothing to explore"):
        bk.exploration.run(m.replace(R=np.zeros((6, 2)), transition_rewards=None), "mbie", 10)
    with pytest.raises(ValueError, match="needs about"):
        bk.exploration.run(m, "mbie", 10**9, seeds=10**6)
    with pytest.raises(ValueError, match="horizon must be at most steps"):
        bk.exploration.run(m, "psrl", 10, horizon=11)
    with pytest.raises(ValueError, match="epochs must be one of doubling, tsde"):
        bk.exploration.run(m, "psrl:1:often", 10)
    with pytest.raises(ValueError, match="seeds must be"):
        bk.exploration.run(m, "mbie", 10, seeds=[])
