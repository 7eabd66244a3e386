import numpy as np
import pytest
from scipy.stats import norm, trim_mean

from bellkit.experiments import aggregate, iqm, performance_profile, probability_of_improvement


def test_iqm_is_the_25_percent_trimmed_mean():
    x = np.random.default_rng(0).standard_exponential((40, 5))
    assert iqm(x) == pytest.approx(trim_mean(x.ravel(), 0.25))
    assert iqm(np.arange(8)) == pytest.approx(np.mean([2, 3, 4, 5]))


@pytest.mark.parametrize("metric", ["mean", "iqm", "median"])
def test_bootstrap_intervals_cover_the_true_value(metric):
    # Normal scores: mean, IQM and median all estimate mu. Nominal 95%: expect about 95 of 100.
    rng = np.random.default_rng(1)
    hits = 0
    for i in range(100):
        scores = rng.normal(3.0, 1.0, (30, 2))
        est = aggregate(scores, metric, reps=400, seed=i)
        hits += est.low <= 3.0 <= est.high
        assert est.low <= est.value <= est.high
    assert 85 <= hits <= 100, hits


def test_probability_of_improvement_matches_the_normal_formula():
    rng = np.random.default_rng(2)
    x, y = rng.normal(1.0, 1.0, (400, 2)), rng.normal(0.0, 1.0, (400, 2))
    est = probability_of_improvement(x, y, reps=200)
    truth = norm.cdf(1.0 / np.sqrt(2.0))
    assert abs(est.value - truth) < 0.03 and est.low <= truth <= est.high
    same = probability_of_improvement(np.ones((5, 1)), np.ones((5, 1)), reps=50)
    assert same.value == 0.5  # ties count half


def test_performance_profile_is_the_survival_function():
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 1.0, (2000, 2))
    taus = np.array([-1.0, 0.0, 1.0])
    frac, low, high = performance_profile(x, taus, reps=200)
    np.testing.assert_allclose(frac, norm.sf(taus), atol=0.03)
    assert (low <= frac).all() and (frac <= high).all()


def test_bad_scores():
    with pytest.raises(ValueError, match="at least 2 runs"):
        aggregate(np.ones((1, 3)))
    with pytest.raises(ValueError, match="run 1, task 0 is nan"):
        aggregate(np.array([[1.0], [np.nan]]))
    with pytest.raises(ValueError, match="metric must be one of"):
        aggregate(np.ones((3, 1)), "mode")
    with pytest.raises(ValueError, match="x has 2 tasks and y 3"):
        probability_of_improvement(np.ones((3, 2)), np.ones((3, 3)))


def test_mean_bounds_cut_to_the_support_and_keep_the_coverage():
    """Issue 41: two seeds of a success probability gave [-0.94, 2.21]. Cut to [0, 1], the interval
    holds every probability the uncut one held, so its coverage is the same."""
    from bellkit.stats import mean_bounds, mean_interval

    rng = np.random.default_rng(0)
    for _ in range(200):
        x = rng.uniform(0, 1, (int(rng.integers(2, 6)), 3))
        mean, half = mean_interval(x)
        m, low, high = mean_bounds(x, support=(0.0, 1.0))
        assert np.array_equal(m, mean)
        assert np.all((low >= 0) & (low <= m) & (m <= high) & (high <= 1))
        assert np.allclose(low, np.maximum(mean - half, 0)) and np.allclose(high, np.minimum(mean + half, 1))
        for p in rng.uniform(0, 1, 5):  # a true mean is covered by the one exactly when by the other
            assert np.array_equal((mean - half <= p) & (p <= mean + half), (low <= p) & (p <= high))
    _, low, high = mean_bounds([0.5], support=(0.0, 1.0))  # one value: no interval at all
    assert np.isnan(low) and np.isnan(high)
    with pytest.raises(ValueError, match=r"support must be \(low, high\)"):
        mean_bounds([0.1, 0.2], support=(1.0, 0.0))
