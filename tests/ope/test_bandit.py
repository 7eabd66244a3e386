"""The bandit estimators of ``bk.ope``: hand-computed cases, their known properties, SLOPE."""

import warnings

import numpy as np
import pytest

from bellkit import bandits as b
from bellkit import ope
from bellkit.ope import bandit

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
    log = ope.BanditLog(ACTION, REWARD, PSCORE, n_actions=2)
    out = ope.evaluate(log, PI, list(HAND), reward_model=Q)
    for spec, value in HAND.items():
        assert out[spec].value == pytest.approx(value, rel=1e-12), spec
        assert out[spec].low <= out[spec].value <= out[spec].high
    assert out["ipw:2"].parameter == 2.0 and out["dm"].parameter is None


def test_obps_dictionary_of_columns_is_read_too():
    feedback = {"action": ACTION, "reward": REWARD, "pscore": PSCORE, "n_actions": 2}
    assert ope.evaluate(feedback, PI, ["ipw"])["ipw"].value == pytest.approx(HAND["ipw"])


def test_the_old_paths_forward_for_one_release_and_the_retired_names_say_what_replaces_them():
    with pytest.warns(
        DeprecationWarning, match=r"bellkit.bandits.ope.evaluate has moved to bellkit.ope.bandit"
    ):
        old = b.ope.evaluate
    assert old is bandit.evaluate
    with pytest.warns(
        DeprecationWarning, match=r"bellkit.bandits.BanditLog has moved to bellkit.ope.BanditLog"
    ):
        assert b.BanditLog is ope.BanditLog
    import bellkit as bk

    with pytest.warns(DeprecationWarning, match=r"bellkit.estimation.ope.sample_episodes has moved"):
        assert bk.estimation.ope.sample_episodes is ope.sample_episodes
    with pytest.warns(DeprecationWarning, match=r"MDPEstimate has moved to bellkit.ope.Estimate"):
        assert bk.estimation.ope.MDPEstimate is ope.Estimate
    for name in ("LoggedBandit", "ips", "snips", "doubly_robust"):
        with pytest.raises(
            AttributeError, match=rf"bellkit.bandits.ope.{name} was retired in bellkit 0.2.0: use"
        ):
            getattr(b.ope, name)
        with pytest.raises(AttributeError, match=rf"bellkit.bandits.{name} was retired"):
            getattr(b, name)
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        _ = b.ope.nope
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert "evaluate" in dir(ope) and ope.bandit.DEFAULT_ESTIMATORS  # the new home never warns


def test_a_log_with_no_action_the_policy_takes_is_refused_by_the_ratio_estimators():
    log = ope.BanditLog(ACTION, REWARD, PSCORE, n_actions=2)
    never = np.eye(2)[1 - ACTION]  # puts all its mass on the action not logged
    assert ope.evaluate(log, never, ["ipw"])["ipw"].value == 0.0
    with pytest.raises(
        ValueError, match=r"'snipw': the evaluation policy gives every logged action probability 0"
    ):
        ope.evaluate(log, never, ["snipw"])


def test_bandit_log_validation_names_the_column_and_row():
    with pytest.raises(ValueError, match=r"row 1: propensity 0.0 is outside \(0, 1\]"):
        ope.BanditLog([0, 1], [1.0, 0.0], [0.5, 0.0])
    with pytest.raises(ValueError, match=r"row 0: propensity 1.5 is outside"):
        ope.BanditLog([0], [1.0], [1.5])
    with pytest.raises(ValueError, match="missing the column 'pscore'"):
        ope.BanditLog([0], [1.0], None)
    with pytest.raises(ValueError, match="column 'reward' has shape"):
        ope.BanditLog([0, 1], [1.0], [0.5, 0.5])
    with pytest.raises(ValueError, match="context has 1 rows, action 2"):
        ope.BanditLog([0, 1], [1.0, 0.0], [0.5, 0.5], [[1.0]])
    assert ope.BanditLog([0, 1], [1.0, 0.0], [0.5, 0.5], [1.0, 2.0]).context.shape == (2, 1)


def _synthetic_log(n, rng):
    k = 3
    x = rng.random(n)
    true_mean = np.stack([x, 1 - x, np.full(n, 0.4)], axis=1)
    logging = np.full((n, k), 1 / k)
    a = rng.integers(0, k, n)
    r = (rng.random(n) < true_mean[np.arange(n), a]).astype(float)
    target = np.zeros((n, k))
    target[np.arange(n), np.argmax(true_mean, axis=1)] = 1.0  # the greedy policy on the true means
    value = float(true_mean.max(axis=1).mean())
    return ope.BanditLog(a, r, logging[np.arange(n), a], n_actions=k), target, true_mean, value


def test_ope_estimators_cover_the_truth():
    rng = np.random.default_rng(0)
    covered = {"ipw": 0, "snipw": 0, "dr": 0}
    errors = {k: [] for k in covered}
    trials = 60
    for _ in range(trials):
        log, target, true_mean, value = _synthetic_log(2000, rng)
        model = true_mean + rng.normal(0, 0.1, true_mean.shape)  # an imperfect reward model
        out = ope.evaluate(log, target, ["ipw", "snipw", "dr"], reward_model=model)
        for est in out.values():
            covered[est.method] += est.low <= value <= est.high
            errors[est.method].append(est.value - value)
    for name, hits in covered.items():
        assert hits >= 0.85 * trials, (name, hits)  # nominal 95%
        bias = np.mean(errors[name])
        assert abs(bias) < 3 * np.std(errors[name]) / np.sqrt(trials), (name, bias)
    assert np.std(errors["dr"]) < np.std(errors["ipw"])  # the model helps


