"""FinitePOMDP: validation, Bayes' rule, files."""

import numpy as np
import pytest
import scipy.sparse as sp

from bellkit import pomdp
from bellkit.mdp import FiniteMDP


def random_pomdp(seed: int, S: int = 4, A: int = 3, O: int = 3, gamma: float = 0.9) -> pomdp.FinitePOMDP:  # noqa: E741
    rng = np.random.default_rng(seed)
    T = rng.dirichlet(np.ones(S) * 0.5, size=(S, A))
    Z = rng.dirichlet(np.ones(O) * 0.5, size=(A, S))
    R = rng.normal(size=(S, A))
    return pomdp.FinitePOMDP(T, Z, R, gamma, rng.dirichlet(np.ones(S)))


def test_the_crying_babys_belief_is_pomdpmodels_jl():
    # POMDPModels.jl's test: from "surely full", ignore, then crying: P(hungry) = 0.47058823529411764
    baby = pomdp.baby()
    b = baby.belief_update([1.0, 0.0], "ignore", "crying")
    assert b[1] == pytest.approx(0.47058823529411764, abs=1e-15)
    assert baby.observation_probabilities([1.0, 0.0], "ignore") == pytest.approx([0.83, 0.17])


def test_belief_update_is_bayes_rule_on_random_models():
    for seed in range(20):
        m = random_pomdp(seed)
        rng = np.random.default_rng(seed)
        b = rng.dirichlet(np.ones(m.n_states))
        a, o = int(rng.integers(m.n_actions)), int(rng.integers(m.n_observations))
        T = np.asarray(m.T)
        joint = np.array(
            [sum(b[s] * T[s, a, t] for s in range(m.n_states)) * m.Z[a, t, o] for t in range(m.n_states)]
        )
        np.testing.assert_allclose(m.belief_update(b, a, o), joint / joint.sum(), rtol=1e-12)
        probs = m.observation_probabilities(b, a)
        assert probs.sum() == pytest.approx(1.0) and probs[o] == pytest.approx(joint.sum())


def test_a_sparse_model_tracks_the_same_beliefs():
    dense = random_pomdp(3)
    T = sp.csr_array(np.asarray(dense.T).reshape(-1, dense.n_states))
    sparse = pomdp.FinitePOMDP(T, dense.Z, dense.R, dense.gamma, dense.initial)
    assert sparse.underlying_mdp().is_sparse
    b = dense.initial
    for a, o in [(0, 1), (2, 0), (1, 2)]:
        np.testing.assert_allclose(sparse.belief_update(b, a, o), dense.belief_update(b, a, o), rtol=1e-13)
        b = dense.belief_update(b, a, o)


def test_an_impossible_observation_is_named():
    tiger = pomdp.tiger()
    certain = pomdp.FinitePOMDP(tiger.T, np.eye(2)[None].repeat(3, axis=0), tiger.R, 0.95)
    with pytest.raises(ValueError, match="observation 1 .* impossible after action 0"):
        certain.belief_update([1.0, 0.0], 0, 1)


@pytest.mark.parametrize(
    ("Z", "match"),
    [
        (np.full((3, 2, 2), 0.5)[:, :1], r"Z must have shape \(A, S, O\) = \(3, 2, O >= 1\)"),
        (np.array([[[0.6, 0.6], [0.5, 0.5]]] * 3), r"Z\[0, 0, :\] .* sums to 1.2"),
        (np.array([[[1.5, -0.5], [0.5, 0.5]]] * 3), r"Z\[0, 0, 0\] is 1.5"),
        (np.array([[[np.nan, 1.0], [0.5, 0.5]]] * 3), r"Z\[0, 0, 0\] is nan"),
    ],
)
def test_a_malformed_observation_model_names_the_entry(Z, match):
    tiger = pomdp.tiger()
    with pytest.raises(ValueError, match=match):
        pomdp.FinitePOMDP(tiger.T, Z, tiger.R, 0.95)


def test_beliefs_and_labels_are_checked():
    tiger = pomdp.tiger()
    with pytest.raises(ValueError, match="sums to 0.9"):
        tiger.belief_update([0.5, 0.4], 0, 0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        tiger.belief_update([1.0], 0, 0)
    with pytest.raises(ValueError, match="unknown action 'jump'"):
        tiger.belief_update([0.5, 0.5], "jump", 0)
    with pytest.raises(AttributeError, match="immutable"):
        tiger.gamma = 0.5  # type: ignore[misc]


def test_the_underlying_mdp_is_what_every_planner_solves():
    import bellkit as bk

    mdp = pomdp.tiger().underlying_mdp()
    assert isinstance(mdp, FiniteMDP)
    sol = bk.value_iteration(mdp)
    # seen states: listen is never worth it; open the door without the tiger, for ever
    assert sol.V[0] == pytest.approx(10 / (1 - 0.95), rel=1e-6)


def test_save_and_load_give_the_same_model(tmp_path):
    for model in (pomdp.tiger(), pomdp.baby(), random_pomdp(7)):
        path = tmp_path / "m.npz"
        model.save(path)
        back = pomdp.FinitePOMDP.load(path)
        for part in ("T", "Z", "R", "initial"):
            np.testing.assert_array_equal(np.asarray(getattr(back, part)), np.asarray(getattr(model, part)))
        assert back.gamma == model.gamma and back.observations == model.observations
    model.underlying_mdp().save(tmp_path / "mdp.npz")
    with pytest.raises(ValueError, match="not a bellkit.FinitePOMDP file"):
        pomdp.FinitePOMDP.load(tmp_path / "mdp.npz")


def test_the_notebook_view_names_the_sizes():
    html = pomdp.tiger()._repr_html_()
    assert "FinitePOMDP" in html and "observations" in html
    assert repr(pomdp.tiger()) == "FinitePOMDP(states=2, actions=3, observations=2, gamma=0.95, dense)"


def test_a_policy_shows_its_bounds_and_vectors():
    from tests.htmlcheck import parse

    policy = pomdp.incremental_pruning(pomdp.tiger(), tol=1e-9)
    page = parse(policy._repr_html_())
    text = " ".join(page.text)
    assert "AlphaVectorPolicy" in text and "incremental" in text and "19.37" in text
    assert "the vectors" in text and "script" not in page.tags  # two states: each vector shown
    big = pomdp.blind(pomdp.rock_sample("zmdp-4-4"))
    assert "the vectors" not in " ".join(parse(big._repr_html_()).text)  # 257 states: counts only
