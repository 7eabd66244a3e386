"""The POMDP solvers against published values, against each other, and against simulation."""

import numpy as np
import pytest
from scipy.optimize import linprog

from bellkit import pomdp
from bellkit.pomdp.exact import advantage, prune

from .test_model import random_pomdp


def test_tiger_at_095_is_pomdp_solves_nine_vectors_and_value():
    # pomdp-solve on tiger.95.POMDP (incremental pruning): 9 vectors, V(b0) = 19.3714, 477 epochs
    pol = pomdp.incremental_pruning(pomdp.tiger(0.95), tol=1e-9)
    assert pol.n_vectors == 9
    assert round(pol.lower, 4) == 19.3714 and round(pol.upper, 4) == 19.3714
    assert pol.lower <= pol.upper <= pol.lower + 1e-9
    assert pol.converged and pol.iterations == 477
    assert pol.action([0.5, 0.5]) == 0  # listen while unsure
    assert pol.action([0.02, 0.98]) == 1  # open the left door when the tiger is surely right


def test_tiger_at_075_is_r_pomdps_value():
    # R's pomdp package (Hahsler and Cassandra): the Tiger problem at gamma 0.75, V(b0) = 1.933439
    pol = pomdp.incremental_pruning(pomdp.tiger(0.75), tol=1e-9)
    assert abs(pol.lower - 1.933439) < 1e-6 and abs(pol.upper - 1.933439) < 1e-6


def test_the_pruning_program_is_highs_on_random_games():
    rng = np.random.default_rng(0)
    for _ in range(200):
        S, J = int(rng.integers(2, 7)), int(rng.integers(1, 9))
        alpha, others = rng.normal(size=S) * 10, rng.normal(size=(J, S)) * 10
        gain, b = advantage(alpha, others)
        c = np.r_[np.zeros(S), -1.0]
        res = linprog(
            c, A_ub=np.hstack([others - alpha, np.ones((J, 1))]), b_ub=np.zeros(J),
            A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0], bounds=[(0, None)] * S + [(None, None)],
            method="highs",
        )  # fmt: skip
        assert gain == pytest.approx(-res.fun, abs=1e-9)
        assert b.min() >= 0 and b.sum() == pytest.approx(1.0)
        assert ((alpha - others) @ b).min() == pytest.approx(gain, abs=1e-9)


def test_prune_keeps_exactly_the_upper_surface():
    rng = np.random.default_rng(1)
    grid = np.linspace(0, 1, 20001)
    beliefs = np.stack([grid, 1 - grid], axis=1)
    for _ in range(30):
        V = rng.normal(size=(int(rng.integers(2, 30)), 2))
        V = np.vstack([V, V[:2]])  # duplicates go too
        kept = prune(V)
        np.testing.assert_allclose((beliefs @ V[kept].T).max(axis=1), (beliefs @ V.T).max(axis=1))
        # minimal: each kept vector is the best somewhere on the grid
        winners = set(np.argmax(beliefs @ V[kept].T, axis=1).tolist())
        assert winners == set(range(len(kept)))


@pytest.mark.parametrize("seed", range(6))
def test_the_bounds_are_ordered_on_random_pomdps(seed):
    m = random_pomdp(seed, S=3, A=2, O=2, gamma=0.8)
    blind, exact = pomdp.blind(m), pomdp.incremental_pruning(m, tol=1e-7)
    fib, qmdp = pomdp.fast_informed_bound(m), pomdp.qmdp(m)
    assert blind.lower <= exact.lower + 1e-9 <= exact.upper + 1e-9 <= fib.upper + 2e-9 <= qmdp.upper + 3e-9
    B = np.random.default_rng(seed).dirichlet(np.ones(3), size=200)
    assert np.all(blind.values(B) <= exact.values(B) + 1e-9)
    assert np.all(exact.values(B) + exact.bound <= fib.values(B) + 1e-7)
    assert np.all(fib.values(B) <= qmdp.values(B) + 1e-9)


def test_the_bounds_hold_what_the_policy_earns():
    for model in (pomdp.tiger(0.95), pomdp.baby()):
        pol = pomdp.incremental_pruning(model)
        sim = pomdp.simulate(model, pol, 4000, seed=0)
        # the truncated return misses at most sim.truncation
        assert sim.value.low - sim.truncation <= pol.lower <= pol.upper <= sim.value.high + sim.truncation
        again = pomdp.simulate(model, pol, 4000, seed=0)
        np.testing.assert_array_equal(sim.returns, again.returns)


def test_a_time_limit_keeps_the_last_complete_epoch():
    pol = pomdp.incremental_pruning(pomdp.tiger(0.95), tol=1e-12, time_limit=0.0)
    assert not pol.converged and pol.iterations <= 1
    assert pol.lower <= 19.3714 <= pol.upper


