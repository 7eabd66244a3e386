"""The explorer's JSON API against the lecture's numbers, called directly and over HTTP."""

import json

import numpy as np
import pytest

from bellkit.view import api, costs

LECTURE_Q2_LEFT = [0.009, 1, 0.891, 0, 0.9, 0, 89.1]  # the notes' "t = 2" table (their Q^2, errata: Q^3)
LECTURE_Q2_RIGHT = [0.891, 0, 0.009, 0, 89.1, 100, 0.9]


def test_models_lists_the_built_ins_and_gymnasium_toy_text():
    names = [m["name"] for m in api.models()["models"]]
    for name in (
        "robot-line",
        "gridworld-5x5",
        "gridworld-4x4",
        "gambler",
        "FrozenLake-v1",
        "CliffWalking-v1",
    ):
        assert name in names
    robot = api.models()["models"][0]
    assert (robot["n_states"], robot["n_actions"], robot["gamma"], robot["slip"]) == (7, 2, 0.9, 0.01)


def test_value_iteration_history_is_the_lectures():
    out = api.plan({"model": "robot-line", "record": True})
    assert out["states"] == ["-1", "0", "1", "2", "3", "4", "5"] and out["actions"] == ["left", "right"]
    history = np.array(out["history"])
    assert np.all(history[0] == 0)
    np.testing.assert_allclose(history[1][:, 1], [0, 0, 0, 0, 0, 100, 0])
    np.testing.assert_allclose(history[2][:, 0], LECTURE_Q2_LEFT, atol=1e-12)
    np.testing.assert_allclose(history[2][:, 1], LECTURE_Q2_RIGHT, atol=1e-12)
    # converged: the notes' Q* rounded to two decimals (Q_right(3) = 470.73, errata) and pi*
    assert round(out["Q"][4][1], 2) == 470.73 and round(out["Q"][6][0], 2) == 471.16
    assert out["policy"] == ["right"] * 6 + ["left"]
    assert out["converged"] and out["history_complete"]
    assert out["history_V"][2] == [max(q) for q in out["history"][2]]
    json.dumps(out, allow_nan=False)  # strict JSON


def test_editing_r_4_right_turns_state_3_left():
    base = api.plan({"model": "robot-line"})
    assert base["policy"][4] == "right"
    R = [row[:] for row in base["R"]]
    assert R[5][1] == 100  # R(4, right)
    R[5][1] = 0
    edited = api.plan({"model": "robot-line", "rewards": R})
    assert edited["policy"][4] == "left"
    assert edited["R"][5][1] == 0


def test_gamma_and_slip_replan():
    slow = api.plan({"model": "robot-line", "gamma": 0.5})
    assert slow["gamma"] == 0.5 and slow["V"][1] < api.plan({"model": "robot-line"})["V"][1]
    sure = api.plan({"model": "robot-line", "slip": 0.0})
    assert sure["slip"] == 0.0
    # no slips: from 4 the robot goes right (100) to 5 and back left (0), 100 every second step
    assert sure["V"][5] == pytest.approx(100 / (1 - 0.9**2))


@pytest.mark.parametrize(
    "body, field",
    [
        ({}, "model"),
        ({"model": "nope"}, "model"),
        ({"model": 3}, "model"),
        ({"model": "robot-line", "gamma": 1.5}, "gamma"),
        ({"model": "robot-line", "gamma": "x"}, "gamma"),
        ({"model": "robot-line", "slip": -0.1}, "slip"),
        ({"model": "gambler", "slip": 0.1}, "slip"),
        ({"model": "robot-line", "method": "magic"}, "method"),
        ({"model": "robot-line", "method": "policy_iteration", "record": True}, "record"),
        ({"model": "robot-line", "rewards": [[0, 0]]}, "rewards"),
        ({"model": "robot-line", "rewards": [[0, "a"]] * 7}, "rewards"),
        ({"model": "robot-line", "colour": "red"}, "colour"),
        ({"model": "models/evil.npz"}, "model"),
        ({"model": "random:5000x5x2"}, "model"),
    ],
)
def test_bad_plan_requests_name_the_field(body, field):
    with pytest.raises(api.RequestError) as info:
        api.plan(body)
    assert info.value.field == field


def test_policy_iteration_agrees_with_value_iteration():
    vi = api.plan({"model": "gridworld-5x5"})
    pi = api.plan({"model": "gridworld-5x5", "method": "policy_iteration"})
    np.testing.assert_allclose(vi["V"], pi["V"], atol=1e-5)
    # Sutton & Barto Figure 3.5: v*(A) = 24.4
    assert round(pi["V"][1], 1) == 24.4
    assert pi["layout"]["kind"] == "grid" and pi["layout"]["marks"][1] == "A"


def test_q_learning_frames_follow_the_lectures_update_with_alpha_1():
    """Each frame (one per step) changes one Q(s, a) to R(s, a) + 0.9 max Q(s', .) of the frame before."""
    out = api.learn(
        {"model": "robot-line", "alpha": 1, "epsilon": 1, "steps": 200, "frames": 200, "slip": 0, "seed": 1}
    )
    frames = out["frames"]
    assert [f["step"] for f in frames] == list(range(1, 201))
    R = np.array(out["R"])
    prev_Q, prev_N = np.zeros((7, 2)), np.zeros((7, 2), dtype=int)
    for f in frames:
        Q, N = np.array(f["Q"]), np.array(f["visits"])
        (s,), (a,) = np.nonzero(N - prev_N)  # exactly one pair visited per step
        s_next = min(s + 1, 6) if a == 1 else max(s - 1, 0)  # no slips: the move is obeyed
        assert Q[s, a] == pytest.approx(R[s, a] + 0.9 * prev_Q[s_next].max())
        others = np.ones((7, 2), dtype=bool)
        others[s, a] = False
        assert np.array_equal(Q[others], prev_Q[others])
        prev_Q, prev_N = Q, N
    assert sum(map(sum, frames[-1]["visits"])) == 200


