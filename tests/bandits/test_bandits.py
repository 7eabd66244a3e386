"""Sutton & Barto's Figures 2.2-2.5 and regret against the Lai-Robbins and Auer et al. bounds."""

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bellkit import bandits as b
from bellkit.bandits._kernels import klucb_indices
from bellkit.bandits.policies import bernoulli_kl

RUNS, STEPS = 2000, 1000


def last(x, n=100):
    return float(x[:, -n:].mean())


@pytest.fixture(scope="module")
def fig22():
    return b.simulate(
        b.Testbed(),
        {"0": b.EpsilonGreedy(0.0), "0.01": b.EpsilonGreedy(0.01), "0.1": b.EpsilonGreedy(0.1)},
        RUNS,
        STEPS,
        seed=1,
    )


def test_figure_2_2(fig22):
    # Read off the figure at step ~1000: average reward about 1.0 / 1.3 / 1.4; optimal action
    # about 36% / 55-60% / 80%. Tolerances: about 4 standard errors across 2000 runs.
    assert last(fig22["0"].rewards) == pytest.approx(1.0, abs=0.08)
    assert last(fig22["0.01"].rewards) == pytest.approx(1.28, abs=0.08)
    assert last(fig22["0.1"].rewards) == pytest.approx(1.38, abs=0.06)
    assert last(fig22["0"].optimal) == pytest.approx(0.36, abs=0.04)
    assert last(fig22["0.01"].optimal) == pytest.approx(0.57, abs=0.06)
    assert last(fig22["0.1"].optimal) == pytest.approx(0.80, abs=0.04)
    # Early on greedy is ahead of epsilon = 0.1 (the figure's crossing near step 40-70).
    assert fig22["0"].rewards[:, 5:20].mean() > fig22["0.1"].rewards[:, 5:20].mean() - 0.02


def test_figure_2_3_optimistic_initial_values():
    res = b.simulate(
        b.Testbed(),
        {
            "optimistic": b.EpsilonGreedy(0.0, step_size=0.1, initial=5.0),
            "realistic": b.EpsilonGreedy(0.1, step_size=0.1),
        },
        RUNS,
        STEPS,
        seed=2,
    )
    assert last(res["optimistic"].optimal) > last(res["realistic"].optimal) + 0.04
    assert last(res["optimistic"].optimal) == pytest.approx(0.85, abs=0.05)
    # The early spike: at step 11 optimistic picks the best arm far more often than before or after.
    spike = res["optimistic"].optimal[:, 10].mean()
    assert spike > res["optimistic"].optimal[:, 14].mean() + 0.1 and spike > 0.35


def test_figure_2_4_ucb_beats_epsilon_greedy():
    res = b.simulate(b.Testbed(), {"ucb": b.UCB1(2.0), "eps": b.EpsilonGreedy(0.1)}, RUNS, STEPS, seed=3)
    assert last(res["ucb"].rewards) == pytest.approx(1.5, abs=0.07)
    assert last(res["ucb"].rewards) > last(res["eps"].rewards) + 0.05
    # UCB's spike at step 11 (all arms tried once; the estimated best is chosen by all runs).
    assert res["ucb"].rewards[:, 10].mean() > res["ucb"].rewards[:, 12].mean() + 0.15


def test_figure_2_5_gradient_bandit():
    res = b.simulate(
        b.Testbed(offset=4.0),
        {
            "0.1 baseline": b.GradientBandit(0.1),
            "0.4 baseline": b.GradientBandit(0.4),
            "0.1": b.GradientBandit(0.1, baseline=False),
            "0.4": b.GradientBandit(0.4, baseline=False),
        },
        RUNS,
        STEPS,
        seed=4,
    )
    opt = {k: last(v.optimal) for k, v in res.items()}
    assert opt["0.1 baseline"] > opt["0.4 baseline"] > opt["0.1"] > opt["0.4"], opt
    assert opt["0.1 baseline"] == pytest.approx(0.85, abs=0.05)


@pytest.mark.parametrize("means", [[0.5, 0.6], list(np.linspace(0.1, 0.9, 9))])
def test_regret_at_10k_against_lai_robbins_and_auer(means):
    T, runs = 10_000, 200
    problem = b.BernoulliBandit(means)
    res = b.simulate(
        problem,
        {"klucb": b.KLUCB(), "ts": b.ThompsonSampling(), "ucb1": b.UCB1(math.sqrt(2))},
        runs,
        T,
        seed=5,
    )
    lr = b.lai_robbins_constant(means) * math.log(T)
    regret = {k: float(v.cumulative_regret[:, -1].mean()) for k, v in res.items()}
    assert regret["klucb"] < 2.0 * lr, (regret, lr)
    assert regret["ts"] < 2.0 * lr, (regret, lr)
    mu = np.asarray(means)
    gaps = mu.max() - mu[mu < mu.max()]
    auer = float(np.sum(8 * math.log(T) / gaps) + (1 + math.pi**2 / 3) * gaps.sum())
    assert regret["ucb1"] < auer, (regret, auer)
    assert regret["klucb"] < regret["ucb1"]