def test_undiscounted_models_are_refused_by_the_solvers_that_need_discounting():
    m = pomdp.tiger().replace(gamma=1.0)
    for solve in (pomdp.blind, pomdp.qmdp, pomdp.fast_informed_bound, pomdp.incremental_pruning):
        with pytest.raises(ValueError, match="needs gamma < 1"):
            solve(m)
    with pytest.raises(ValueError, match="tol"):
        pomdp.incremental_pruning(pomdp.tiger(), tol=0.0)


def test_point_based_value_iteration_proves_a_lower_bound_that_reaches_the_exact_value():
    tiger = pomdp.tiger(0.95)
    pb = pomdp.point_based(tiger, n_beliefs=200, seed=0)
    exact = pomdp.incremental_pruning(tiger, tol=1e-9)
    assert pb.lower <= exact.upper + 1e-9 and pb.lower == pytest.approx(exact.lower, abs=1e-4)
    assert pb.upper == pomdp.fast_informed_bound(tiger).upper
    again = pomdp.point_based(tiger, n_beliefs=200, seed=0)
    np.testing.assert_array_equal(again.vectors, pb.vectors)  # same seed, same beliefs, same vectors


@pytest.mark.parametrize("seed", range(4))
def test_point_based_stays_below_the_exact_value_on_random_pomdps(seed):
    m = random_pomdp(seed, S=3, A=2, O=2, gamma=0.8)
    exact = pomdp.incremental_pruning(m, tol=1e-8)
    pb = pomdp.point_based(m, n_beliefs=50, seed=seed)
    B = pomdp.reachable_beliefs(m, 100, seed=seed + 1)
    assert np.all(pb.values(B) <= exact.values(B) + exact.bound + 1e-9)
    assert pomdp.blind(m).lower <= pb.lower + 1e-12


@pytest.mark.parametrize("model", [pomdp.tiger(0.75), pomdp.baby()], ids=["tiger-0.75", "baby"])
def test_hsvi_proves_a_gap_that_holds_the_exact_value(model):
    exact = pomdp.incremental_pruning(model, tol=1e-9)
    h = pomdp.hsvi(model, gap=0.05, time_limit=60)
    assert h.converged and h.gap <= 0.05
    assert h.lower <= exact.lower + 1e-9 and exact.upper <= h.upper + 1e-9
    cut = pomdp.hsvi(model, gap=1e-6, time_limit=0.0)  # no trial: the blind and FIB bounds, still proven
    assert not cut.converged and cut.lower <= exact.lower <= exact.upper <= cut.upper


@pytest.mark.parametrize("seed", range(3))
def test_hsvi_brackets_the_exact_value_on_random_pomdps(seed):
    m = random_pomdp(seed, S=3, A=2, O=2, gamma=0.8)
    exact = pomdp.incremental_pruning(m, tol=1e-8)
    h = pomdp.hsvi(m, gap=1e-2, time_limit=30)
    assert h.lower <= exact.lower + 1e-9 and exact.lower <= h.upper + 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_point_backup_is_the_formula(seed):
    # alpha_b = max_a [R_a + gamma sum_o argmax_alpha b . (M_ao alpha)], M_ao = T_a diag(Z[a, :, o]),
    # written here with dense numpy as the papers write it; bellkit's kernel never forms M_ao.
    from bellkit.pomdp.bounds import Backups

    m = random_pomdp(seed, S=5, A=3, O=3, gamma=0.9)
    rng = np.random.default_rng(seed)
    Gamma = rng.normal(size=(7, 5))
    B = rng.dirichlet(np.ones(5) * 0.4, size=20)
    vectors, actions = Backups(m).at(B, Gamma)
    T = np.asarray(m.T)
    for b, vec, act in zip(B, vectors, actions, strict=True):
        best = None
        for a in range(3):
            alpha = m.R[:, a].copy()
            for o in range(3):
                M = T[:, a, :] * m.Z[a, :, o][None, :]
                alpha += m.gamma * M @ Gamma[np.argmax(Gamma @ (b @ M))]
            if best is None or b @ alpha > b @ best[0]:
                best = (alpha, a)
        np.testing.assert_allclose(vec, best[0], rtol=1e-12, atol=1e-12)
        assert act == best[1]
    p, nxt = Backups(m).successors(B[0], 1)
    np.testing.assert_allclose(p, m.observation_probabilities(B[0], 1), rtol=1e-12)
    np.testing.assert_allclose(nxt[2], m.belief_update(B[0], 1, 2), rtol=1e-12)


def test_point_based_names_a_belief_that_is_not_one():
    tiger = pomdp.tiger()
    for beliefs, words in [
        ([[0.5, np.nan]], r"belief\[1\] is nan"),
        ([[0.7, 0.7]], "sums to 1.4"),
        ([[1.0, 0.0, 0.0]], r"rows of 2 probabilities, got shape \(1, 3\)"),
    ]:
        with pytest.raises(ValueError, match=words):
            pomdp.point_based(tiger, beliefs=beliefs)
