"""Interop that cannot mislead, masked envs that fit Gymnasium, diagnosed divergence, greedy values."""

import numpy as np
import pytest
import scipy.sparse as sp
from gymnasium.utils.env_checker import check_env

import bellkit as bk
from bellkit.mdp.examples import BUILTIN
from bellkit.tabular.q_learning import greedy_start_value


def forest(S=3, r1=4.0, r2=2.0, p=0.1):
    """pymdptoolbox's mdptoolbox.example.forest, written out from its documentation."""
    P = np.zeros((2, S, S))
    P[0, :, :] = (1 - p) * np.diag(np.ones(S - 1), 1)
    P[0, :, 0] = p
    P[0, S - 1, S - 1] = 1 - p
    P[1, :, :] = 0
    P[1, :, 0] = 1
    R = np.zeros((S, 2))
    R[S - 1, 0] = r1
    R[:, 1] = 1
    R[0, 1] = 0
    R[S - 1, 1] = r2
    return P, R


def test_pymdptoolbox_forest_matches_its_documented_value_iteration():
    # mdptoolbox's docs: ValueIteration(P, R, 0.96).policy == (0, 0, 0), and
    # PolicyIteration(P, R, 0.9).V == (26.244, 29.484, 33.484).
    P, R = forest()
    assert bk.value_iteration(bk.FiniteMDP.from_pymdptoolbox(P, R, 0.96)).policy.tolist() == [0, 0, 0]
    sol = bk.policy_iteration(bk.FiniteMDP.from_pymdptoolbox(P, R, 0.9))
    assert sol.policy.tolist() == [0, 0, 0]
    np.testing.assert_allclose(sol.V, [26.244, 29.484, 33.484], atol=1e-3)


def test_every_pymdptoolbox_layout_gives_the_same_model():
    rng = np.random.default_rng(0)
    A, S = 3, 4
    P = rng.random((A, S, S))
    P /= P.sum(axis=2, keepdims=True)
    Rass = rng.normal(size=(A, S, S))
    R_sa = np.einsum("ast,ast->sa", P, Rass)
    ref = bk.FiniteMDP.from_pymdptoolbox(P, R_sa, 0.9)
    np.testing.assert_allclose(ref.T, P.transpose(1, 0, 2))
    variants = [
        (list(P), Rass),
        ([sp.csr_array(x) for x in P], [sp.csr_array(x) for x in Rass]),
        (P, [x for x in Rass]),
        ([sp.csr_matrix(x) for x in P], R_sa),
    ]
    V = bk.value_iteration(ref, tol=1e-10).V
    for Pv, Rv in variants:
        m = bk.FiniteMDP.from_pymdptoolbox(Pv, Rv, 0.9)
        np.testing.assert_allclose(m.R, R_sa, atol=1e-12)
        np.testing.assert_allclose(bk.value_iteration(m, tol=1e-10).V, V, atol=1e-8)
    per_state = bk.FiniteMDP.from_pymdptoolbox(P, np.arange(S, dtype=float), 0.9)
    np.testing.assert_allclose(per_state.R, np.repeat(np.arange(S, dtype=float)[:, None], A, axis=1))


def test_square_ambiguity_and_layout_errors_are_explained():
    P, R = forest(S=3)  # A = 2 != S = 3: the wrong layout is caught
    with pytest.raises(
        ValueError, match="pymdptoolbox's P\\[a, s, s'\\] layout: use FiniteMDP.from_pymdptoolbox"
    ):
        bk.FiniteMDP(P, R, 0.9)
    with pytest.raises(ValueError, match="R must have shape"):
        bk.FiniteMDP.from_pymdptoolbox(P, np.zeros((5, 5)), 0.9)
    with pytest.raises(ValueError, match="square"):
        bk.FiniteMDP.from_pymdptoolbox([np.eye(3), np.eye(2)], np.zeros(3), 0.9)
    with pytest.raises(ValueError, match="list"):
        bk.FiniteMDP.from_pymdptoolbox(sp.csr_array(np.eye(3)), np.zeros(3), 0.9)
    assert "from_pymdptoolbox" in (bk.FiniteMDP.__doc__ or "")


