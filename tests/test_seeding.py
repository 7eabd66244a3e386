"""One seed helper: every entry point reproducible from an int, a numpy integer, a SeedSequence or a Generator."""

from __future__ import annotations

import numpy as np
import pytest

import bellkit as bk
from bellkit.estimation.compare import compare_exploration
from bellkit.seeding import make_rng, seed_sequence, spawn_seeds


def _seeds():
    """The same entry seed in each accepted form, built fresh for every call."""
    return {
        "int": lambda: 7,
        "numpy integer": lambda: np.int64(7),
        "SeedSequence": lambda: np.random.SeedSequence(7),
        "Generator": lambda: np.random.default_rng(123),
    }


@pytest.mark.parametrize("kind", list(_seeds()))
def test_spawned_seeds_repeat_for_every_kind_of_seed(kind):
    make = _seeds()[kind]
    assert spawn_seeds(make(), 4) == spawn_seeds(make(), 4)
    assert len(set(spawn_seeds(make(), 4))) == 4
    assert all(s < 2**63 for s in spawn_seeds(make(), 4, bits=63))


def test_int_numpy_integer_and_seed_sequence_name_the_same_runs():
    assert spawn_seeds(7, 3) == spawn_seeds(np.int64(7), 3) == spawn_seeds(np.random.SeedSequence(7), 3)


def test_bad_seeds_are_refused_by_name():
    with pytest.raises(ValueError, match="non-negative"):
        seed_sequence(-1)
    for bad in (1.5, "7", True):
        with pytest.raises(TypeError, match="seed must be"):
            seed_sequence(bad)
    with pytest.raises(ValueError, match="positive integer"):
        spawn_seeds(0, 0)


def test_make_rng_passes_a_generator_through():
    g = np.random.default_rng(0)
    assert make_rng(g) is g
    assert make_rng(3).random() == np.random.default_rng(3).random()


@pytest.mark.parametrize("kind", list(_seeds()))
def test_compare_exploration_is_reproducible_from_any_seed(kind):
    """It used to turn Generator, SeedSequence and numpy-integer seeds into fresh entropy."""
    make = _seeds()[kind]
    mdp = bk.examples.robot_line()
    a = compare_exploration(mdp, 300, seeds=2, check_every=100, seed=make())
    b = compare_exploration(mdp, 300, seeds=2, check_every=100, seed=make())
    for name in a.steps_to_optimal:
        np.testing.assert_array_equal(a.steps_to_optimal[name], b.steps_to_optimal[name])


def test_compare_exploration_int_seed_numbers_are_unchanged():
    """An int seed gives what it gave before the seed helper: Q-learning's runs are its own spawn."""
    mdp = bk.examples.robot_line()
    res = compare_exploration(mdp, 2000, seeds=3, check_every=100, seed=5)
    ql = bk.q_learning(mdp, steps=2000, seed=5, n_seeds=3, n_checkpoints=20)
    ok = ql.greedy_value >= ql.optimal_value - 1e-6 * max(1.0, abs(ql.optimal_value))
    expected = [ql.checkpoints[np.flatnonzero(row)[0]] if row.any() else np.inf for row in ok]
    np.testing.assert_array_equal(res.steps_to_optimal["q_learning"], expected)


def test_an_absurd_number_of_seeds_is_refused_before_any_is_spawned(monkeypatch):
    from bellkit import seeding
    from bellkit.experiments import sweep
    from bellkit.exploration import run as explore
    from bellkit.seeding import MAX_SEEDS, spawn_seeds

    spawned: list[int] = []
    real = seeding.seed_sequence

    class Counting:  # every run's seeds are spawned by seeding.children from seed_sequence(...)
        def __init__(self, seed):
            self.inner = real(seed)

        def spawn(self, n_children):
            spawned.append(n_children)
            return self.inner.spawn(n_children)

    monkeypatch.setattr(seeding, "seed_sequence", Counting)
    with pytest.raises(ValueError, match=r"at most 1,000,000 in one call, got 10,000,000"):
        spawn_seeds(0, 10 * MAX_SEEDS)
    with pytest.raises(ValueError, match="at most 1,000,000"):
        bk.q_learning(bk.examples.robot_line(), steps=10, n_seeds=10 * MAX_SEEDS)
    with pytest.raises(ValueError, match="at most 1,000,000"):
        sweep(dict, {"x": [1]}, seeds=10 * MAX_SEEDS, store=":memory:")
    with pytest.raises(ValueError, match="needs about"):  # the memory check comes before the seeds
        explore(bk.examples.riverswim(), "psrl", 10**8, seeds=10**7)
    assert all(n <= MAX_SEEDS for n in spawned), spawned  # refused before any child was spawned
