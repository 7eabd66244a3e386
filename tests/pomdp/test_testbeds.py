"""RockSample, Tag and the 4x3 maze against their definitions (ZMDP's generators, APPL's Tag, pomdp-solve's 4x3).

The collections' files are under other licences and are not shipped; ``benchmarks/pomdp_models.py``
compares the builders with them entry by entry where they are fetched. Here each builder is pinned
to the facts of its definition, read off the generator or the file.
"""

import math

import numpy as np
import pytest

from bellkit import pomdp


def _row(model, s, a):
    """``{s': p}`` of one transition row."""
    T = model.transition(a)
    row = T[[s]].toarray()[0] if hasattr(T, "toarray") else np.asarray(T[s])
    return {int(j): float(row[j]) for j in np.nonzero(row)[0]}


# The generators' constants: (n, start, rocks, half-efficiency distance; 4x4's sensor is exp(-d)).
ZMDP = {
    "zmdp-4-4": (4, (0, 2), [(3, 1), (2, 1), (1, 3), (1, 0)], None),
    "zmdp-5-5": (5, (0, 2), [(2, 4), (0, 4), (3, 3), (2, 2), (4, 1)], 4.0),
    "zmdp-5-7": (5, (0, 2), [(1, 0), (2, 1), (1, 2), (2, 2), (4, 2), (0, 3), (3, 4)], 20.0),
    "zmdp-7-8": (7, (0, 3), [(2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6)], 20.0),
}


@pytest.mark.parametrize("name", list(ZMDP))
def test_rock_sample_is_zmdps_generator(name):
    n, (sx, sy), rocks, half = ZMDP[name]
    k = len(rocks)
    m = pomdp.rock_sample(name)
    assert (m.n_states, m.n_actions, m.n_observations) == (n * n * 2**k + 1, 4 + k + 1, 2)
    assert m.gamma == 0.95
    end = m.n_states - 1

    def state(x, y, r):  # the generator's AS_NUMBERS numbering
        return r + 2**k * (y + n * x)

    start = np.flatnonzero(m.initial)
    np.testing.assert_array_equal(start, [state(sx, sy, r) for r in range(2**k)])
    assert m.initial[start] == pytest.approx(2.0**-k)
    everything_good = 2**k - 1
    s = state(sx, sy, everything_good)
    # north, east, south, west: legal moves keep the rocks; leaving east pays 10; west off the grid is -100
    assert _row(m, s, 0) == {state(sx, sy + 1, everything_good): 1.0} and m.R[s, 0] == 0.0
    assert _row(m, s, 3) == {end: 1.0} and m.R[s, 3] == -100.0
    edge = state(n - 1, sy, everything_good)
    assert _row(m, edge, 1) == {end: 1.0} and m.R[edge, 1] == 10.0
    assert _row(m, s, 4 + k) == {end: 1.0} and m.R[s, 4 + k] == -100.0  # no rock at the start cell
    for i, (rx, ry) in enumerate(rocks):
        bit = 1 << (k - 1 - i)
        on_good, on_bad = state(rx, ry, everything_good), state(rx, ry, everything_good ^ bit)
        assert _row(m, on_good, 4 + k) == {on_bad: 1.0} and m.R[on_good, 4 + k] == 10.0  # sampled: now bad
        assert _row(m, on_bad, 4 + k) == {on_bad: 1.0} and m.R[on_bad, 4 + k] == -10.0
        d = math.hypot(sx - rx, sy - ry)
        eta = math.exp(-d) if half is None else math.exp(-d * math.log(2) / half)
        assert _row(m, s, 4 + i) == {s: 1.0}
        assert m.Z[4 + i, s] == pytest.approx([eta + (1 - eta) / 2, (1 - eta) / 2], abs=1e-15)
        rock_bad = state(sx, sy, everything_good ^ bit)
        assert m.Z[4 + i, rock_bad] == pytest.approx([(1 - eta) / 2, eta + (1 - eta) / 2], abs=1e-15)
    assert _row(m, end, 0) == {end: 1.0} and np.all(m.R[end] == 0.0)
    np.testing.assert_array_equal(m.Z[:4, :, 0], 1.0)  # a move always observes "good"


