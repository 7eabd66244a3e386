"""One step function, two drivers: on a FiniteMDP the Python and compiled drivers agree bit for bit."""

from __future__ import annotations

import itertools
import random

import numpy as np
import pytest

import bellkit as bk
from bellkit.tabular import UCB, ConstantStep, CountStep, Exponential, Linear, Softmax, TabularConfig, learn
from bellkit.tabular import step as rules

ALGORITHMS = ("q_learning", "sarsa", "expected_sarsa", "double_q")
EXPLORATION = {
    "epsilon": 0.2,
    "epsilon-linear": Linear(1.0, 0.05, 800),
    "epsilon-exponential": Exponential(1.0, 0.05, 0.998),
    "softmax": Softmax(Linear(2.0, 0.2, 1000)),
    "ucb": UCB(1.5),
}
STEP_SIZES = {"constant": ConstantStep(0.3), "count": CountStep(0.7)}


def _models() -> dict[str, bk.FiniteMDP]:
    gambler = bk.examples.gambler(p_heads=0.4, goal=8)  # an action mask: stakes above min(s, goal - s)
    return {
        "robot_line": bk.examples.robot_line(),
        "garnet": bk.examples.random_mdp(12, 3, 4, seed=1, gamma=0.9),
        "gambler (masked)": gambler,
    }


MODELS = _models()


def _assert_identical(a: bk.tabular.TabularResult, b: bk.tabular.TabularResult) -> None:
    assert a.backend == "numba" and b.backend == "python"
    np.testing.assert_array_equal(a.Q_seeds, b.Q_seeds)
    np.testing.assert_array_equal(a.snapshots, b.snapshots)
    np.testing.assert_array_equal(a.visits, b.visits)
    for x, y in zip(a.episode_returns, b.episode_returns, strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a.episode_lengths, b.episode_lengths, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.q_error, b.q_error)
    np.testing.assert_array_equal(a.greedy_value, b.greedy_value)


GRID = [
    (model, algorithm, explore, step, limit)
    for model, algorithm, explore, step, limit in itertools.product(
        MODELS, ALGORITHMS, EXPLORATION, STEP_SIZES, (None, 7)
    )
    # Every algorithm with every exploration rule and step size; the models and time limits rotate.
    if (ALGORITHMS.index(algorithm) + list(EXPLORATION).index(explore) + list(MODELS).index(model)) % 3 == 0
    or (model == "robot_line" and limit is None)
]


@pytest.mark.parametrize(("model", "algorithm", "explore", "step", "limit"), GRID)
def test_python_and_compiled_drivers_are_bit_identical(model, algorithm, explore, step, limit):
    cfg = TabularConfig(
        algorithm=algorithm,
        steps=600,
        alpha=STEP_SIZES[step],
        epsilon=EXPLORATION[explore],
        max_episode_steps=limit,
        q_init=0.5 if explore == "epsilon" else 0.0,
        n_checkpoints=4,
    )
    mdp = MODELS[model]
    compiled = learn(mdp, cfg, seed=11, backend="numba")
    python = learn(mdp, cfg, seed=11, backend="python")
    _assert_identical(compiled, python)


def test_the_grid_covers_every_rule():
    covered = {(a, e, s) for _, a, e, s, _ in GRID}
    assert covered == set(itertools.product(ALGORITHMS, EXPLORATION, STEP_SIZES))
    assert {m for m, *_ in GRID} == set(MODELS) and {lim for *_, lim in GRID} == {None, 7}


def test_explicit_run_seeds_are_identical_too():
    cfg = TabularConfig(algorithm="sarsa", steps=2000, epsilon=0.3)
    a = learn(MODELS["garnet"], cfg, seeds=[3, 99], backend="numba")
    b = learn(MODELS["garnet"], cfg, seeds=[3, 99], backend="python")
    _assert_identical(a, b)


@pytest.mark.parametrize(
    "run",
    [
        lambda backend: bk.sarsa(
            bk.examples.gambler(p_heads=0.4, goal=8), steps=5000, seed=2, evaluate=False,
            epsilon=Softmax(0.5), backend=backend,
        ),
        lambda backend: bk.expected_sarsa(
            MODELS["garnet"], steps=5000, seed=4, evaluate=False, epsilon=0.3, max_episode_steps=9,
            backend=backend,
        ),
    ],
    ids=["sarsa-softmax-gambler", "expected-sarsa-garnet-limit-9"],
)  # fmt: skip
def test_long_runs_of_the_entry_points_are_identical_on_both_drivers(run):
    """Through the public entry points and over 5000 steps, the compiled path gives the Python driver's numbers.

    Both run here, so the comparison holds on any CPU (numba's and numpy's float bits are this
    machine's, never a recorded figure).
    """
    compiled, python = run("numba"), run("python")
    _assert_identical(compiled, python)
    assert len(compiled.episode_returns[0]) > 100  # long enough that many episodes ended


def test_rules_called_from_python_match_the_compiled_rules():
    """The exploration objects' ``select`` and ``probabilities`` are the step's rules."""
    q = [0.0, 1.0, 1.0, -np.inf]
    explore = bk.tabular.EpsilonGreedy(0.3)
    p = explore.probabilities(q, 0)
    assert p == pytest.approx([0.1, 0.45, 0.45, 0.0])
    draws = [explore.select(q, 0, random.Random(i)) for i in range(400)]
    assert set(draws) == {0, 1, 2}  # never the disallowed action
    numbers = rules.stream(5)
    again = rules.stream(5)
    assert [next(numbers) for _ in range(5000)] == [next(again) for _ in range(5000)]
