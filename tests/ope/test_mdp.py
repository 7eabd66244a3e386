"""MDP off-policy evaluation (``bk.ope`` on episodes) against the exact truth."""

import itertools
import warnings

import numpy as np
import pytest

import bellkit as bk
from bellkit import ope
from bellkit.estimation import Transitions
from bellkit.mdp.model import FiniteMDP
from bellkit.mdp.registry import resolve
from bellkit.ope import action_values
from bellkit.ope import mdp as ope_mdp

# A two-step example: 2 states, 2 actions, stochastic moves and rewards that depend on both.
T = np.array(
    [
        [[0.7, 0.3], [0.2, 0.8]],
        [[0.5, 0.5], [0.9, 0.1]],
    ]
)
R = np.array([[1.0, 0.0], [2.0, -1.0]])
MU = np.array([[0.6, 0.4], [0.3, 0.7]])
PI = np.array([[0.1, 0.9], [0.8, 0.2]])
GAMMA = 0.9


def _tiny() -> FiniteMDP:
    return FiniteMDP(T, R, GAMMA, initial=[0.5, 0.5])


def _episodes_of_two_steps():
    """Every trajectory (s0, a0, s1, a1, s2) with its probability under MU, as one-episode data."""
    for s0, a0, s1, a1, s2 in itertools.product(range(2), repeat=5):
        p = 0.5 * MU[s0, a0] * T[s0, a0, s1] * MU[s1, a1] * T[s1, a1, s2]
        data = Transitions(
            [s0, s1], [a0, a1], [R[s0, a0], R[s1, a1]], [s1, s2], [False, False], [False, True], [0, 0]
        )
        yield p, data


def test_is_and_pdis_are_unbiased_on_the_two_step_example():
    mdp = _tiny()
    truth = ope.true_value(mdp, PI, horizon=2)
    by_hand = 0.5 * sum(
        PI[s, a] * (R[s, a] + GAMMA * sum(T[s, a, s1] * (PI[s1] @ R[s1]) for s1 in range(2)))
        for s in range(2)
        for a in range(2)
    )
    assert truth == pytest.approx(by_hand, rel=1e-14)
    expected = dict.fromkeys(["is", "pdis", "dr"], 0.0)
    total = 0.0
    for p, data in _episodes_of_two_steps():
        out = ope.evaluate(data, PI, MU, GAMMA, list(expected), horizon=2, model=mdp)
        for k in expected:
            expected[k] += p * out[k].value
        total += p
    assert total == pytest.approx(1.0)
    for k, v in expected.items():  # the expectation over every dataset of one episode is the truth
        assert v == pytest.approx(truth, rel=1e-12), k


def test_dr_is_exact_when_the_model_is_exact_and_the_world_deterministic():
    mdp = bk.examples.robot_line(slip=0.0)
    pi_star = bk.value_iteration(mdp).policy
    mu = np.full((7, 2), 0.5)
    data = ope.sample_episodes(mdp, mu, 50, 12, seed=0)
    truth = ope.true_value(mdp, pi_star, horizon=12)
    out = ope.evaluate(data, pi_star, mu, 0.9, ["dr", "wdr", "model-based"], horizon=12, model=mdp)
    for e in out.values():
        assert e.value == pytest.approx(truth, rel=1e-12)
    # and tabular FQE is exact once every pair is seen in a deterministic world
    many = ope.sample_episodes(mdp, mu, 400, 12, seed=1)
    fqe = ope.evaluate(many, pi_star, mu, 0.9, ["fqe"], horizon=12)["fqe"]
    assert fqe.value == pytest.approx(truth, rel=1e-10)


def test_on_policy_data_reduces_every_weight_to_one():
    mdp = bk.examples.riverswim()
    mu = np.full((6, 2), 0.5)
    data = ope.sample_episodes(mdp, mu, 200, 15, seed=2)
    out = ope.evaluate(data, mu, mu, 0.95, ["is", "wis", "pdis", "pdwis"], horizon=15)
    returns = np.bincount(
        data.episode,
        weights=data.r * 0.95 ** (np.arange(len(data)) - np.searchsorted(data.episode, data.episode)),
    )
    for e in out.values():
        assert e.value == pytest.approx(returns.mean(), rel=1e-12)


