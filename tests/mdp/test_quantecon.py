"""QuantEcon's DiscreteDP models, natively: ``FiniteMDP.from_quantecon`` and the way back.

The cases and their numbers are those of QuantEcon's own test suite
(``quantecon/markov/tests/test_ddp.py``): Puterman (2005) Section 3.1 with its analytical
solution (Example 6.2.1), beta = 0, the pair order, the inventory model of Puterman Sections 3.2
and 4.6.1 at beta = 1 by backward induction, the infeasibility errors and the equivalence of the
two forms. QuantEcon itself is not needed: ``benchmarks/interop_quantecon.py`` solves the same
models with it.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import bellkit as bk
from bellkit.mdp.registry import resolve
from bellkit.planning.policy_iteration import modified_policy_iteration

BETA = 0.95


def _puterman_3_1() -> dict[str, bk.FiniteMDP]:
    """Puterman (2005), Section 3.1: two states; action 1 of state 1 is infeasible."""
    R = [[5, 10], [-1, -np.inf]]
    Q = np.empty((2, 2, 2))
    Q[0, 0] = 0.5, 0.5
    Q[0, 1] = 0, 1
    Q[1, :] = 0, 1
    s_indices, a_indices = [0, 0, 1], [0, 1, 0]
    R_sa = [5, 10, -1]
    Q_sa = sp.lil_matrix((3, 2))
    Q_sa[0, :], Q_sa[1, :], Q_sa[2, :] = Q[0, 0], Q[0, 1], Q[1, 0]
    return {
        "product": bk.FiniteMDP.from_quantecon(R, Q, BETA),
        "pairs, sparse Q": bk.FiniteMDP.from_quantecon(R_sa, Q_sa, BETA, s_indices, a_indices),
        "pairs, dense Q": bk.FiniteMDP.from_quantecon(R_sa, Q_sa.toarray(), BETA, s_indices, a_indices),
    }


V_STAR = [(5 - 5.5 * BETA) / ((1 - 0.5 * BETA) * (1 - BETA)), -1 / (1 - BETA)]  # beta > 10/11


@pytest.mark.parametrize("form", list(_puterman_3_1()))
def test_puterman_3_1_in_every_form_solves_to_the_analytical_values(form):
    mdp = _puterman_3_1()[form]
    assert mdp.allowed is not None and mdp.allowed.tolist() == [[True, True], [True, False]]
    eps = 1e-2  # QuantEcon's epsilon: v within eps / 2 of v*
    for sol in (bk.value_iteration(mdp, tol=eps / 2), modified_policy_iteration(mdp, tol=eps / 2)):
        assert np.abs(sol.V - V_STAR).max() < eps / 2
        assert sol.policy.tolist() == [0, 0]
    exact = bk.policy_iteration(mdp)
    np.testing.assert_allclose(exact.V, V_STAR, rtol=1e-12)
    assert exact.policy.tolist() == [0, 0]
    for start in ([0, 0], [1, 0]):
        assert bk.policy_iteration(mdp, initial_policy=start).policy.tolist() == [0, 0]


def test_beta_0_is_the_best_immediate_reward_in_both_forms():
    R = np.array([[0, 1], [1, 0], [0, 1]])
    Q = np.full((3, 2, 3), 1 / 3)
    product = bk.FiniteMDP.from_quantecon(R, Q, 0)
    pairs = bk.FiniteMDP.from_quantecon(*product.to_quantecon(form="pairs"))
    for mdp in (product, pairs):
        for sol in (bk.value_iteration(mdp), bk.policy_iteration(mdp), modified_policy_iteration(mdp)):
            assert sol.policy.tolist() == [1, 0, 1]
            assert sol.V.tolist() == [1, 1, 1]


def test_pairs_in_any_order_give_the_same_model():
    s_indices, a_indices, R, Q = [0, 0, 1], [0, 1, 0], [0, 1, 2], [(1, 0), (1 / 2, 1 / 2), (0, 1)]
    shuffled = ([0, 1, 0], [0, 0, 1], [0, 2, 1], [(1, 0), (0, 1), (1 / 2, 1 / 2)])
    models = [
        bk.FiniteMDP.from_quantecon(R, Q, BETA, s_indices, a_indices),
        bk.FiniteMDP.from_quantecon(R, sp.csr_matrix(Q), BETA, s_indices, a_indices),
        bk.FiniteMDP.from_quantecon(shuffled[2], shuffled[3], BETA, shuffled[0], shuffled[1]),
        bk.FiniteMDP.from_quantecon(shuffled[2], sp.csr_matrix(shuffled[3]), BETA, *shuffled[:2]),
    ]
    first = models[0]
    assert first.allowed.tolist() == [[True, True], [True, False]]
    for mdp in models:
        np.testing.assert_array_equal(mdp.to_dense().T[first.allowed], first.to_dense().T[first.allowed])
        np.testing.assert_array_equal(mdp.R[first.allowed], [0, 1, 2])
        np.testing.assert_array_equal(mdp.allowed, first.allowed)
    assert models[1].is_sparse and not models[0].is_sparse


def test_the_inventory_model_at_beta_1_by_backward_induction():
    """Puterman (2005), Sections 3.2 and 4.6.1: single-product stochastic inventory control, T = 3."""
    s_indices = [0, 0, 0, 0, 1, 1, 1, 2, 2, 3]
    a_indices = [0, 1, 2, 3, 0, 1, 2, 0, 1, 0]
    R = [0.0, -1.0, -2.0, -5.0, 5.0, 0.0, -3.0, 6.0, -1.0, 5.0]
    # Q[i] = P(next stock | stock s, order a): demand 0, 1, 2 with probabilities 1/4, 1/2, 1/4
    Q = [
        [1, 0, 0, 0],
        [0.75, 0.25, 0, 0],
        [0.25, 0.5, 0.25, 0],
        [0, 0.25, 0.5, 0.25],
        [0.75, 0.25, 0, 0],
        [0.25, 0.5, 0.25, 0],
        [0, 0.25, 0.5, 0.25],
        [0.25, 0.5, 0.25, 0],
        [0, 0.25, 0.5, 0.25],
        [0, 0.25, 0.5, 0.25],
    ]
    mdp = bk.FiniteMDP.from_quantecon(R, Q, 1, s_indices, a_indices)
    sol = bk.backward_induction(mdp, horizon=3)
    vs_expected = [
        [67 / 16, 129 / 16, 194 / 16, 227 / 16],
        [2, 25 / 4, 10, 21 / 2],
        [0, 5, 6, 5],
        [0, 0, 0, 0],
    ]
    sigmas_expected = [[3, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 0]]
    vs = [np.max(sol.history[3 - t], axis=1) for t in range(4)]
    np.testing.assert_allclose(vs, vs_expected, rtol=1e-12, atol=1e-12)
    assert [sol.policy_at(t).tolist() for t in range(3)] == sigmas_expected


def test_a_state_with_no_feasible_action_is_refused_by_name():
    R = np.array([[0, 1], [0, -np.inf], [-np.inf, -np.inf]])
    Q = np.full((3, 2, 3), 1 / 3)
    with pytest.raises(ValueError, match=r"state 2 has no feasible action \(every R\[s, a\] is -inf\)"):
        bk.FiniteMDP.from_quantecon(R, Q, BETA)
    pairs = ([0, 0, 1, 1, 2, 2], [0, 1, 0, 1, 0, 1])
    for Q_sa in (Q.reshape(6, 3), sp.csr_matrix(Q.reshape(6, 3))):
        with pytest.raises(ValueError, match=r"R\[3\] = -inf for the pair \(s=1, a=1\)"):
            bk.FiniteMDP.from_quantecon(R.ravel(), Q_sa, BETA, *pairs)
    with pytest.raises(ValueError, match=r"state 1 has no feasible action \(no pair"):
        bk.FiniteMDP.from_quantecon([1, 0, 0, 1], [(1 / 3,) * 3] * 4, BETA, [0, 0, 2, 2], [0, 1, 0, 1])


def test_product_and_pair_forms_solve_alike_both_ways():
    R = np.array([[0, 1], [1, 0], [-np.inf, 1]])
    Q = np.full((3, 2, 3), 1 / 3)
    Q[0, 0, :2] = 0, 2 / 3
    mdp = bk.FiniteMDP.from_quantecon(R, Q, BETA)
    pairs = mdp.to_quantecon(form="pairs")
    np.testing.assert_array_equal(pairs.R, [0, 1, 1, 0, 1])
    assert pairs.s_indices.tolist() == [0, 0, 1, 1, 2] and pairs.a_indices.tolist() == [0, 1, 0, 1, 1]
    expected_Q = np.full((5, 3), 1 / 3)
    expected_Q[0, :2] = 0, 2 / 3
    np.testing.assert_allclose(pairs.Q, expected_Q, rtol=0, atol=1e-15)
    product = mdp.to_quantecon(form="product")
    np.testing.assert_array_equal(product.R, R)
    assert product.s_indices is None and product.beta == BETA
    models = [mdp, bk.FiniteMDP.from_quantecon(*pairs), bk.FiniteMDP.from_quantecon(*product)]
    models.append(bk.FiniteMDP.from_quantecon(*mdp.to_sparse().to_quantecon()))  # sparse: the pairs, CSR
    for solve in (bk.policy_iteration, bk.value_iteration, modified_policy_iteration):
        first = solve(mdp)
        for other in models[1:]:
            sol = solve(other)
            np.testing.assert_allclose(sol.V, first.V, rtol=1e-12)
            assert sol.policy.tolist() == first.policy.tolist()


@pytest.mark.parametrize(
    "name", ["robot-line", "gambler", "gridworld-4x4", "random:40x3x4", "mdptoolbox-small"]
)
@pytest.mark.parametrize("form", ["auto", "product", "pairs"])
def test_every_built_in_model_survives_the_round_trip(name, form):
    """Terminal states become absorbing with reward 0, masks become -inf or missing pairs."""
    mdp = resolve(name, seed=0).mdp
    if mdp.gamma == 1:  # an absorbing state is not a terminal one: at gamma = 1 pass terminal= back
        back = bk.FiniteMDP.from_quantecon(*mdp.to_quantecon(form=form), terminal=mdp.terminal)
        np.testing.assert_allclose(bk.value_iteration(back, tol=1e-9).V, bk.value_iteration(mdp, tol=1e-9).V)
        mdp = mdp.replace(gamma=0.95)
    back = bk.FiniteMDP.from_quantecon(*mdp.to_quantecon(form=form))
    a, b = bk.policy_iteration(mdp), bk.policy_iteration(back)
    np.testing.assert_allclose(b.V, a.V, rtol=1e-9, atol=1e-9)


def test_a_laplace_estimate_keeps_its_uniform_part_through_the_peers():
    truth = bk.examples.robot_line()
    data = bk.collect(truth, steps=300, seed=1)
    est = bk.estimate_mdp(data, truth.n_states, truth.n_actions, truth.gamma, laplace=1.0).mdp
    assert est.uniform is not None
    star = bk.policy_iteration(est).V
    for model in (est.to_quantecon(), est.to_quantecon(form="pairs")):
        np.testing.assert_allclose(
            bk.policy_iteration(bk.FiniteMDP.from_quantecon(*model)).V, star, rtol=1e-9
        )
    P, R, discount = est.to_pymdptoolbox()
    np.testing.assert_allclose(
        bk.policy_iteration(bk.FiniteMDP.from_pymdptoolbox(P, R, discount)).V, star, rtol=1e-9
    )


@pytest.mark.parametrize("name", ["robot-line", "gridworld-5x5", "random:30x2x3"])
def test_to_pymdptoolbox_gives_back_the_same_model(name):
    mdp = resolve(name, seed=0).mdp
    model = mdp.to_pymdptoolbox()
    if mdp.is_sparse:
        assert isinstance(model.P, list) and len(model.P) == mdp.n_actions and sp.issparse(model.P[0])
    else:
        assert model.P.shape == (mdp.n_actions, mdp.n_states, mdp.n_states)
    back = bk.FiniteMDP.from_pymdptoolbox(*model)
    np.testing.assert_allclose(
        bk.policy_iteration(back).V, bk.policy_iteration(mdp).V, rtol=1e-12, atol=1e-12
    )


def test_pymdptoolbox_has_no_masks_so_a_masked_model_is_refused_by_name():
    with pytest.raises(ValueError, match=r"pymdptoolbox has no action masks, and '1' \(state 1\)"):
        bk.examples.gambler().to_pymdptoolbox()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (([[0, 1]], np.full((1, 2, 1), 1.0), 0.9, [0], None), "give both s_indices and a_indices"),
        (([[0, np.nan]], np.full((1, 2, 1), 1.0), 0.9), r"R\[0, 1\] = nan; rewards are finite, or -inf"),
        (([[0, np.inf]], np.full((1, 2, 1), 1.0), 0.9), r"R\[0, 1\] = inf"),
        (([[0, 1]], np.full((1, 2, 2), 0.5), 0.9), r"Q must be \(S, A, S\) = \(1, 2, 1\)"),
        (([0, 1], [[1.0], [1.0]], 0.9, [0, 0], [1, 1]), r"the pair \(s=0, a=1\) is given more than once"),
        (
            ([0, 1], [[1.0], [1.0]], 0.9, [0, 1], [0, 0]),
            r"s_indices\[1\] = 1 is not a state of Q's 1 columns",
        ),
        (([0, 1], [[1.0], [1.0]], 0.9, [0, 0], [0, -1]), r"a_indices\[1\] = -1 is negative"),
        (
            ([0, 1], [[1.0], [1.0]], 0.9, [0.0, 0.0], [0, 1]),
            "s_indices must be a non-empty 1-D list of integers",
        ),
        (([0, 1, 2], [[1.0], [1.0]], 0.9, [0, 0], [0, 1]), r"R must be \(L,\) = \(2,\)"),
        (([0, 1], [[1.0]], 0.9, [0, 0], [0, 1]), r"Q must be \(L, S\) with L = 2"),
        (([[0, 1]], np.full((1, 2, 1), 1.0), 1.5), "gamma"),
        (([0.0], [[1.0]], 0.9, [0], [10**15]), "is 1,000,000,000,000,001 state-action pairs; at most"),
        (([0.0], [[1.0]], 0.9, [0], [2**63 - 1]), "state-action pairs; at most"),
        (([0.0], sp.csr_matrix([[1.0]]), 0.9, [0], [2**40 - 1]), "needs about .* of memory"),
        (([0.0, 0.0], [[0.5, 0.4], [0.0, 1.0]], 0.9, [0, 1], [0, 0]), "sum"),
    ],
)
def test_bad_quantecon_input_is_named(args, message):
    with pytest.raises(ValueError, match=message):
        bk.FiniteMDP.from_quantecon(*args)


def test_to_quantecon_refuses_an_unknown_form():
    with pytest.raises(ValueError, match="form must be 'auto', 'product' or 'pairs', got 'csr'"):
        bk.examples.robot_line().to_quantecon(form="csr")
