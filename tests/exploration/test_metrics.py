"""Steps to optimal, read from what a run recorded; and R-MAX's one rule against the model it stands for."""

from dataclasses import replace

import numpy as np
import pytest

import bellkit as bk
from bellkit.estimation import ModelEstimator
from bellkit.exploration import kernels as k
from bellkit.exploration import policy_gains, run, steps_to_optimal


def test_steps_to_optimal_is_the_first_checkpoint_whose_policy_is_optimal():
    mdp = bk.examples.robot_line()
    best = bk.policy_iteration(mdp).policy
    worst = 1 - best  # on the line, the other action everywhere
    res = run(mdp, "rmax:10", 30, seeds=3, seed=0, checkpoints=3)
    assert list(res.checkpoints) == [10, 20, 30]
    policies = np.stack(
        [
            [worst, best, best],  # optimal from the second checkpoint
            [worst, worst, worst],  # never
            [best, worst, best],  # at the first, whatever comes after
        ]
    )
    out = steps_to_optimal(replace(res, policies=policies), mdp)
    np.testing.assert_array_equal(out, [20.0, np.inf, 10.0])


def test_rmax_finds_the_far_reward_on_the_robot_line_and_epsilon_greedy_q_learning_does_not():
    mdp = bk.examples.robot_line()
    rmax = steps_to_optimal(run(mdp, "rmax:10", 3000, seeds=3, seed=0, checkpoints=60), mdp)
    assert (rmax <= 1000).all()  # it tries every pair 10 times, then plans on the +100
    q = steps_to_optimal(run(mdp, "q-learning:0.1", 3000, seeds=3, seed=0, checkpoints=60), mdp)
    assert np.isinf(q).all()  # the lecture's "why exploration matters": it stays with the +1


def test_certainty_equivalence_and_rmax_learn_slippery_frozenlake():
    mdp = bk.FiniteMDP.from_gymnasium("FrozenLake-v1", 0.99)
    for spec in ("ce:0.3", "rmax:100"):
        out = steps_to_optimal(run(mdp, spec, 50_000, seeds=3, seed=1, checkpoints=50), mdp)
        assert np.isfinite(out).sum() >= 2, (spec, out)


def test_an_undiscounted_run_is_scored_by_its_gain():
    mdp = bk.examples.riverswim().replace(gamma=1.0)
    best = bk.relative_value_iteration(mdp).policy
    res = run(mdp, "ucrl2", 20, seeds=1, seed=0, checkpoints=2)
    out = steps_to_optimal(replace(res, policies=np.stack([[np.zeros_like(best), best]])), mdp)
    assert out[0] == res.checkpoints[1]
    assert mdp.initial @ policy_gains(mdp, best) > mdp.initial @ policy_gains(mdp, np.zeros_like(best))


def test_steps_to_optimal_refuses_what_it_cannot_read():
    osband = bk.examples.riverswim("osband")
    episodic = run(osband, "psrl", 40, seeds=1, seed=0, horizon=20)
    with pytest.raises(ValueError, match="reads continuing runs"):
        steps_to_optimal(episodic, osband)
    res = run(bk.examples.riverswim(), "mbie", 20, seeds=1, seed=0)
    with pytest.raises(ValueError, match="policies over 6 states; the model has 7"):
        steps_to_optimal(res, bk.examples.robot_line())
    with pytest.raises(ValueError, match="tol"):
        steps_to_optimal(res, bk.examples.riverswim(), tol=float("nan"))


def _optimistic_model(est, gamma, r_max, m, terminal):
    """R-MAX's optimistic model over S + 1 states, written from the paper: the oracle for the kernels.

    Known pairs (#(s,a) >= m) use the empirical estimate; the others jump to an extra absorbing
    state S that pays r_max for ever.
    """
    S, A = est.n_states, est.n_actions
    counts = est.counts.toarray().reshape(S, A, S).astype(np.float64)
    known = est.visits >= m
    T = np.zeros((S + 1, A, S + 1))
    T[:S, :, :S] = np.where(known[..., None], counts / np.maximum(est.visits, 1)[..., None], 0.0)
    T[:S, :, S] = ~known
    T[S, :, S] = 1.0
    R_hat = np.where(est.visits > 0, est.reward_sum / np.maximum(est.visits, 1), 0.0)
    R = np.vstack([np.where(known, R_hat, r_max), np.full((1, A), r_max)])
    return bk.FiniteMDP(T, R, gamma, terminal=np.append(np.asarray(terminal, dtype=bool), False))


def test_rmax_plan_is_value_iteration_on_its_optimistic_model():
    """The agents' one R-MAX rule (the exploration kernels) against the model it stands for."""
    rng = np.random.default_rng(0)
    mdp = bk.examples.robot_line()
    S, A = mdp.n_states, mdp.n_actions
    est = ModelEstimator(S, A)
    env = mdp.to_env(seed=1)
    s, _ = env.reset()
    for _ in range(200):
        a = int(rng.integers(2))
        s2, r, term, _, _ = env.step(a)
        est.update(int(s), a, float(r), int(s2), bool(term))
        s = s2
    N = est.visits.astype(np.float64)
    P_hat, r_hat = np.zeros((S, A, S)), np.zeros((S, A))
    k.empirical_model(N, est.counts.toarray().reshape(S, A, S), est.reward_sum, 0.0, P_hat, r_hat)
    for known in (1, 5, 40):
        pinned = np.zeros((S, A), dtype=bool)
        k.unknown_pairs(N, float(known), pinned)
        V, Q = np.zeros(S), np.zeros((S, A))
        vmax = 100.0 / (1 - 0.9)
        k.extended_value_iteration(
            P_hat, r_hat, np.zeros((S, A)), pinned, vmax, 0.9, V, Q, 1e-12 * vmax, 10**7
        )
        oracle = bk.value_iteration(_optimistic_model(est, 0.9, 100.0, known, mdp.terminal), tol=1e-10).Q[:S]
        np.testing.assert_allclose(Q, oracle, atol=1e-7)
        unknown = est.visits < known
        assert unknown.any() == (known > 1)
        assert np.all(Q[unknown] == pytest.approx(vmax))  # an unknown pair is worth r_max / (1 - gamma)
