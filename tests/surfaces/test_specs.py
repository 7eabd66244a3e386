"""One spec grammar: the quoted defects of issue 12 and the grammar's own contract."""

import math

import pytest

import bellkit as bk
from bellkit.bandits import parse_policy
from bellkit.mdp.registry import resolve
from bellkit.specs import Form, Param, Registry, check_number, check_options, parse_bool, parse_kwargs
from bellkit.tabular.parsing import parse_alpha, parse_exploration
from bellkit.tabular.schedules import Linear, parse_schedule


@pytest.mark.parametrize(
    ("parse", "text", "message"),
    [
        (parse_alpha, "counter", "unknown step size 'counter'"),
        (parse_alpha, "1.5", "alpha must be in (0, 1], got 1.5"),
        (parse_alpha, "-0.1", "alpha must be in (0, 1]"),
        (parse_alpha, "count:2", "omega must be in (0, 1]"),
        (parse_alpha, "count:0.5:1", "unexpected argument '1'"),
        (parse_exploration, "1.5", "epsilon must be in [0, 1], got 1.5"),
        (parse_exploration, "-1", "epsilon must be in [0, 1], got -1"),
        (parse_exploration, "nan", "unknown exploration 'nan'"),
        (parse_exploration, "linear:2:0.05:100", "epsilon must be in [0, 1], got 2.0"),
        (parse_exploration, "linear:1:0.05", "missing STEPS"),
        (parse_exploration, "linear:1:0.05:0", "STEPS must be >= 1"),
        (parse_exploration, "linear:1:0.05:1.5", "expected an integer"),
        (parse_exploration, "ucb:-1", "UCB c must be >= 0"),
        (parse_exploration, "softmax:0", "softmax temperature must be > 0"),
        (parse_policy, "greedy:5", "unexpected argument '5'; use greedy"),
        (parse_policy, "ts:weird", "prior must be one of beta, gaussian, got 'weird'"),
        (parse_policy, "ucb:-1", "UCB c must be >= 0, got -1.0"),
        (parse_policy, "grad:0", "gradient alpha must be > 0, got 0.0"),
        (parse_policy, "eps:1.2", "epsilon must be in [0, 1]"),
        (parse_policy, "exp3:0", "EXP3 gamma must be in (0, 1]"),
        (parse_policy, "ducb:1.5", "discount must be in (0, 1]"),
        (parse_policy, "magic", "unknown bandit policy 'magic'"),
    ],
)
def test_bad_specs_name_the_spec_and_the_rule(parse, text, message):
    with pytest.raises(ValueError) as err:
        parse(text)
    assert message in str(err.value)
    assert "use " in str(err.value)  # the allowed form is always shown


def test_good_specs():
    assert parse_alpha("count") == bk.tabular.CountStep(1.0)
    assert parse_alpha("count:0.6") == bk.tabular.CountStep(0.6)
    assert parse_alpha("0.5") == bk.tabular.ConstantStep(0.5)
    assert parse_exploration("linear:1:0.05:50000").epsilon == Linear(1.0, 0.05, 50000)
    assert parse_exploration("softmax:linear:1:0.1:100").temperature == Linear(1.0, 0.1, 100)
    assert parse_exploration("ucb:2").c == 2.0
    assert parse_schedule("exponential:1:0.01:0.99").decay == 0.99
    assert parse_policy("ts:gaussian").prior == "gaussian"
    assert parse_policy("eps").epsilon == 0.1
    assert parse_policy("grad-nobase:0.2").baseline is False


def test_api_validates_objects_and_numbers_the_same_way():
    m = bk.examples.robot_line()
    for eps in (math.nan, 1.5, -1.0):
        with pytest.raises(ValueError, match="epsilon must"):
            bk.q_learning(m, steps=10, epsilon=eps)
    with pytest.raises(ValueError, match="UCB c must be >= 0"):
        bk.bandits.UCB1(-1.0)
    with pytest.raises(ValueError, match="gradient alpha must be > 0"):
        bk.bandits.GradientBandit(0.0)
    with pytest.raises(ValueError, match="LinUCB alpha must be >= 0"):
        bk.bandits.LinUCB(-1.0)
    with pytest.raises(ValueError, match="alpha must be a number, got nan"):
        bk.q_learning(m, steps=10, alpha=math.nan)
    with pytest.raises(ValueError, match="steps must be"):
        bk.q_learning(m, steps=0)


def test_booleans_are_strict():
    assert parse_bool("true") and parse_bool("1") and not parse_bool("FALSE") and not parse_bool("0")
    with pytest.raises(ValueError, match="expected a boolean"):
        parse_bool("maybe")
    assert parse_kwargs("map_name=8x8,is_slippery=false") == {"map_name": "8x8", "is_slippery": False}
    with pytest.raises(ValueError, match="expected KEY=VALUE"):
        parse_kwargs("map_name")
    with pytest.raises(ValueError, match="given twice"):
        parse_kwargs("a=1,a=2")


def test_gym_kwargs_are_checked_against_the_env():
    with pytest.raises(ValueError, match="is_slippery='maybe': expected a boolean"):
        resolve("FrozenLake-v1", **parse_kwargs("is_slippery=maybe"))
    with pytest.raises(ValueError, match="map_name='9x9'"):
        resolve("FrozenLake-v1", map_name="9x9")
    with pytest.raises(ValueError, match="has no option 'is_slipery'; its options: .*is_slippery"):
        resolve("FrozenLake-v1", is_slipery=False)
    with pytest.raises(
        ValueError, match="unknown Gymnasium env id 'FrozenLake-v9'; did you mean FrozenLake-v1"
    ):
        resolve("FrozenLake-v9")
    assert resolve("FrozenLake-v1", is_slippery=0).mdp.n_states == 16  # 1/0 are booleans too


def test_random_model_spec():
    assert resolve("random:20x3x4", seed=0).mdp.n_states == 20
    for bad in ("random:20x3", "random:0x3x1", "random:5x2x9", "random:axbxc", "random"):
        with pytest.raises(ValueError, match="random"):
            resolve(bad)


def test_registry_contract():
    reg = Registry(
        "thing", (Form("a", (Param("x", "int", low=1), Param("y", default=0.5)), lambda x, y: (x, y)),)
    )
    assert reg.parse("a:3") == (3, 0.5)
    assert reg.parse("a:3:0.25") == (3, 0.25)
    with pytest.raises(ValueError, match="missing X"):
        reg.parse("a")
    with pytest.raises(ValueError, match="x must be >= 1, got 0"):
        reg.parse("a:0")
    with pytest.raises(ValueError, match="unknown thing 'b:1'; use a:X:\\[Y\\]"):
        reg.parse("b:1")
    with pytest.raises(ValueError, match="must be a number, got nan"):
        check_number("x", math.nan)
    with pytest.raises(ValueError, match="must be an integer"):
        check_number("n", 1.5, integer=True)
    with pytest.raises(ValueError, match="must be a number"):
        check_number("x", True)
    with pytest.raises(ValueError, match="unknown t option\\(s\\) z"):
        check_options({"z": 1}, {"x": Param("x")}, "t")
    with pytest.raises(ValueError, match="t option steps=0: steps must be >= 1"):
        check_options({"steps": 0}, {"steps": Param("steps", "int", low=1)}, "t")