def test_weighted_estimators_stay_within_the_returns():
    mdp = bk.examples.robot_line()
    mu = np.array([[0.7, 0.3]] * 7)
    pi = bk.value_iteration(mdp).policy
    for seed in range(5):
        data = ope.sample_episodes(mdp, mu, 30, 10, seed=seed)
        ep = ope.Episodes.from_transitions(data, np.eye(2)[pi], mu, 10)
        G = (0.9 ** np.arange(10) * ep.r).sum(axis=1)
        supported = (ep.rho.prod(axis=1) > 0).any()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the unsupported seeds say so
            wis = ope.evaluate(data, pi, mu, 0.9, ["wis"], horizon=10)["wis"].value
        if supported:
            assert G.min() - 1e-9 <= wis <= G.max() + 1e-9
        else:  # no episode the target could produce: 0 / 0 is no number (it was read as 0)
            assert np.isnan(wis)


def test_estimators_converge_to_the_truth_on_frozenlake():
    mdp = resolve("FrozenLake-v1", gamma=0.95).mdp
    pi_star = bk.value_iteration(mdp).policy
    mu = 0.9 * np.eye(4)[pi_star] + 0.1 / 4
    truth = ope.true_value(mdp, pi_star, horizon=40)
    data = ope.sample_episodes(mdp, mu, 3000, 40, seed=0)
    out = ope.evaluate(data, pi_star, mu, 0.95, horizon=40)
    assert set(out) == {"is", "wis", "pdis", "pdwis", "dr", "wdr", "magic", "fqe", "model-based"}
    for k, e in out.items():  # each one's spread over seeds here is below 0.075 truth (IS: 0.075)
        assert abs(e.value - truth) < (0.3 if k in ("is", "wis") else 0.2) * truth, (k, e.value, truth)
    for k in ("pdis", "dr", "wdr"):
        assert out[k].low <= truth <= out[k].high, k


def test_sample_episodes_and_the_exact_value_agree():
    mdp = bk.examples.robot_line()
    pi = np.full((7, 2), 0.5)
    data = ope.sample_episodes(mdp, pi, 4000, 20, seed=3)
    assert data.propensity is not None and np.all(data.propensity == 0.5)
    assert np.array_equal(np.unique(data.episode), np.arange(4000))
    est = ope.evaluate(data, pi, None, 0.9, ["is"], horizon=20)["is"]  # propensities from the data
    assert est.low <= ope.true_value(mdp, pi, horizon=20) <= est.high
    again = ope.sample_episodes(mdp, pi, 4000, 20, seed=3)
    assert np.array_equal(again.s, data.s) and np.array_equal(again.r, data.r)


def test_terminal_states_end_episodes_and_infinite_horizon():
    mdp = bk.examples.gridworld_4x4(gamma=1.0)
    pi = np.full((mdp.n_states, mdp.n_actions), 0.25)
    data = ope.sample_episodes(mdp, pi, 500, 10_000, seed=0)
    assert data.terminated.sum() == 500 and not data.truncated.any()
    truth = ope.true_value(mdp, pi)
    out = ope.evaluate(data, pi, pi, 1.0, ["is", "model-based", "fqe"])
    for e in out.values():
        assert abs(e.value - truth) < 0.1 * abs(truth), (e, truth)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"estimators": ["nope"]}, r"unknown MDP OPE estimator 'nope'; use is, wis"),
        ({"estimators": ["is", "is"]}, r"'is' is listed twice"),
        ({"policy": np.zeros((2, 3))}, r"policy row 0 is not a probability distribution"),
        ({"policy": np.array([0, 5])}, r"policy\[1\] = 5 is not an action in 0..1"),
        ({"behavior": np.array([[1.0, 0.0], [1.0, 0.0]])}, r"takes a = 1 in s = 0 with probability 0"),
        ({"gamma": 1.5}, r"gamma"),
        ({"horizon": 0}, r"horizon"),
    ],
)
def test_bad_input_is_named(kwargs, message):
    data = Transitions([0, 1], [1, 0], [1.0, 0.0], [1, 0], [False, False], [False, True], [0, 0])
    args = {"policy": PI, "behavior": MU, "gamma": 0.9, **kwargs}
    with pytest.raises(ValueError, match=message):
        ope.evaluate(data, args.pop("policy"), args.pop("behavior"), args.pop("gamma"), **args)