def test_learn_frames_are_evenly_spaced_and_reproducible():
    body = {"model": "FrozenLake-v1", "steps": 2000, "frames": 4, "seed": 3, "alpha": "count:0.8"}
    a, b = api.learn(body), api.learn(body)
    assert [f["step"] for f in a["frames"]] == [500, 1000, 1500, 2000]
    assert a == b
    assert a["frames"][-1]["q_error"] is not None and a["Q_star"] is not None


def test_learning_at_gamma_1_without_an_end_has_no_q_star_but_runs():
    out = api.learn({"model": "robot-line", "gamma": 1, "steps": 100, "frames": 2})
    assert out["Q_star"] is None and out["frames"][-1]["q_error"] is None
    assert sum(map(sum, out["frames"][-1]["visits"])) == 100
    lake = api.learn({"model": "FrozenLake-v1", "gamma": 1, "steps": 100, "frames": 2})
    assert lake["Q_star"] is not None  # the lake's holes and goal end every episode


@pytest.mark.parametrize(
    "body, field",
    [
        ({"model": "robot-line", "algorithm": "td"}, "algorithm"),
        ({"model": "robot-line", "alpha": 2}, "alpha"),
        ({"model": "robot-line", "epsilon": "linear:1"}, "epsilon"),
        ({"model": "robot-line", "steps": 0}, "steps"),
        ({"model": "robot-line", "steps": 10, "frames": 20}, "frames"),
        ({"model": "robot-line", "seed": -1}, "seed"),
    ],
)
def test_bad_learn_requests_name_the_field(body, field):
    with pytest.raises(api.RequestError) as info:
        api.learn(body)
    assert info.value.field == field


def test_bandit_curves_show_exploration_paying_off():
    """Sutton & Barto Figure 2.2: on the testbed, eps = 0.1 beats greedy in % optimal action."""
    out = api.bandit({"policies": ["greedy", "eps:0.1"], "runs": 300, "steps": 1000, "seed": 0})
    curves = {c["policy"]: c for c in out["curves"]}
    late = slice(-200, None)
    greedy, eps = (np.mean(curves[p]["optimal_percent"][late]) for p in ("greedy", "eps:0.1"))
    assert eps > greedy + 20
    assert len(out["step"]) == 1000 and out["window"] == 1
    long = api.bandit({"policies": ["ucb:2"], "runs": 10, "steps": 5000})
    assert len(long["step"]) == 1000 and long["window"] == 5


@pytest.mark.parametrize(
    "body, field",
    [
        ({"problem": "casino"}, "problem"),
        ({"problem": "bernoulli"}, "means"),
        ({"problem": "bernoulli", "means": [0.5, 1.5]}, "means"),
        ({"problem": "bernoulli", "means": "0.5,0.6"}, "means"),
        ({"policies": ["eps:2"]}, "policies"),
        ({"policies": []}, "policies"),
        ({"runs": 10_000, "steps": 100_000}, "runs"),
    ],
)
def test_bad_bandit_requests_name_the_field(body, field):
    with pytest.raises(api.RequestError) as info:
        api.bandit(body)
    assert info.value.field == field


def test_rewards_that_overflow_are_a_request_error_not_a_false_certificate():
    with pytest.raises(api.RequestError, match=r"bounds the values by .* past 1e\+150") as info:
        api.plan({"model": "robot-line", "rewards": [[1e308, 1e308]] * 7})
    assert info.value.field == "rewards"


def test_refused_models_are_never_built_or_cached():
    api._load.cache_clear()
    for name in ("random:1000000x4x10", "slow-grid:100000"):
        with pytest.raises(api.RequestError, match="at most 20,000 pairs"):
            api.plan({"model": name})
    assert api._load.cache_info().currsize == 0
    api.plan({"model": "robot-line"})
    assert api._load.cache_info().currsize == 1


def test_cost_estimates_grow_with_what_the_request_asks():
    small, big = costs.Size(7, 2, 14), costs.Size(5000, 4, 20_000_000)
    # the bound of an iterative plan is its iteration limit's cost: within the budget by construction
    assert (
        costs.plan_cost(small, "vi", False)[0].seconds
        <= costs.WORK_BUDGET_S
        < costs.plan_cost(big, "lp", False)[0].seconds
    )
    cheap = costs.bandit_cost(10, 200, 1000, ["greedy"])
    assert (
        cheap.seconds
        < costs.bandit_cost(1000, 200, 1000, ["greedy"]).seconds
        < costs.bandit_cost(1000, 200, 1000, ["klucb"]).seconds
    )
    assert (
        costs.learn_cost(small, 1000, 10, True).seconds < costs.learn_cost(small, 100_000, 10, True).seconds
    )
    # an iterative planner's limit is what the budget pays for
    cost, limit = costs.plan_cost(costs.Size(4900, 4, 39_200), "vi", False)
    assert limit < costs.MAX_ITERATIONS and cost.seconds <= costs.WORK_BUDGET_S * 1.01
