"""Convergence, the two paths agreeing, determinism, and bad configurations."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import ks_2samp

import bellkit as bk
from bellkit.tabular import CountStep, Exponential, Softmax, TabularConfig, learn
from bellkit.tabular.exploration import UCB


@pytest.fixture(scope="module")
def frozen():
    return bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)


def test_q_learning_converges_to_q_star_on_robot_line():
    m = bk.examples.robot_line()
    q_star = bk.value_iteration(m, tol=1e-9).Q
    res = bk.q_learning(
        m, steps=3_000_000, alpha=CountStep(0.6), epsilon=0.5, seed=0, seeds=4, evaluate=False
    )
    err = np.abs(res.Q - q_star).max(axis=(1, 2))
    assert (err < 5.0).all(), err  # |Q*| is up to 524: under 1% on every seed


def test_q_learning_converges_on_frozenlake(frozen):
    q_star = bk.value_iteration(frozen, tol=1e-10).Q
    res = bk.q_learning(
        frozen, steps=2_000_000, alpha=CountStep(0.6), epsilon=0.5, seed=1, seeds=4, evaluate=False
    )
    err = np.abs(res.Q - q_star).max(axis=(1, 2))
    assert (err < 0.05).all(), err


def test_frozenlake_success_within_002_of_optimal_on_9_of_10_seeds(frozen):
    m = frozen.replace(gamma=1.0)  # success probability = undiscounted value from the start
    optimal = float(m.initial @ bk.policy_iteration(m).V)
    # Budget: 10^6 steps per seed, alpha = 1 / N(s, a)^0.6, epsilon = 0.5.
    res = bk.q_learning(
        frozen, steps=1_000_000, alpha=CountStep(0.6), epsilon=0.5, seed=2, seeds=10, evaluate=False
    )
    success = np.array([m.initial @ bk.evaluate_policy(m, pol) for pol in res.policy])
    assert (success >= optimal - 0.02).sum() >= 9, (optimal, success)


def test_taxi_greedy_policy_optimal_on_all_10_seeds():
    m = bk.FiniteMDP.from_gymnasium("Taxi-v4", 0.99)
    opt = bk.policy_iteration(m)
    # Budget: 10^6 steps per seed, alpha = 1 (Taxi is deterministic), epsilon = 0.3, 200-step episodes.
    res = bk.q_learning(
        m, steps=1_000_000, alpha=1.0, epsilon=0.3, seed=3, seeds=10, evaluate=False, max_episode_steps=200
    )
    start = m.initial > 0
    for pol in res.policy:
        V = bk.evaluate_policy(m, pol)
        np.testing.assert_allclose(V[start], opt.V[start], atol=1e-6)


@pytest.mark.parametrize("algorithm", ["sarsa", "expected_sarsa", "double_q"])
def test_family_learns_frozenlake(frozen, algorithm):
    cfg = TabularConfig(algorithm=algorithm, steps=1_000_000, alpha=CountStep(0.6), epsilon=0.3)
    res = learn(frozen, cfg, seed=4, seeds=4)
    assert (res.greedy_value[:, -1] > res.optimal_value - 0.05).sum() >= 3, res.greedy_value[:, -1]


def test_gymnasium_env_step_and_the_compiled_model_agree_in_distribution(frozen):
    """The Python driver on Gymnasium's own FrozenLake (its env.step, its generator) and the compiled
    driver on the model read from it learn the same distribution of tables."""
    cfg = TabularConfig(
        steps=20_000, alpha=0.1, epsilon=0.2, gamma=frozen.gamma, max_episode_steps=100, n_checkpoints=1
    )
    py = learn(gym.make("FrozenLake-v1"), cfg, seed=5, seeds=24, backend="python")
    nb = learn(frozen, cfg, seed=5, seeds=24, backend="numba")
    assert py.backend == "python" and nb.backend == "numba"
    for a, b in [
        (py.Q_seeds[:, 0].max(axis=1), nb.Q_seeds[:, 0].max(axis=1)),
        ([len(r) for r in py.episode_returns], [len(r) for r in nb.episode_returns]),
    ]:
        assert ks_2samp(a, b).pvalue > 0.001


def test_generic_path_on_a_plain_gymnasium_env():
    env = gym.make("FrozenLake-v1", is_slippery=False)
    res = bk.q_learning(env, steps=5000, alpha=0.5, epsilon=0.3, gamma=0.9, seed=0)
    assert res.backend == "python" and res.q_error is None
    assert res.Q.shape == (16, 4) and res.returns.sum() > 0
    with pytest.raises(ValueError, match="gamma is required"):
        bk.q_learning(env, steps=10)


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_same_seed_same_q_bit_for_bit(frozen, backend):
    kw = {"steps": 3000, "alpha": 0.1, "epsilon": 0.2, "backend": backend, "evaluate": False}
    a = bk.q_learning(frozen, seed=7, **kw)
    b = bk.q_learning(frozen, seed=7, **kw)
    c = bk.q_learning(frozen, seed=8, **kw)
    np.testing.assert_array_equal(a.Q, b.Q)
    assert not np.array_equal(a.Q, c.Q)


def test_numba_results_do_not_depend_on_thread_count(frozen):
    import numba

    kw = {"steps": 2000, "seed": 1, "seeds": 8, "evaluate": False}
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = bk.sarsa(frozen, **kw)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one.Q, bk.sarsa(frozen, **kw).Q)


@pytest.mark.parametrize("explore", [Softmax(Exponential(1.0, 0.05, 0.9999)), UCB(0.5)])
@pytest.mark.parametrize("backend", ["python", "numba"])
def test_other_exploration_strategies_run_and_learn(frozen, explore, backend):
    res = bk.q_learning(
        frozen, steps=30_000, alpha=0.1, epsilon=explore, seed=0, backend=backend, n_checkpoints=2
    )
    assert np.isfinite(res.Q).all() and res.greedy_value[0, -1] > 0.2


def test_optimistic_initial_values_and_truncation(frozen):
    res = bk.q_learning(frozen, steps=5000, q_init=1.0, epsilon=0.0, max_episode_steps=10, seed=0)
    assert res.episode_lengths[0].max() <= 10
    assert (res.Q <= 1.0 + 1e-12).all()


def test_checkpoint_curves(frozen):
    res = bk.q_learning(frozen, steps=10_000, seed=0, n_checkpoints=5)
    assert res.checkpoints.tolist() == [2000, 4000, 6000, 8000, 10000]
    assert res.q_error.shape == (1, 5) and res.greedy_value.shape == (1, 5)
    np.testing.assert_array_equal(res.snapshots[0, -1], res.Q)
    # visit counts N(s, a) at each checkpoint: one visit per step, never decreasing
    assert res.visits.shape == (1, 5, 16, 4)
    assert res.visits[0].sum(axis=(1, 2)).tolist() == [2000, 4000, 6000, 8000, 10000]
    assert (np.diff(res.visits[0], axis=0) >= 0).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"steps": 0}, "steps must be a positive integer"),
        ({"alpha": 1.5}, r"alpha must be in \(0, 1\]"),
        ({"gamma": 2.0}, r"gamma must be in \[0, 1\]"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"seeds": 0}, "seeds must be a positive integer"),
        ({"seeds": []}, "or a non-empty list of seeds"),
        ({"backend": "gpu"}, "backend must be"),
    ],
)
def test_bad_configurations(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bk.q_learning(bk.examples.robot_line(), **kwargs)


def test_bad_env_and_masked_models():
    with pytest.raises(ValueError, match="Discrete observation and action spaces"):
        bk.q_learning(gym.make("CartPole-v1"), steps=10, gamma=0.9)
    with pytest.raises(ValueError, match="algorithm must be one of"):
        TabularConfig(algorithm="td_lambda")


def test_generic_path_learns_cliff_walking():
    env = gym.make("CliffWalking-v1")
    res = bk.q_learning(env, steps=20_000, alpha=0.5, epsilon=0.1, gamma=0.99, seed=0)
    m = bk.FiniteMDP.from_gymnasium("CliffWalking-v1", 0.99)
    # The greedy policy reaches the goal from the start: its value is finite and above falling in the cliff.
    V = bk.evaluate_policy(m, res.policy)
    assert V[36] > -20, V[36]


@pytest.mark.parametrize("backend", ["python", "numba"])
@pytest.mark.parametrize("algorithm", ["q_learning", "expected_sarsa", "double_q"])
def test_models_with_an_action_mask(backend, algorithm):
    """The gambler: stakes above min(s, goal - s) are disallowed; the env raises if one is taken."""
    m = bk.examples.gambler(p_heads=0.4, goal=10)
    steps = 20_000 if backend == "python" else 400_000
    cfg = TabularConfig(algorithm=algorithm, steps=steps, alpha=CountStep(0.7), epsilon=0.5, n_checkpoints=2)
    res = learn(m, cfg, seed=0, backend=backend)
    Q = res.Q
    assert np.isneginf(Q[~m.allowed]).all() and np.isfinite(Q[m.allowed]).all()
    assert res.q_error[0, -1] < (0.1 if backend == "numba" else 0.25), res.q_error