def test_data_without_episodes_or_propensities_is_refused():
    data = Transitions([0], [1], [1.0], [1], [False], [True])
    with pytest.raises(ValueError, match="needs episode ids"):
        ope.evaluate(data, PI, MU)
    data = Transitions([0], [1], [1.0], [1], [False], [True], [0])
    with pytest.raises(ValueError, match="propensity column"):
        ope.evaluate(data, PI)
    with pytest.raises(ValueError, match=r"row 0: propensity = 1.5 is outside \(0, 1\]"):
        Transitions([0], [1], [1.0], [1], [False], [True], [0], [1.5])


def test_collect_records_the_behaviour_probabilities():
    mdp = bk.examples.robot_line()
    Q = np.array([[1.0, 0.0]] * 7)
    Q[3] = [1.0, 1.0]  # a tie: the greedy share is split
    policy = bk.estimation.EpsilonGreedyPolicy(Q, 0.2)
    data = bk.collect(mdp, policy, 500, seed=0)
    probs = policy.probabilities()
    assert np.allclose(probs[0], [0.9, 0.1]) and np.allclose(probs[3], [0.5, 0.5])
    assert np.array_equal(data.propensity, probs[data.s, data.a])
    assert bk.collect(mdp, lambda s, rng: 0, 10, seed=0).propensity is None
    assert np.all(bk.collect(mdp, "random", 10, seed=0).propensity == 0.5)


def test_fqe_is_the_plain_model_when_every_pair_is_seen():
    # Two ways to the same fixed point: FQE's linear solve on the counts, and estimate_mdp(laplace=0)
    # evaluated by the planner; they agree once no pair is unvisited.
    mdp = bk.examples.riverswim()
    mu = np.full((6, 2), 0.5)
    data = ope.sample_episodes(mdp, mu, 300, 30, seed=4)
    assert np.all(np.bincount(data.s * 2 + data.a, minlength=12) > 0)
    pi = bk.value_iteration(mdp).policy
    for horizon in (None, 30):
        out = ope.evaluate(data, pi, mu, 0.95, ["fqe", "model-based:0", "dr", "dr:fqe"], horizon=horizon)
        assert out["fqe"].value == pytest.approx(out["model-based:0"].value, rel=1e-9)
        assert out["dr"].value == out["dr:fqe"].value


def test_model_estimators_get_a_bootstrap_interval_over_episodes():
    mdp = resolve("FrozenLake-v1", gamma=0.95).mdp
    pi_star = bk.value_iteration(mdp).policy
    mu = 0.7 * np.eye(4)[pi_star] + 0.3 / 4
    truth = ope.true_value(mdp, pi_star, horizon=40)
    widths = []
    for n in (200, 2000):
        data = ope.sample_episodes(mdp, mu, n, 40, seed=n)
        out = ope.evaluate(data, pi_star, mu, 0.95, ["fqe", "model-based:0", "pdis"], horizon=40, seed=0)
        fqe = out["fqe"]
        assert fqe.low <= fqe.value <= fqe.high and fqe.low <= truth <= fqe.high
        widths.append(fqe.high - fqe.low)
        again = ope.evaluate(data, pi_star, mu, 0.95, ["fqe", "model-based:0", "pdis"], horizon=40, seed=0)
        assert again == out
        boot = ope.evaluate(data, pi_star, mu, 0.95, ["pdis"], horizon=40, seed=0, interval="bootstrap")
        assert boot["pdis"].value == out["pdis"].value
        assert 0.6 < (boot["pdis"].high - boot["pdis"].low) / (out["pdis"].high - out["pdis"].low) < 1.6
    assert widths[1] < 0.6 * widths[0]  # about sqrt(10) narrower
    points = ope.evaluate(data, pi_star, mu, 0.95, ["fqe"], horizon=40, n_bootstrap=0)["fqe"]
    assert points.value == fqe.value and np.isnan(points.low)


