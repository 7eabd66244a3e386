"""One seed helper: every entry point reproducible from an int, a numpy integer, a SeedSequence or a Generator."""

from __future__ import annotations

import numpy as np
import pytest

import bellkit as bk
from bellkit.seeding import int_seed, make_rng, seed_sequence, spawn_seeds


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
def test_an_exploration_run_is_reproducible_from_any_seed(kind):
    """Generator, SeedSequence and numpy-integer seeds once became fresh entropy in the comparison."""
    from bellkit.exploration import run, steps_to_optimal

    make = _seeds()[kind]
    mdp = bk.examples.robot_line()
    a = run(mdp, "ce:0.1", 300, seeds=2, seed=make(), checkpoints=3)
    b = run(mdp, "ce:0.1", 300, seeds=2, seed=make(), checkpoints=3)
    np.testing.assert_array_equal(a.rewards, b.rewards)
    np.testing.assert_array_equal(steps_to_optimal(a, mdp), steps_to_optimal(b, mdp))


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
        bk.q_learning(bk.examples.robot_line(), steps=10, seeds=10 * MAX_SEEDS)
    with pytest.raises(ValueError, match="at most 1,000,000"):
        sweep(dict, {"x": [1]}, seeds=10 * MAX_SEEDS, store=":memory:")
    with pytest.raises(ValueError, match="at most 1,000,000"):  # the one count check, before any memory
        explore(bk.examples.riverswim(), "psrl", 10**8, seeds=10**7)
    with pytest.raises(ValueError, match="needs about"):  # the memory check comes before the seeds
        explore(bk.examples.riverswim(), "psrl", 10**8, seeds=10**6)
    assert all(n <= MAX_SEEDS for n in spawned), spawned  # refused before any child was spawned


def test_seeds_means_one_thing_everywhere_a_count_spawned_from_seed_or_the_seeds_themselves():
    from bellkit.deep.compiled import train_many
    from bellkit.experiments import sweep
    from bellkit.exploration import run
    from bellkit.seeding import seed_count, seed_list
    from tests.experiments.runfns import quadratic

    assert seed_list(3, 7) == spawn_seeds(7, 3) and seed_list([5, 2], 7) == [5, 2]
    assert seed_list(range(2), None) == [0, 1] and seed_count(np.array([4, 4, 1])) == 3
    assert seed_list([np.random.SeedSequence(1)], bits=32) == [int_seed(np.random.SeedSequence(1))]
    for bad in (0, -1, [], "3", 2.0, True, None):
        with pytest.raises(ValueError, match="seeds must be a positive integer|number of seeds"):
            seed_count(bad)
    mdp = bk.examples.robot_line()
    # the same count and entry seed give the same run seeds in every entry point (63 bits where SQLite keeps them)
    assert list(run(mdp, "mbie", 10, seeds=3, seed=11).seeds) == seed_list(3, 11, bits=63)
    assert list(bk.q_learning(mdp, steps=10, seed=11, seeds=3).seeds) == seed_list(3, 11)
    import tempfile

    res = sweep(quadratic, {"x": [1]}, 3, seed=11, store=tempfile.mkdtemp() + "/s.sqlite", workers=1)
    assert sorted(r.seed for r in res.records) == sorted(seed_list(3, 11, bits=63))
    pytest.importorskip("jax", reason="JAX (the deep extra) is not installed")
    from bellkit.deep import DQNConfig

    small = DQNConfig(hidden_sizes=(8,), learning_starts=50, buffer_size=200, batch_size=8)
    assert list(train_many(small, "CartPole-v1", 2, 64, seed=11, eval_episodes=1).seeds) == seed_list(
        2, 11, bits=32
    )


def test_the_old_names_of_seeds_still_work_for_one_release_with_a_warning():
    import tempfile

    from bellkit.experiments import sweep
    from tests.experiments.runfns import quadratic

    mdp = bk.examples.robot_line()
    with pytest.warns(DeprecationWarning, match=r"learn\(n_seeds=...\) is now learn\(seeds=...\)"):
        old = bk.q_learning(mdp, steps=10, seed=3, n_seeds=2)
    assert old.seeds == bk.q_learning(mdp, steps=10, seed=3, seeds=2).seeds
    with pytest.warns(DeprecationWarning, match="run_seeds"):
        assert bk.q_learning(mdp, steps=10, run_seeds=[4, 5]).seeds == (4, 5)
    with pytest.raises(ValueError, match="give seeds= alone"):
        bk.q_learning(mdp, steps=10, seeds=2, n_seeds=2)
    with pytest.warns(DeprecationWarning, match=r"sweep\(root_seed=...\) is now sweep\(seed=...\)"):
        res = sweep(quadratic, {"x": [1]}, 2, root_seed=5, store=tempfile.mkdtemp() + "/s.sqlite", workers=1)
    assert sorted(r.seed for r in res.records) == sorted(spawn_seeds(5, 2, bits=63))