@pytest.mark.parametrize("name", sorted(BUILTIN))
def test_builtin_envs_pass_gymnasiums_checker_and_expose_the_mask(name):
    mdp = BUILTIN[name]()
    for seed in range(20):
        env = mdp.to_env(seed=seed, max_steps=50)
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=seed)
        mask = info["action_mask"]
        assert mask.dtype == np.int8 and mask.shape == (mdp.n_actions,)
        expected = np.ones(mdp.n_actions) if mdp.allowed is None else mdp.allowed[int(obs)]
        assert (mask == expected).all()


def test_sb3_checker_where_installed():
    sb3 = pytest.importorskip(
        "stable_baselines3.common.env_checker", reason="stable-baselines3 is not installed (benchmarks only)"
    )
    for name in sorted(BUILTIN):
        for seed in range(20):
            sb3.check_env(BUILTIN[name]().to_env(seed=seed, max_steps=50), warn=False)


def test_disallowed_action_is_a_noop_or_an_error_when_strict():
    g = bk.examples.gambler()
    env = g.to_env(seed=0)
    s, info = env.reset(seed=0)
    bad = int(np.flatnonzero(info["action_mask"] == 0)[0])
    s2, r, term, _trunc, info2 = env.step(bad)
    assert s2 == s and r == 0.0 and not term and info2["invalid_action"] is True
    strict = g.to_env(seed=0, strict=True)
    strict.reset(seed=0)
    with pytest.raises(ValueError, match="not allowed"):
        strict.step(bad)


def test_gamma_one_positive_cycle_is_named_quickly():
    S, A = 6, 2
    T = np.zeros((S, A, S))
    R = np.zeros((S, A))
    for s in range(S - 1):
        T[s, 0, (s + 1) % (S - 1)] = 1.0  # a ring through states 0..4
        T[s, 1, S - 1] = 1.0  # or stop
    T[S - 1, :, S - 1] = 1.0
    R[2, 0] = 1.0
    m = bk.FiniteMDP(T, R, 1.0, terminal=[S - 1])
    for planner in (bk.value_iteration, bk.modified_policy_iteration, bk.gauss_seidel_value_iteration):
        with pytest.raises(ValueError, match="grow without bound.*state 2.*0.2 per step") as err:
            planner(m)
        assert "after 32 iterations" in str(err.value)
    with pytest.raises(ValueError, match="no finite V"):
        bk.linear_programming(m)
    # A negative or zero cycle is fine: values are finite and VI converges.
    ok = bk.FiniteMDP(T, -R, 1.0, terminal=[S - 1])
    assert bk.value_iteration(ok).converged


def test_greedy_value_ignores_states_the_policy_never_reaches():
    m = bk.FiniteMDP.from_gymnasium("CliffWalking-v1", gamma=1.0)
    best = bk.value_iteration(m.replace(gamma=0.999)).policy
    loop = best.copy()
    loop[0] = 0  # top-left corner, never visited by the optimal path: "up" stays there forever
    assert greedy_start_value(m, best) == -13.0
    assert greedy_start_value(m, loop) == -13.0
    stuck = best.copy()
    stuck[36] = 3  # the start state walks into the wall: never terminates
    assert np.isnan(greedy_start_value(m, stuck))


@pytest.mark.parametrize("seed", range(8))
def test_greedy_start_value_equals_full_evaluation_where_that_is_defined(seed):
    # Stochastic random models, some with terminal states: restricting the evaluation to the states
    # the policy reaches must not change the value from the start distribution.
    rng = np.random.default_rng(seed)
    m = bk.examples.random_mdp(30, 3, 4, seed=seed, gamma=0.95)
    if seed % 2:
        m = m.replace(terminal=rng.random(30) < 0.2, initial=None)
    policy = rng.integers(0, 3, size=30)
    expected = float(m.initial @ bk.evaluate_policy(m, policy))
    assert greedy_start_value(m, policy) == pytest.approx(expected, rel=1e-12, abs=1e-12)