def test_rock_sample_10_10_is_the_size_of_zmdps():
    m = pomdp.rock_sample("zmdp-10-10")
    assert (m.n_states, m.n_actions) == (102_401, 15)
    assert pomdp.ROCK_SAMPLES["zmdp-10-10"].rocks[-1] == (9, 9)


def test_rock_sample_names_are_one_spec_grammar():
    assert pomdp.resolve("rock-sample:zmdp-5-5").n_states == 801
    assert pomdp.resolve("rock-sample").n_states == 257  # zmdp-4-4 by default
    with pytest.raises(ValueError, match=r"NAME must be one of zmdp-4-4, .*got 'zmdp-9-9'"):
        pomdp.resolve("rock-sample:zmdp-9-9")
    with pytest.raises(ValueError, match="unknown RockSample 'smith-4-4'; known: zmdp-4-4"):
        pomdp.rock_sample("smith-4-4")
    with pytest.raises(ValueError, match=r"unknown POMDP 'tagg' \(no such file\); use tiger, baby, 4x3, tag"):
        pomdp.resolve("tagg")


def test_tag_is_appls_chase():
    m = pomdp.tag()
    assert (m.n_states, m.n_actions, m.n_observations) == (870, 5, 30)
    tagged = 29
    # uniform over robot and opponent cells, never tagged: APPL's start, 1/841 each
    assert (
        m.initial.reshape(29, 30)[:, :29] == pytest.approx(1 / 841)
        and not m.initial.reshape(29, 30)[:, 29].any()
    )
    # rows read off TagAvoid.pomdp: robot in cell 0, opponent in cell 1 beside it, robot goes north
    assert _row(m, 1, 0) == pytest.approx({301: 0.4, 302: 0.4, 311: 0.2})
    assert _row(m, 0, 0) == pytest.approx({300: 0.6, 301: 0.2, 310: 0.2})  # both in cell 0
    assert _row(m, 0, 4) == {tagged: 1.0} and m.R[0, 4] == 10.0  # caught
    assert _row(m, 1, 4) == {1: 1.0} and m.R[1, 4] == -10.0  # a miss moves nothing
    assert _row(m, tagged, 2) == {tagged: 1.0} and m.R[tagged, 4] == 0.0 and m.R[tagged, 0] == -1.0
    assert m.Z[0, 300, 10] == 1.0  # robot in cell 10 sees its cell
    assert m.Z[0, 10 * 30 + 10, 29] == 1.0  # ... or "yes" when the opponent shares it


def test_four_by_three_is_russell_and_norvigs_maze():
    m = pomdp.four_by_three()
    assert (m.n_states, m.n_actions, m.n_observations) == (11, 4, 6)
    # state 9 (bottom row, third column) going east: 0.8 east, 0.1 north, 0.1 into the wall (stays).
    # pomdp-solve's 4x3.95.POMDP has 0.1 to state 8 there, a move no action makes (docs/pomdp.md).
    assert _row(m, 9, 2) == pytest.approx({10: 0.8, 5: 0.1, 9: 0.1})
    assert _row(m, 3, 0) == pytest.approx(dict(zip([0, 1, 2, 4, 5, 7, 8, 9, 10], [1 / 9] * 9, strict=True)))
    assert m.R[3, 0] == 1.0 and m.R[6, 1] == -1.0 and m.R[0, 0] == -0.04
    walls = [
        "left",
        "neither",
        "neither",
        "good",
        "both",
        "left",
        "bad",
        "left",
        "neither",
        "neither",
        "right",
    ]
    assert [m.observations[int(o)] for o in m.Z[0].argmax(axis=1)] == walls


