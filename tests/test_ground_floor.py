"""The rules every package shares, each written once: seeds, greedy choice, number checks, named models."""

from __future__ import annotations

import numpy as np
import pytest

import bellkit as bk
from bellkit import choice
from bellkit.bandits import Testbed, simulate
from bellkit.bandits import parse_policy as policy
from bellkit.mdp.registry import MODELS, record, resolve, title
from bellkit.seeding import children, int_seed, seed_sequence, spawn_seeds
from bellkit.specs import check_count
from bellkit.tabular import TabularConfig

# ---------------------------------------------------------------------- seeds


def test_a_seed_sequence_is_never_spawned_from_so_it_names_the_same_runs_twice():
    ss = np.random.SeedSequence(11)
    first = spawn_seeds(ss, 3)
    assert spawn_seeds(ss, 3) == first == spawn_seeds(11, 3)
    assert ss.n_children_spawned == 0
    child = children(ss, 2)[1]  # a child (with a spawn key) is copied with its key
    assert seed_sequence(child).spawn_key == child.spawn_key
    assert spawn_seeds(child, 2) == spawn_seeds(children(11, 2)[1], 2)


def test_q_learning_gives_the_same_numbers_from_one_seed_sequence_passed_twice():
    mdp = bk.examples.robot_line()
    ss = np.random.SeedSequence(5)
    a = bk.q_learning(mdp, steps=500, seed=ss, seeds=2)
    b = bk.q_learning(mdp, steps=500, seed=ss, seeds=2)
    np.testing.assert_array_equal(a.Q_seeds, b.Q_seeds)


def test_int_seed_keeps_an_int_and_reduces_every_other_form():
    assert int_seed(7) == 7 and int_seed(np.uint32(7)) == 7
    assert int_seed(np.random.SeedSequence(7)) == int_seed(np.random.SeedSequence(7)) < 2**32
    assert int_seed(np.random.default_rng(3)) == int_seed(np.random.default_rng(3))
    assert int_seed(None) < 2**32
    assert int_seed(2**40, bits=63) == 2**40
    with pytest.raises(
        ValueError, match=r"seed must be a non-negative integer below 2\*\*32, got 4294967296"
    ):
        int_seed(2**32)
    with pytest.raises(ValueError, match="non-negative"):
        int_seed(-1)
    with pytest.raises(TypeError, match="seed must be"):
        int_seed(1.5)


