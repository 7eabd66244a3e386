import math
import random

import pytest

from bellkit.tabular import (
    ConstantStep,
    CountStep,
    EpsilonGreedy,
    Exponential,
    Linear,
    Softmax,
    parse_schedule,
)
from bellkit.tabular.exploration import UCB
from bellkit.tabular.updates import (
    double_q_target,
    expected_sarsa_target,
    q_learning_target,
    sarsa_target,
    td_update,
)


def test_targets_by_hand():
    q_next = [1.0, 3.0, 2.0]
    assert q_learning_target(1.0, q_next, 0.5, False) == 1.0 + 0.5 * 3.0
    assert q_learning_target(1.0, q_next, 0.5, True) == 1.0  # terminated: no bootstrap
    assert sarsa_target(1.0, q_next, 2, 0.5, False) == 2.0
    assert expected_sarsa_target(0.0, q_next, [0.2, 0.5, 0.3], 1.0, False) == pytest.approx(0.2 + 1.5 + 0.6)
    assert double_q_target(0.0, [0.0, 5.0, 1.0], [7.0, -1.0, 9.0], 1.0, False) == -1.0
    assert double_q_target(0.0, [2.0, 2.0], [7.0, 9.0], 1.0, False) == 7.0  # tie: lowest index


def test_td_update_is_the_lectures_and_the_gradient_form():
    q, target, alpha = 2.0, 10.0, 0.25
    assert td_update(q, target, alpha) == (1 - alpha) * q + alpha * target
    assert td_update(q, target, alpha) == pytest.approx(q - alpha * (q - target))
    assert td_update(q, target, 1.0) == target


def test_schedules():
    assert Linear(1.0, 0.0, 10).value(5) == 0.5 and Linear(1.0, 0.0, 10).value(50) == 0.0
    e = Exponential(1.0, 0.1, 0.5)
    assert e.value(1) == pytest.approx(0.5) and e.value(100) == 0.1
    assert parse_schedule("0.2").value(7) == 0.2
    assert parse_schedule("linear:1:0.1:100") == Linear(1.0, 0.1, 100)
    assert parse_schedule("exp:1:0.01:0.99") == Exponential(1.0, 0.01, 0.99)
    with pytest.raises(ValueError, match="unknown schedule 'fast'"):
        parse_schedule("fast")
    with pytest.raises(ValueError, match=r"DECAY must be in \(0, 1\]"):
        Exponential(1.0, 0.0, 1.5)


def test_step_sizes():
    assert ConstantStep(0.3).value(10) == 0.3
    assert CountStep(1.0).value(4) == 0.25 and CountStep(0.5).value(4) == 0.5
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\]"):
        ConstantStep(0.0)
    with pytest.raises(ValueError, match="omega"):
        CountStep(1.5)


def test_exploration_probabilities():
    eg = EpsilonGreedy(0.3)
    p = eg.probabilities([1.0, 2.0, 2.0], 0)
    assert p == pytest.approx([0.1, 0.45, 0.45])
    sm = Softmax(1.0).probabilities([0.0, math.log(3.0)], 0)
    assert sm == pytest.approx([0.25, 0.75])
    assert UCB(1.0).probabilities([5.0, 0.0], 0, [3, 0]) == [0.0, 1.0]  # untried first


def test_epsilon_zero_breaks_ties_at_random():
    rng = random.Random(0)
    picks = {EpsilonGreedy(0.0).select([0.0, 0.0], 0, rng) for _ in range(50)}
    assert picks == {0, 1}