# ---------------------------------------------------------------- properties
@pytest.fixture(scope="module")
def synthetic():
    data = ope.synthetic_logged_data(20_000, 10, 5, beta=-1.0, seed=3)
    pi = ope.synthetic.softmax(2.0 * data.expected_reward)  # a better policy than the logger
    return data, pi, data.truth(pi)


def test_synthetic_data_is_what_it_says(synthetic):
    data, _, _ = synthetic
    n = data.n_rounds
    assert data.context.shape == (n, 5) and data.action_dist.shape == (n, 10)
    assert np.allclose(data.pscore, data.action_dist[np.arange(n), data.action])
    assert np.allclose(data.action_dist, ope.synthetic.softmax(-1.0 * data.expected_reward))
    # the logger's own value is the mean reward, within sampling error
    assert data.truth(data.action_dist) == pytest.approx(data.reward.mean(), abs=4 * 0.5 / np.sqrt(n))
    again = ope.synthetic_logged_data(20_000, 10, 5, beta=-1.0, seed=3)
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
    data = ope.synthetic_logged_data(500, 4, 3, beta=1.0, seed=0)
    exact = ope.BanditLog(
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
    problem = ope.SyntheticBanditProblem(5, 3, beta=1.0, seed=7)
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
    problem = ope.SyntheticBanditProblem(5, 3, beta=0.5, seed=1)
    specs = ["ipw", "snipw", "dr", "sndr"]
    hits = dict.fromkeys(specs, 0)
    for i in range(60):
        data = problem.sample(1000, seed=100 + i)
        pi = ope.synthetic.softmax(3 * data.expected_reward)
        out = ope.evaluate(data, pi, specs)
        for k in specs:
            hits[k] += out[k].low <= data.truth(pi) <= out[k].high
    assert all(h >= 0.85 * 60 for h in hits.values()), hits
    data = problem.sample(2000, seed=5)
    pi = ope.synthetic.softmax(3 * data.expected_reward)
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
    assert out["switch-dr"].parameter in bandit._GRID and out["dros"].parameter in bandit._GRID
    for e in out.values():
        assert ope.relative_error(e, truth) < 0.05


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
    problem = ope.SyntheticBanditProblem(4, 2, beta=1.0, seed=2)
    data = problem.sample(20_000, seed=0)
    pi = ope.synthetic.softmax(-1.0 * data.expected_reward)
    est = ope.evaluate(data, pi, ["bipw"], seed=0)["bipw"]
    assert ope.relative_error(est, data.truth(pi)) < 0.05
    # the same policy as the logger: the classifier cannot tell them apart, weights ~ 1
    same = ope.evaluate(data, data.action_dist, ["bipw", "ipw"], seed=0)
    assert same["bipw"].value == pytest.approx(same["ipw"].value, rel=0.02)


def test_save_load_round_trip(tmp_path, synthetic):
    data, pi, _ = synthetic
    data.save(tmp_path / "log.npz")
    back = ope.BanditLog.load(tmp_path / "log.npz")
    assert np.array_equal(back.context, data.context) and back.n_actions == 10
    assert ope.evaluate(back, pi, ["dr"])["dr"] == ope.evaluate(data, pi, ["dr"])["dr"]
    with pytest.raises(ValueError, match="saved as .npz"):
        data.save(tmp_path / "log.pkl")


def test_multiclass_reduction():
    pytest.importorskip("sklearn", reason="scikit-learn (the datasets extra) is not installed")
    digits = b.digits_bandit()
    log, pi_e, truth = ope.multiclass_logged_data(digits.X, digits.y, seed=0)
    assert log.n_actions == 10 and 0.5 < truth < 1
    out = ope.evaluate(log, pi_e, ["dm", "ipw", "snipw", "dr"], seed=0)
    assert ope.relative_error(out["dr"], truth) < 0.1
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
            lambda d, pi: ope.BanditLog([0, 5], [1.0, 1.0], [0.5, 0.5], n_actions=3),
            r"row 1: action 5 is out of range",
        ),
        (lambda d, pi: ope.BanditLog([0], [1.0], [0.5], [[np.nan]]), r"context must be a finite"),
        (lambda d, pi: ope.relative_error(1.0, 0.0), r"undefined"),
        (lambda d, pi: ope.synthetic_logged_data(10, 1), r"n_actions"),
        (lambda d, pi: ope.BanditLog([0, 1], [1.0, 0.0], [0.5, 0.5]).truth(pi), r"no expected_reward"),
    ],
)
def test_bad_input_is_named(call, message):
    data = ope.synthetic_logged_data(50, 3, 2, seed=0)
    pi = np.full((50, 3), 1 / 3)
    with pytest.raises(ValueError, match=message):
        call(data, pi)


def test_an_overflowing_estimate_is_refused_naming_the_weights():
    log = ope.BanditLog([0, 1], [1e300, 1.0], [1e-300, 0.5], n_actions=2)
    pi = np.array([[1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match=r"estimator 'ipw' overflowed: the importance weights reach 1e\+300"):
        ope.evaluate(log, pi, ["ipw"])
    # the self-normalised one is a ratio of the same sums and overflows too; a clipped one does not
    assert np.isfinite(ope.evaluate(log, pi, ["ipw:10"])["ipw:10"].value)