def test_sweeps_take_every_seed_form_and_refuse_a_float_seed(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from bellkit.experiments import sweep
    from tests.experiments.runfns import quadratic

    def run(seeds, root_seed, store):
        with ThreadPoolExecutor(1) as pool:
            res = sweep(quadratic, {"x": [1]}, seeds, seed=root_seed, store=tmp_path / store, executor=pool)
        return sorted(r.seed for r in res.records)

    explicit = run([np.random.SeedSequence(2), 5], 0, "a.sqlite")
    assert explicit == sorted([int_seed(np.random.SeedSequence(2), bits=63), 5])
    assert run(2, np.random.SeedSequence(9), "b.sqlite") == sorted(spawn_seeds(9, 2, bits=63))
    with pytest.raises(TypeError, match="seed must be"):
        run([1.5], 0, "c.sqlite")


def test_a_list_of_seeds_reads_every_seed_form_as_dqn_would():
    from bellkit.seeding import seed_list

    assert seed_list(3, 0, bits=32) == spawn_seeds(0, 3, bits=32)  # a count is spawned, as everywhere
    assert seed_list([4, np.int64(5)], bits=32) == [4, 5] and seed_list(range(2, 4), bits=32) == [2, 3]
    ss = np.random.SeedSequence(8)
    assert seed_list([ss], bits=32) == [int_seed(ss)] and seed_list(1, None, bits=32)[0] < 2**32
    for bad in (0, [], ss):
        with pytest.raises(ValueError, match="positive integer|non-empty list"):
            seed_list(bad, bits=32)
    with pytest.raises(TypeError, match="seed must be"):
        seed_list(["1"], bits=32)
    with pytest.raises(ValueError, match="below 2\\*\\*32"):
        seed_list([2**32], bits=32)


# ---------------------------------------------------------------------- greedy choice


def test_greedy_choice_ties_within_round_off_go_to_the_lowest_index():
    Q = np.array([[1.0, 1.0 + 1e-14, 0.5], [0.0, 2.0, 2.0], [-np.inf, 3.0, -np.inf]])
    assert choice.greedy(Q).tolist() == [0, 1, 1]
    assert choice.greedy(np.stack([Q, Q])).tolist() == [[0, 1, 1], [0, 1, 1]]  # any leading axes
    assert choice.improve(Q, np.array([1, 2, 1])).tolist() == [1, 2, 1]  # the current action kept among ties
    assert choice.masked_greedy(Q[:1], np.array([[True, False, True]])).tolist() == [0]


def test_random_tie_breaking_is_uniform_over_exact_ties_only():
    rng = np.random.default_rng(0)
    values = np.tile([1.0, 3.0, 3.0, 2.0], (4000, 1))
    picks = choice.argmax_random(values, rng)
    assert set(np.unique(picks)) == {1, 2} and abs(float(np.mean(picks == 1)) - 0.5) < 0.03
    assert choice.argmax_random(np.array([[0.0, 1.0, 1.0 - 1e-15]]), rng).tolist() == [1]  # exact ties only
    near = choice.near_best(np.array([[1.0, 1.0 - 1e-15, 0.0]]))
    assert near.tolist() == [[True, True, False]]
    assert set(choice.random_among(np.repeat(near, 200, axis=0), rng).tolist()) == {0, 1}


# ---------------------------------------------------------------------- number checks


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: TabularConfig(steps=True), "steps must be a positive integer, got True"),
        (lambda: TabularConfig(steps=2.5), "steps must be a positive integer, got 2.5"),
        (lambda: TabularConfig(n_checkpoints=True), "n_checkpoints must be a positive integer, got True"),
        (lambda: TabularConfig(max_episode_steps=0), "max_episode_steps must be a positive integer or None"),
        (lambda: TabularConfig(q_init=float("inf")), "q_init must be a finite number"),
        (lambda: TabularConfig(steps=2**63), r"steps must be at most 2\*\*63 - 1"),
        (lambda: Testbed(k=True), r"Testbed k \(arms\) must be an integer >= 2, got True"),
        (lambda: Testbed(reward_sd=float("nan")), "Testbed: reward_sd must be a number, got nan"),
        (
            lambda: simulate(Testbed(), policy("greedy"), runs=True, steps=5),
            "runs must be a positive integer",
        ),
        (lambda: bk.examples.random_mdp(True, 2, 1), "n_states must be a positive integer, got True"),
        (lambda: bk.backward_induction(bk.examples.robot_line(), horizon=True), "horizon must be a positive"),
        (
            lambda: bk.examples.robot_line().to_env(max_steps=True),
            "max_steps must be a positive integer or None",
        ),
    ],
)
def test_one_number_check_names_the_value_everywhere(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_dqn_config_checks_its_numbers_before_their_ranges():
    pytest.importorskip("jax", reason="DQNConfig lives in the deep extra: pip install 'bellkit[deep]'")
    from bellkit.deep import DQNConfig

    for field, bad in (
        ("gamma", "0.9"),
        ("learning_rate", True),
        ("tau", float("nan")),
        ("learning_starts", 1.5),
    ):
        with pytest.raises(ValueError, match=f"DQNConfig.{field} must be"):
            DQNConfig(**{field: bad})
    assert DQNConfig(batch_size=64.0).batch_size == 64 and isinstance(
        DQNConfig(batch_size=64.0).batch_size, int
    )


def test_an_integral_float_is_a_count_and_comes_back_an_int():
    assert check_count("n", 1e3) == 1000 and isinstance(check_count("n", np.float64(3.0)), int)
    assert TabularConfig(steps=1e4).steps == 10_000
    assert check_count("n", None, none=True) is None


# ---------------------------------------------------------------------- named models


def test_every_record_in_the_menu_loads_and_the_explorer_lists_exactly_those():
    from bellkit.view import api

    menu = [rec.menu for rec in MODELS if rec.menu is not None]
    assert [m.name for m in api.MODELS] == menu
    for name in menu:
        named = resolve(name)
        assert named.record is record(name) and title(name) != name
        assert named.marks is None or len(named.marks) == named.mdp.n_states
    assert title("slow-grid:7") == "A 7x7 grid that mixes slowly (gamma near 1)"
    assert record("FrozenLake-v0") is None and record("model.npz") is None


def test_the_cliff_is_read_from_the_model_and_matches_gymnasiums_own_map():
    from bellkit.gym_make import make_env

    named = resolve("CliffWalking-v1")
    env = make_env("CliffWalking-v1").unwrapped
    cliff = [mark == "C" for mark in named.marks]
    assert cliff == np.asarray(env._cliff).ravel().tolist()  # the oracle only; bellkit never reads it
    assert named.marks[env.start_state_index] == "S" and named.marks[47] == "G"


def test_a_family_and_its_slip_come_from_one_record():
    grid = resolve("slow-grid:5", slip=0.2)
    assert (
        grid.grid == (5, 5)
        and grid.record is record("slow-grid:N")
        and grid.record.arrows == ("N", "S", "W", "E")
    )
    assert resolve("random:6x2x2", seed=3).mdp.n_states == 6
    with pytest.raises(ValueError, match="gambler has no slip probability; models with one: robot-line"):
        resolve("gambler", slip=0.1)