def test_sizes_that_cannot_fit_are_refused_before_allocating():
    mdp = bk.examples.robot_line()
    with pytest.raises(
        ValueError, match="sampling 1000000000 episodes of up to 1000000000 steps needs about"
    ):
        ope.sample_episodes(mdp, np.full((7, 2), 0.5), 10**9, 10**9)
    # a horizon far past every episode pads only to the longest one
    data = ope.sample_episodes(mdp, np.full((7, 2), 0.5), 5, 10, seed=0)
    out = ope.evaluate(data, np.full((7, 2), 0.5), None, 0.9, ["pdis", "fqe"], horizon=10**5, n_bootstrap=0)
    assert np.isfinite(out["pdis"].value) and np.isfinite(out["fqe"].value)


def test_every_estimator_on_two_episodes_computed_by_hand():
    # gamma = 1/2, pi(0) = 0, pi(1) = 1, mu uniform: rho = 2 where pi agrees, 0 where not.
    # Episode 0: (0, 0, r=1) -> (1, 1, r=2): w = [2, 4], G = 1 + 2/2 = 2.
    # Episode 1: (0, 1, r=0) -> (0, 0, r=4): w = [0, 0], G = 0 + 4/2 = 2.
    data = Transitions(
        [0, 1, 0, 0],
        [0, 1, 1, 0],
        [1.0, 2.0, 0.0, 4.0],
        [1, 0, 0, 1],
        [0, 0, 0, 0],
        [0, 1, 0, 1],
        [0, 0, 1, 1],
    )
    pi, mu = np.array([0, 1]), np.full((2, 2), 0.5)
    # A model paying 1 everywhere: Q_0 = 1 + 1/2 (two steps to go), Q_1 = 1, and V the same.
    ones = FiniteMDP(np.tile(np.eye(2)[:, None, :], (1, 2, 1)), np.ones((2, 2)), 0.5)
    out = ope.evaluate(data, pi, mu, 0.5, horizon=2, model=ones, n_bootstrap=0)
    hand = {
        "is": (4 * 2 + 0 * 2) / 2,
        "wis": (4 * 2) / 4,
        "pdis": ((2 * 1 + 0.5 * 4 * 2) + 0) / 2,
        "pdwis": 1 * 1 + 0.5 * (1 * 2),
        # per episode: sum_t gamma^t (w_t (r_t - Q_t) + w_{t-1} V_t)
        "dr": ((2 * (1 - 1.5) + 1.5 + 0.5 * (4 * (2 - 1) + 2 * 1)) + (0 + 1.5 + 0.5 * (0 + 0))) / 2,
        # step 0: weights [1, 0], previous [1/2, 1/2]; step 1: [1, 0] and [1, 0]
        "wdr": (1 * (1 - 1.5) + (0.5 * 1.5 + 0.5 * 1.5)) + 0.5 * (1 * (2 - 1) + 1 * 1),
        "fqe": 1.5,
        "model-based": 1.5,
    }
    for k, v in hand.items():
        assert out[k].value == pytest.approx(v, rel=1e-14), k
    # a model worth 0 everywhere turns DR into PDIS and WDR into PDWIS
    zeros = ones.replace(R=np.zeros((2, 2)))
    out0 = ope.evaluate(data, pi, mu, 0.5, ["dr", "wdr", "pdis", "pdwis"], horizon=2, model=zeros)
    assert out0["dr"].value == pytest.approx(out0["pdis"].value)
    assert out0["wdr"].value == pytest.approx(out0["pdwis"].value)