def _bellman_gap(model, policy, beliefs):
    """``H V(b) - V(b)`` at each belief, ``V`` the policy's vectors' surface and ``H`` the exact backup."""
    out = []
    for b in beliefs:
        best = -np.inf
        for a in range(model.n_actions):
            q = float(b @ model.R[:, a])
            for o, p in enumerate(model.observation_probabilities(b, a)):
                if p > 1e-12:
                    q += model.gamma * p * policy.value(model.belief_update(b, a, o))
            best = max(best, q)
        out.append(best - policy.value(b))
    return np.array(out)


@pytest.mark.parametrize("method", ["pbvi", "hsvi"])
@pytest.mark.parametrize("seed", range(3))
def test_acting_on_the_vectors_earns_their_bound(method, seed):
    # V <= H V at every belief: acting greedily on the vectors then earns at least V(b0), the lower bound
    from .test_model import random_pomdp

    m = random_pomdp(seed, S=4, A=3, O=2, gamma=0.8)
    if method == "pbvi":
        policy = pomdp.point_based(m, n_beliefs=30, seed=seed)
    else:
        policy = pomdp.hsvi(m, gap=0.05, time_limit=20)
    B = np.random.default_rng(seed).dirichlet(np.ones(4) * 0.5, size=60)
    assert _bellman_gap(m, policy, B).min() >= -1e-9


def test_point_based_on_rock_sample_earns_its_lower_bound():
    # With Perseus's rule alone (old vectors kept only where better at the points), PBVI proved
    # 12.18 at b0 of RockSample(4,4) while acting on its vectors earned 0: the surface fell between points.
    m = pomdp.rock_sample("zmdp-4-4")
    policy = pomdp.point_based(m, n_beliefs=500, seed=3)
    assert policy.lower > 12  # beyond the blind policies' 8.57: the test sees vectors that plan
    earned = pomdp.simulate(m, policy, 300, seed=0, horizon=120).value
    assert policy.lower <= earned.high + 1e-9
    B = pomdp.reachable_beliefs(m, 40, seed=1)
    assert _bellman_gap(m, policy, B).min() >= -1e-9


def test_a_bad_layout_or_rate_is_refused_naming_it():
    L = pomdp.RockSampleLayout
    for build, words in [
        (
            lambda: L(4, ((9, 9),), (0, 0), 1.0, "x"),
            r"rock cell \(9, 9\) is not \(x, y\) with integers in 0..3",
        ),
        (lambda: L(4, ((1, 1), (1, 1)), (0, 0), 1.0, "x"), "two rocks share a cell"),
        (lambda: L(4, (), (0, 0), 1.0, "x"), "at least one rock"),
        (lambda: L(4, ((1, 1),), (0, 4), 1.0, "x"), r"start cell \(0, 4\)"),
        (lambda: L(4, ((1, 1),), (0, 0), 0.0, "x"), "half_distance must be > 0"),
        (lambda: pomdp.tag(stay=1.5), r"stay must be in \[0, 1\], got 1.5"),
        # 40 x 40 cells and 30 rocks: 1.7e12 states, refused before anything is built
        (
            lambda: pomdp.rock_sample(L(40, tuple((i, i) for i in range(30)), (0, 0), 1.0, "x")),
            r"RockSample of 1,717,986,918,401 states and 35 actions needs about .* of memory",
        ),
    ]:
        with pytest.raises(ValueError, match=words):
            build()


def test_the_quick_bounds_of_a_sparse_model_are_the_dense_ones():
    # RockSample is built sparse: the blind bound solves sparse systems, FIB multiplies sparse M_ao
    m = pomdp.rock_sample("zmdp-4-4")
    S, A = m.n_states, m.n_actions
    dense = pomdp.FinitePOMDP(m.T.toarray().reshape(S, A, S), m.Z, m.R, m.gamma, m.initial)
    np.testing.assert_allclose(pomdp.blind(m).vectors, pomdp.blind(dense).vectors, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        pomdp.fast_informed_bound(m).vectors, pomdp.fast_informed_bound(dense).vectors, rtol=1e-12, atol=1e-12
    )
    assert pomdp.blind(m).lower == pytest.approx(10 * 0.95**3)  # leave east from (0, 2): three steps, then 10
