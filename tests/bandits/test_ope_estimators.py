"""The bandit estimators of ``bk.bandits.ope``: hand-computed cases, their known properties, SLOPE."""

import numpy as np
import pytest

from bellkit import bandits as b
from bellkit.bandits import ope

# ---------------------------------------------------------------- a case computed by hand
# Four rounds, two actions. w = pi_e(a_i|x_i) / pscore_i = [0.4, 0.8, 4, 2/3].
ACTION = np.array([0, 1, 0, 1])
REWARD = np.array([1.0, 0.0, 1.0, 1.0])
PSCORE = np.array([0.5, 0.5, 0.25, 0.75])
PI = np.array([[0.2, 0.8], [0.6, 0.4], [1.0, 0.0], [0.5, 0.5]])
Q = np.array([[0.5, 0.5], [0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])
# DM terms sum_a pi q = [0.5, 0.4, 1, 0.5]; q_hat(x_i, a_i) = [0.5, 1, 1, 0.5]; r - q = [0.5, -1, 0, 0.5].
HAND = {
    "dm": (0.5 + 0.4 + 1.0 + 0.5) / 4,
    "ipw": (0.4 + 0.0 + 4.0 + 2 / 3) / 4,
    "ipw:2": (0.4 + 0.0 + 2.0 + 2 / 3) / 4,
    "snipw": (0.4 + 4.0 + 2 / 3) / (0.4 + 0.8 + 4.0 + 2 / 3),
    "dr": (0.5 + 0.4 + 1.0 + 0.5) / 4 + (0.4 * 0.5 + 0.8 * -1 + 0.0 + 2 / 3 * 0.5) / 4,
    "sndr": (0.5 + 0.4 + 1.0 + 0.5) / 4 + (0.4 * 0.5 - 0.8 + 2 / 3 * 0.5) / (0.4 + 0.8 + 4.0 + 2 / 3),
    # Switch at tau = 0.7: only w = 0.4 and 2/3 keep their correction.
    "switch-dr:0.7": 0.6 + (0.4 * 0.5 + 2 / 3 * 0.5) / 4,
    # DRos at lambda = 1: w_hat = w / (w^2 + 1).
    "dros:1": 0.6 + (0.4 / 1.16 * 0.5 - 0.8 / 1.64 + (2 / 3) / (4 / 9 + 1) * 0.5) / 4,
    # lambda-shrinkage at 0.5: w_hat = w / (0.5 + 0.5 w).
    "sg-ipw:0.5": (0.4 / 0.7 + 4 / 2.5 + (2 / 3) / (0.5 + 1 / 3)) / 4,
}


def test_every_estimator_matches_the_hand_computed_case():
    log = b.BanditLog(ACTION, REWARD, PSCORE, n_actions=2)
    out = ope.evaluate(log, PI, list(HAND), reward_model=Q)
    for spec, value in HAND.items():
        assert out[spec].value == pytest.approx(value, rel=1e-12), spec
        assert out[spec].low <= out[spec].value <= out[spec].high
    assert out["ipw:2"].parameter == 2.0 and out["dm"].parameter is None


def test_the_first_interface_is_the_same_rule():
    log = b.LoggedBandit(ACTION, REWARD, PSCORE)
    assert b.ips(log, PI).value == pytest.approx(HAND["ipw"])
    assert b.snips(log, PI).value == pytest.approx(HAND["snipw"])
    assert b.doubly_robust(log, PI, Q).value == pytest.approx(HAND["dr"])
    # OBP's dictionary of columns is read too
    feedback = {"action": ACTION, "reward": REWARD, "pscore": PSCORE, "n_actions": 2}
    assert ope.evaluate(feedback, PI, ["ipw"])["ipw"].value == pytest.approx(HAND["ipw"])


# ---------------------------------------------------------------- properties
@pytest.fixture(scope="module")
def synthetic():
    data = b.synthetic_logged_data(20_000, 10, 5, beta=-1.0, seed=3)
    pi = b.synthetic.softmax(2.0 * data.expected_reward)  # a better policy than the logger
    return data, pi, data.truth(pi)


def test_synthetic_data_is_what_it_says(synthetic):
    data, _, _ = synthetic
    n = data.n_rounds
    assert data.context.shape == (n, 5) and data.action_dist.shape == (n, 10)
    assert np.allclose(data.pscore, data.action_dist[np.arange(n), data.action])
    assert np.allclose(data.action_dist, b.synthetic.softmax(-1.0 * data.expected_reward))
    # the logger's own value is the mean reward, within sampling error
    assert data.truth(data.action_dist) == pytest.approx(data.reward.mean(), abs=4 * 0.5 / np.sqrt(n))
    again = b.synthetic_logged_data(20_000, 10, 5, beta=-1.0, seed=3)
    assert np.array_equal(again.action, data.action) and np.array_equal(again.reward, data.reward)


def test_limits_of_the_hyperparameters(synthetic):
    data, pi, _ = synthetic
    specs = ["dm", "ipw", "dr", "switch-dr:inf", "switch-dr:0", "dros:inf", "dros:0", "sg-ipw:0", "sg-dr:0"]
    out = ope.evaluate(data, pi, specs)
    assert out["switch-dr:inf"].value == pytest.approx(out["dr"].value, rel=1e-12)
    assert out["dros:inf"].value == pytest.approx(out["dr"].value, rel=1e-12)
    assert out["switch-dr:0"].value == pytest.approx(out["dm"].value, rel=1e-12)
    assert out["dros:0"].value == pytest.approx(out["dm"].value, rel=1e-12)
    assert out["sg-ipw:0"].value == pytest.approx(out["ipw"].value, rel=1e-12)
    assert out["sg-dr:0"].value == pytest.approx(out["dr"].value, rel=1e-12)


def test_dr_is_exact_when_the_model_is_exact():
    # Rewards equal to their expectation and the true q as the model: every correction is 0.
    data = b.synthetic_logged_data(500, 4, 3, beta=1.0, seed=0)
    exact = b.BanditLog(
        data.action,
        data.expected_reward[np.arange(500), data.action],
        data.pscore,
        data.context,
        4,
        expected_reward=data.expected_reward,
    )
    pi = np.full((500, 4), 0.25)
    out = ope.evaluate(exact, pi, ["dm", "dr", "sndr", "dros:5"], reward_model=data.expected_reward)
    for e in out.values():
        assert e.value == pytest.approx(exact.truth(pi), rel=1e-12)


def test_ipw_and_dr_are_unbiased_and_snipw_is_bounded():
    problem = b.SyntheticBanditProblem(5, 3, beta=1.0, seed=7)
    errors = {"ipw": [], "dr": [], "snipw": []}
    rng = np.random.default_rng(0)
    for i in range(200):
        data = problem.sample(300, seed=i)
        pi = np.full((300, 5), 0.2)
        wrong = rng.uniform(0, 1, size=(300, 5))  # a bad reward model: DR stays unbiased
        out = ope.evaluate(data, pi, list(errors), reward_model=wrong)
        truth = data.truth(pi)
        for k in errors:
            errors[k].append(out[k].value - truth)
        assert data.reward.min() <= out["snipw"].value <= data.reward.max()
    for k in ("ipw", "dr"):
        e = np.asarray(errors[k])
        assert abs(e.mean()) < 3.5 * e.std() / np.sqrt(e.size), k


def test_intervals_cover_the_truth_and_bootstrap_agrees():
    problem = b.SyntheticBanditProblem(5, 3, beta=0.5, seed=1)
    specs = ["ipw", "snipw", "dr", "sndr"]
    hits = dict.fromkeys(specs, 0)
    for i in range(60):
        data = problem.sample(1000, seed=100 + i)
        pi = b.synthetic.softmax(3 * data.expected_reward)
        out = ope.evaluate(data, pi, specs)
        for k in specs:
            hits[k] += out[k].low <= data.truth(pi) <= out[k].high
    assert all(h >= 0.85 * 60 for h in hits.values()), hits
    data = problem.sample(2000, seed=5)
    pi = b.synthetic.softmax(3 * data.expected_reward)
    clt = ope.evaluate(data, pi, specs)
    boot = ope.evaluate(data, pi, specs, interval="bootstrap", n_bootstrap=400, seed=1)
    for k in specs:
        assert boot[k].value == clt[k].value
        width_clt, width_boot = clt[k].high - clt[k].low, boot[k].high - boot[k].low
        assert 0.75 < width_boot / width_clt < 1.33, k
    assert ope.evaluate(data, pi, specs, interval="bootstrap", n_bootstrap=400, seed=1) == boot


def test_slope_keeps_the_last_consistent_candidate():
    # Widths fall 1, 0.5, 0.1. The third is 1.3 from the second, more than 0.1 + (sqrt 6 - 1) 0.5
    # = 0.82, so it is refused although it is within 0.1 + (sqrt 6 - 1) 1 = 1.55 of the first.
    assert ope.slope([0.0, 0.2, 1.5], [1.0, 0.5, 0.1]) == 1
    assert ope.slope([0.0, 0.2, 1.0], [1.0, 0.5, 0.1]) == 2  # 0.8 <= 0.82: kept
    # the order given does not matter, only the widths
    assert ope.slope([1.5, 0.0, 0.2], [0.1, 1.0, 0.5]) == 2


def test_slope_tunes_on_real_data(synthetic):
    data, pi, truth = synthetic
    out = ope.evaluate(data, pi, ["ipw:slope", "switch-dr", "dros"], seed=0)
    assert out["switch-dr"].parameter in ope._GRID and out["dros"].parameter in ope._GRID
    for e in out.values():
        assert b.relative_error(e, truth) < 0.05


def test_reward_models_cross_fitting_and_sklearn(synthetic):
    data, pi, truth = synthetic
    one = ope.evaluate(data, pi, ["dm"])["dm"].value
    three = ope.evaluate(data, pi, ["dm"], folds=3, seed=0)["dm"].value
    assert three != one and abs(three - one) < 0.01
    assert ope.evaluate(data, pi, ["dm"], folds=3, seed=0)["dm"].value == three
    sklearn = pytest.importorskip(
        "sklearn.linear_model", reason="scikit-learn (the datasets extra) is not installed"
    )
    model = sklearn.LogisticRegression(C=100, max_iter=2000)
    out = ope.evaluate(data, pi, ["dm", "dr"], reward_model=model, folds=2, seed=0)
    assert abs(out["dr"].value - truth) < abs(out["dm"].value - truth) + 0.01
    assert not hasattr(model, "coef_")  # the model given is never fitted in place


def test_balanced_ipw_needs_no_propensities():
    problem = b.SyntheticBanditProblem(4, 2, beta=1.0, seed=2)
    data = problem.sample(20_000, seed=0)
    pi = b.synthetic.softmax(-1.0 * data.expected_reward)
    est = ope.evaluate(data, pi, ["bipw"], seed=0)["bipw"]
    assert b.relative_error(est, data.truth(pi)) < 0.05
    # the same policy as the logger: the classifier cannot tell them apart, weights ~ 1
    same = ope.evaluate(data, data.action_dist, ["bipw", "ipw"], seed=0)
    assert same["bipw"].value == pytest.approx(same["ipw"].value, rel=0.02)


def test_save_load_round_trip(tmp_path, synthetic):
    data, pi, _ = synthetic
    data.save(tmp_path / "log.npz")
    back = b.BanditLog.load(tmp_path / "log.npz")
    assert np.array_equal(back.context, data.context) and back.n_actions == 10
    assert ope.evaluate(back, pi, ["dr"])["dr"] == ope.evaluate(data, pi, ["dr"])["dr"]
    with pytest.raises(ValueError, match="saved as .npz"):
        data.save(tmp_path / "log.pkl")


def test_multiclass_reduction():
    pytest.importorskip("sklearn", reason="scikit-learn (the datasets extra) is not installed")
    digits = b.digits_bandit()
    log, pi_e, truth = b.multiclass_logged_data(digits.X, digits.y, seed=0)
    assert log.n_actions == 10 and 0.5 < truth < 1
    out = ope.evaluate(log, pi_e, ["dm", "ipw", "snipw", "dr"], seed=0)
    assert b.relative_error(out["dr"], truth) < 0.1
    assert all(e.low <= e.high for e in out.values())


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda d, pi: ope.evaluate(d, pi, ["nope"]),
            r"unknown OPE estimator 'nope'; use dm, ipw:\[LAMBDA\]",
        ),
        (lambda d, pi: ope.evaluate(d, pi, ["ipw:-1"]), r"invalid OPE estimator 'ipw:-1'.*>= 0"),
        (lambda d, pi: ope.evaluate(d, pi, ["sg-ipw:2"]), r"invalid OPE estimator 'sg-ipw:2'.*<= 1"),
        (lambda d, pi: ope.evaluate(d, pi, ["ipw:x"]), r"invalid OPE estimator 'ipw:x'"),
        (lambda d, pi: ope.evaluate(d, pi, ["dm:3"]), r"unexpected argument '3'"),
        (lambda d, pi: ope.evaluate(d, pi, ["dr", "dr"]), r"'dr' is listed twice"),
        (lambda d, pi: ope.evaluate(d, pi, []), r"no estimator given"),
        (lambda d, pi: ope.evaluate(d, pi[:, :2], ["ipw"]), r"action_dist must have shape \(50, 3\)"),
        (lambda d, pi: ope.evaluate(d, pi * 2, ["ipw"]), r"action_dist row 0 is not a probability"),
        (lambda d, pi: ope.evaluate(d, pi, ["dm"], reward_model=np.zeros((2, 2))), r"finite \(50, 3\) array"),
        (lambda d, pi: ope.evaluate(d, pi, ["dm"], reward_model=object()), r"has no fit/predict"),
        (lambda d, pi: ope.evaluate(d, pi, ["dm"], folds=0), r"folds"),
        (lambda d, pi: ope.evaluate(d, pi, ["dm"], folds=51), r"folds = 51 is more than the 50"),
        (lambda d, pi: ope.evaluate(d, pi, interval="exact"), r"interval must be 'clt' or 'bootstrap'"),
        (lambda d, pi: ope.evaluate(d, pi, slope_delta=0.5), r"slope_delta must be"),
        (lambda d, pi: ope.evaluate([1, 2], pi), r"must be a BanditLog"),
        (lambda d, pi: ope.evaluate({"action": [0]}, pi), r"missing \['reward', 'pscore'\]"),
        (
            lambda d, pi: b.BanditLog([0, 5], [1.0, 1.0], [0.5, 0.5], n_actions=3),
            r"row 1: action 5 is out of range",
        ),
        (lambda d, pi: b.BanditLog([0], [1.0], [0.5], [[np.nan]]), r"context must be a finite"),
        (lambda d, pi: b.relative_error(1.0, 0.0), r"undefined"),
        (lambda d, pi: b.synthetic_logged_data(10, 1), r"n_actions"),
        (lambda d, pi: b.BanditLog([0, 1], [1.0, 0.0], [0.5, 0.5]).truth(pi), r"no expected_reward"),
    ],
)
def test_bad_input_is_named(call, message):
    data = b.synthetic_logged_data(50, 3, 2, seed=0)
    pi = np.full((50, 3), 1 / 3)
    with pytest.raises(ValueError, match=message):
        call(data, pi)


def test_an_overflowing_estimate_is_refused_naming_the_weights():
    log = b.BanditLog([0, 1], [1e300, 1.0], [1e-300, 0.5], n_actions=2)
    pi = np.array([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"estimator 'ipw' overflowed: the importance weights reach 1e\+300"):
        ope.evaluate(log, pi, ["ipw"])
    # the self-normalised one is a ratio of the same sums and overflows too; a clipped one does not
    assert np.isfinite(ope.evaluate(log, pi, ["ipw:10"])["ipw:10"].value)