def test_magic_blends_the_model_and_wdr():
    mdp = resolve("FrozenLake-v1", gamma=0.95).mdp
    pi_star = bk.value_iteration(mdp).policy
    mu = 0.7 * np.eye(4)[pi_star] + 0.3 / 4
    data = ope.sample_episodes(mdp, mu, 300, 40, seed=1)
    out = ope.evaluate(data, pi_star, mu, 0.95, ["magic", "wdr", "fqe"], horizon=40, seed=0)
    # the j-step returns: j = -1 is the model's estimate, the last WDR
    pim = np.eye(4)[pi_star]
    ep = ope.Episodes.from_transitions(data, pim, mu, 40)
    Q = action_values.fqe_q(data, pim, 16, 4, 0.95, 40, ep.horizon)
    q_sa = np.where(ep.mask, action_values.at_steps(Q, ep.s, ep.a, pim), 0.0)
    v_s = np.where(ep.mask, action_values.at_steps(Q, ep.s, None, pim), 0.0)
    w = np.cumprod(ep.rho, axis=1)
    w_prev = np.hstack([np.ones((w.shape[0], 1)), w[:, :-1]])
    disc = 0.95 ** np.arange(ep.horizon)
    with np.errstate(divide="ignore"):
        W, W_prev = ope_mdp._normalise(np.log(w)), ope_mdp._normalise(np.log(w_prev))
    G = ope_mdp.partial_returns(disc, W, W_prev, np.where(ep.mask, ep.r, 0.0), q_sa, v_s).sum(axis=0)
    assert G[0] == pytest.approx(out["fqe"].value, rel=1e-12)
    assert G[-1] == pytest.approx(out["wdr"].value, rel=1e-12)
    assert G.min() - 1e-12 <= out["magic"].value <= G.max() + 1e-12  # a convex blend
    assert out["magic"].low <= out["magic"].value <= out["magic"].high
    # exact in a deterministic world with the true model: every j-step return is the truth
    line = bk.examples.robot_line(slip=0.0)
    pi = bk.value_iteration(line).policy
    few = ope.sample_episodes(line, np.full((7, 2), 0.5), 30, 12, seed=0)
    exact = ope.evaluate(few, pi, np.full((7, 2), 0.5), 0.9, ["magic"], horizon=12, model=line)["magic"]
    assert exact.value == pytest.approx(ope.true_value(line, pi, horizon=12), rel=1e-10)


def test_weights_past_the_largest_float_normalise_and_the_rest_is_refused():
    # mu takes pi's action with probability 0.01 for 200 steps: w_{0:199} = 100^200 = 1e400
    mdp = bk.examples.robot_line()
    mu = np.array([[0.01, 0.99]] * 7)
    pi = np.zeros(7, dtype=int)
    data = Transitions(
        np.zeros(400, dtype=int), np.zeros(400, dtype=int), np.ones(400), np.zeros(400, dtype=int),
        np.zeros(400, dtype=bool), np.r_[np.zeros(199), 1, np.zeros(199), 1].astype(bool),
        np.repeat([0, 1], 200),
    )  # fmt: skip
    out = ope.evaluate(data, pi, mu, 0.9, ["wis", "pdwis", "wdr", "magic", "fqe"], horizon=200, model=mdp)
    G = (0.9 ** np.arange(200)).sum()
    assert out["wis"].value == pytest.approx(G) and out["pdwis"].value == pytest.approx(G)
    for k in ("wdr", "magic"):
        assert np.isfinite(out[k].value), k
    for k in ("is", "pdis", "dr"):
        with pytest.raises(
            ValueError, match=rf"estimator '{k}' overflowed: the importance weights reach about 1e400"
        ):
            ope.evaluate(data, pi, mu, 0.9, [k], horizon=200, model=mdp)