def test_klucb_kernel_matches_bisection():
    rng = np.random.default_rng(0)
    n = rng.integers(0, 50, (500, 6)).astype(float)
    p = np.round(rng.random((500, 6)) * np.maximum(n, 1)) / np.maximum(n, 1)
    out = np.empty_like(p)
    for t in (3.0, 1000.0):
        klucb_indices(p, n, math.log(t), out)
        lo, hi = p.copy(), np.ones_like(p)
        bound = np.where(n > 0, math.log(t) / np.maximum(n, 1), np.inf)
        for _ in range(60):
            mid = (lo + hi) / 2
            ok = bernoulli_kl(p, mid) <= bound
            lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
        np.testing.assert_allclose(np.where(n > 0, out, 0), np.where(n > 0, lo, 0), atol=1e-9)
        assert np.isinf(out[n == 0]).all()


def test_common_random_numbers_and_determinism():
    a = b.simulate(b.Testbed(), {"x": b.EpsilonGreedy(0.1), "y": b.EpsilonGreedy(0.1)}, 50, 100, seed=7)
    again = b.simulate(b.Testbed(), b.EpsilonGreedy(0.1), 50, 100, seed=7)
    np.testing.assert_array_equal(a["x"].regret.max(axis=1) >= 0, True)
    one = b.simulate(b.Testbed(), {"x": b.EpsilonGreedy(0.1)}, 50, 100, seed=7)["x"]
    np.testing.assert_array_equal(one.rewards, a["x"].rewards)
    assert again.rewards.shape == (50, 100)
    # Same problems for every policy: the optimal arm's identity agrees wherever both chose it.
    both = a["x"].optimal & a["y"].optimal
    np.testing.assert_array_equal(a["x"].actions[both], a["y"].actions[both])


def test_nonstationary_testbed_and_discounted_ucb():
    problem = b.Testbed(mean_sd=0.0, walk_sd=0.01)
    res = b.simulate(
        problem,
        {
            "avg": b.EpsilonGreedy(0.1),
            "const": b.EpsilonGreedy(0.1, step_size=0.1),
            "ducb": b.DiscountedUCB(0.98, c=0.5),
        },
        500,
        3000,
        seed=8,
    )
    # Exercise 2.5: a constant step size tracks drifting means better than sample averages.
    assert last(res["const"].rewards, 500) > last(res["avg"].rewards, 500)
    assert last(res["ducb"].rewards, 500) > last(res["avg"].rewards, 500)


@pytest.mark.parametrize(
    "problem", [b.BernoulliBandit([0.2, 0.8]), b.GaussianBandit([0.0, 1.0, -1.0]), b.Testbed()]
)
def test_envs_pass_the_checker(problem):
    env = problem.to_env(seed=0)
    check_env(env, skip_render_check=True)
    _, info = env.reset(seed=3)
    _, reward, terminated, truncated, info = env.step(info["optimal_action"])
    assert terminated and not truncated and "expected_reward" in info and isinstance(reward, float)


def test_exp3_and_parse_and_errors():
    res = b.simulate(b.BernoulliBandit([0.2, 0.8]), b.EXP3(0.1), 100, 2000, seed=0)
    assert last(res.optimal, 500) > 0.8
    assert isinstance(b.parse_policy("ucb:1.5"), b.UCB1) and b.parse_policy("ucb:1.5").c == 1.5
    assert b.parse_policy("optimistic:5").initial == 5.0 and b.parse_policy("ts:gaussian").prior == "gaussian"
    with pytest.raises(ValueError, match="unknown bandit policy 'softmax:1'"):
        b.parse_policy("softmax:1")
    with pytest.raises(ValueError, match="arm 1 has mean 1.5"):
        b.BernoulliBandit([0.1, 1.5])
    with pytest.raises(ValueError, match="at least 2 arms"):
        b.GaussianBandit([0.0])
    with pytest.raises(ValueError, match="EXP3 needs rewards in"):
        b.simulate(b.GaussianBandit([0.0, 5.0]), b.EXP3(0.1), 10, 10, seed=0)
    with pytest.raises(ValueError, match="runs must be a positive integer"):
        b.simulate(b.Testbed(), b.UCB1(), 0, 10)


def test_user_policies_are_checked_every_step():
    class Broken:
        def init(self, runs, k):
            return {}

        def select(self, state, t, rng):
            return np.full(4, 99 if t == 3 else 0)

        def update(self, state, arms, rewards, t):
            state["updates"] = state.get("updates", 0) + 1

    with pytest.raises(ValueError, match="Broken.select returned invalid arms at step 3"):
        b.simulate(b.Testbed(), Broken(), 4, 10, seed=0)


def test_thompson_with_the_beta_prior_refuses_rewards_outside_0_1_by_name():
    """On the Gaussian testbed the Beta posterior does not exist: a clear error, not numpy's ``b <= 0``."""
    with pytest.raises(ValueError, match="Beta prior needs rewards in \\[0, 1\\]; use ts:gaussian"):
        b.simulate(b.Testbed(k=5), {"ts": b.ThompsonSampling()}, runs=2, steps=50, seed=0)
    b.simulate(b.Testbed(k=5), {"ts": b.ThompsonSampling(prior="gaussian")}, runs=2, steps=50, seed=0)
