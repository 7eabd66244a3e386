import json

import numpy as np

import bellkit as bk


def test_collect_then_estimate_then_compare(cli, tmp_path):
    data = tmp_path / "fl.parquet"
    code, out, _ = cli("collect", "FrozenLake-v1", "--steps", "30000", "--out", str(data), "--seed", "1")
    assert code == 0 and "30,000 transitions" in out
    code, out, _ = cli(
        "estimate",
        str(data),
        "--states",
        "16",
        "--actions",
        "4",
        "--gamma",
        "0.99",
        "--true",
        "FrozenLake-v1",
        "--format",
        "json",
    )
    report = json.loads(out)
    assert (
        code == 0
        and report["transitions"] == 30000
        and report["terminal states inferred"] == [5, 7, 11, 12, 15]
    )
    assert (
        report["true: value of planned policy from the start"]
        <= report["true: optimal value from the start"] + 1e-12
    )
    code, out, _ = cli("estimate", str(data), "--states", "16", "--actions", "4", "--solve")
    assert code == 0 and "pi* (estimated)" in out


def test_collect_with_a_saved_policy(cli, tmp_path):
    sol = tmp_path / "sol.npz"
    assert cli("solve", "robot-line", "--out", str(sol))[0] == 0
    data = tmp_path / "r.npz"
    assert cli("collect", "robot-line", "--policy", str(sol), "--steps", "200", "--out", str(data))[0] == 0
    d = bk.Transitions.load(data)
    assert (d.a == np.array(bk.value_iteration(bk.examples.robot_line()).policy)[d.s]).all()
    model = tmp_path / "m.npz"
    code, _, _ = cli("estimate", str(data), "--states", "7", "--actions", "2", "--save", str(model))
    assert code == 0 and bk.FiniteMDP.load(model).n_states == 7


def test_estimate_errors(cli, tmp_path):
    data = tmp_path / "d.npz"
    bk.collect(bk.examples.robot_line(), "random", 100, seed=0).save(data)
    code, _, err = cli("estimate", str(data), "--states", "3", "--actions", "2")
    assert code == 2 and "is out of range 0..2" in err
    code, _, err = cli("estimate", str(data), "--states", "7", "--actions", "2", "--true", "gridworld-4x4")
    assert code == 2 and "--true model has 16 states" in err
    code, _, err = cli("collect", "robot-line", "--policy", str(data), "--out", str(tmp_path / "x.npz"))
    assert code == 2 and "not a bellkit.QTable or bellkit.Solution file" in err


def test_explore_small(cli, tmp_path):
    png = tmp_path / "e.png"
    code, out, _ = cli(
        "explore", "robot-line", "--steps", "1000", "--seeds", "3", "--plot", str(png), "--format", "json"
    )
    data = json.loads(out)["robot-line"]
    assert code == 0 and set(data["agents"]) == {"ce:0.1:1", "rmax:20", "q-learning:0.1:0.1"}
    rmax = data["agents"]["rmax:20"]["steps to optimal"]
    assert rmax["reached"] == 3 and rmax["median"] <= 500 and len(rmax["runs"]) == 3
    assert data["agents"]["q-learning:0.1:0.1"]["steps to optimal"]["runs"] == [None] * 3  # never
    code, out, _ = cli(
        "explore", "robot-line", "--steps", "600", "--seeds", "2", "--agents", "rmax:1000", "--format", "json"
    )
    never = json.loads(out)["robot-line"]["agents"]["rmax:1000"]["steps to optimal"]
    assert never["reached"] == 0  # it never knows enough to stop exploring
    assert png.stat().st_size > 5000