def test_fqe_at_gamma_one_needs_episodes_that_end():
    river = bk.examples.riverswim()
    data = ope.sample_episodes(river, np.full((6, 2), 0.5), 20, 30, seed=0)
    with pytest.raises(ValueError, match=r"at gamma = 1 the data's chain from state \d never ends"):
        ope.evaluate(data, np.full((6, 2), 0.5), None, 1.0, ["fqe"])
    # with a horizon the same data are fine; so are episodes that terminate (the 4x4 gridworld)
    assert np.isfinite(ope.evaluate(data, np.full((6, 2), 0.5), None, 1.0, ["fqe"], horizon=30)["fqe"].value)


def test_no_support_is_nan_with_a_warning_never_a_certain_zero():
    """Issue 41: 200 uniform episodes, a deterministic target none of them follows to the end."""
    mdp = resolve("FrozenLake-v1", gamma=0.99).mdp
    pi = bk.value_iteration(mdp).policy
    data = ope.sample_episodes(mdp, np.full((16, 4), 0.25), 200, 100, seed=0)
    with pytest.warns(RuntimeWarning, match=r"0 of 200 logged episodes could come from the target policy"):
        out = ope.evaluate(
            data, pi, np.full((16, 4), 0.25), 0.99, ["is", "wis", "pdis", "pdwis"], horizon=100
        )
    for k, e in out.items():
        assert np.isnan(e.value) and np.isnan(e.low) and np.isnan(e.high), (k, e)


def test_a_supported_estimate_keeps_its_interval():
    mdp = bk.examples.robot_line()
    pi = np.full((7, 2), 0.5)
    data = ope.sample_episodes(mdp, pi, 500, 10, seed=1)
    out = ope.evaluate(data, pi, None, 0.9, ["is", "wis"], horizon=10)
    for e in out.values():
        assert np.isfinite(e.value) and e.low < e.value < e.high


def test_the_model_estimators_interval_counts_the_models_own_error():
    """Issue 41: with no episode the target could produce, DR is the model's value, and its CLT
    interval over per-episode terms (the model held fixed) was 0.05 wide around 0.72 against the
    true 0.52. Refit in each resample, every model estimator's interval covers the truth."""
    mdp = resolve("FrozenLake-v1", gamma=0.99).mdp
    pi = bk.value_iteration(mdp).policy
    mu = np.full((16, 4), 0.25)
    truth = ope.true_value(mdp, pi, horizon=100)
    names = ["dr", "wdr", "magic", "fqe"]
    for seed in (0, 2):
        data = ope.sample_episodes(mdp, mu, 200, 100, seed=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out = ope.evaluate(data, pi, mu, 0.99, names, horizon=100, seed=0)
            # "bootstrap" for every estimator: resamples without support are left out, not an error
            every = ope.evaluate(
                data, pi, mu, 0.99, ["is", *names], horizon=100, seed=0, interval="bootstrap"
            )
        for k in names:
            assert out[k].low <= truth <= out[k].high, (seed, k, out[k], truth)
            assert every[k] == out[k]
        assert np.isnan(every["is"].value)
    # Given the true model, the per-episode terms are the whole story: the CLT interval, narrow
    given = ope.evaluate(data, pi, mu, 0.99, ["dr"], horizon=100, model=mdp)["dr"]
    assert given.low <= truth <= given.high and given.high - given.low < 0.1


def test_a_bootstrap_that_never_varies_gives_no_interval():
    """Issue 41: in these episodes no step the target's chain can reach earns a reward, so every
    refit values the target at 0; a [0, 0] interval would claim a certainty 200 episodes cannot
    give."""
    mdp = resolve("FrozenLake-v1", gamma=0.99).mdp
    pi = bk.value_iteration(mdp).policy
    mu = np.full((16, 4), 0.25)
    data = ope.sample_episodes(mdp, mu, 200, 100, seed=1)
    with pytest.warns(RuntimeWarning, match="resamples gave 0; the data show no variation"):
        out = ope.evaluate(data, pi, mu, 0.99, ["dr", "fqe", "model-based"], horizon=100, seed=0)
    for k, e in out.items():
        assert e.value == 0.0 and np.isnan(e.low) and np.isnan(e.high), (k, e)
