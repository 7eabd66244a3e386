"""The column-wise row max / first-true helpers give numpy's numbers; improvement keeps tied actions."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bellkit.planning.bellman import first_true, greedy, improve, row_max

values = st.floats(allow_nan=False, allow_infinity=False, width=64) | st.sampled_from([-np.inf, 0.0, 1.0])


@given(arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 20)), elements=values))
def test_row_max_and_first_true_match_numpy(Q):
    np.testing.assert_array_equal(row_max(Q), Q.max(axis=1))
    mask = np.median(Q) <= Q
    np.testing.assert_array_equal(first_true(mask), mask.argmax(axis=1))


def test_row_max_propagates_nan_like_numpy():
    Q = np.array([[1.0, np.nan, 0.0], [2.0, 3.0, -np.inf]])
    np.testing.assert_array_equal(row_max(Q), Q.max(axis=1))


@given(arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 6)), elements=st.integers(-3, 3).map(float)),
       st.integers(0, 2**32 - 1))  # fmt: skip
def test_improvement_keeps_the_current_action_when_tied_and_is_greedy_otherwise(Q, seed):
    policy = np.random.default_rng(seed).integers(0, Q.shape[1], Q.shape[0])
    new = improve(Q, policy)
    best = Q.max(axis=1)
    rows = np.arange(Q.shape[0])
    tied = Q[rows, policy] == best
    np.testing.assert_array_equal(new[tied], policy[tied])
    np.testing.assert_array_equal(new[~tied], greedy(Q)[~tied])
    assert (Q[rows, new] == best).all()
