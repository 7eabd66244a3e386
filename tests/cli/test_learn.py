import json

import numpy as np

from bellkit.tabular import load_q_table


def test_learn_table_plot_and_save(cli, tmp_path):
    png, npz = tmp_path / "lc.png", tmp_path / "q.npz"
    code, out, _ = cli(
        "learn",
        "q_learning",
        "FrozenLake-v1",
        "--steps",
        "20000",
        "--seeds",
        "4",
        "--alpha",
        "count:0.6",
        "--epsilon",
        "linear:1:0.1:10000",
        "--plot",
        str(png),
        "--save",
        str(npz),
    )
    assert code == 0
    assert "greedy policy value (exact)" in out and "||Q - Q*||_inf" in out and "95% interval" in out
    assert "greedy success probability (exact)" in out
    assert png.stat().st_size > 5000
    with np.load(npz, allow_pickle=False) as f:
        assert f["Q"].shape == (4, 16, 4) and str(f["format"]) == "bellkit.QTable"
        assert json.loads(str(f["config"]))["algorithm"] == "q_learning"
    table = load_q_table(npz)
    assert table.Q.shape == (4, 16, 4) and table.env == "FrozenLake-v1" and len(table.seeds) == 4
    np.testing.assert_array_equal(table.policy, table.Q.argmax(-1))


def test_learn_json_and_python_backend(cli, tmp_path):
    code, out, _ = cli(
        "learn",
        "sarsa",
        "FrozenLake-v1",
        "--steps",
        "3000",
        "--seeds",
        "2",
        "--backend",
        "python",
        "--format",
        "json",
        "--plot",
        str(tmp_path / "c.png"),
    )
    data = json.loads(out)
    assert code == 0 and data["backend"] == "python" and data["seeds"] == 2
    assert "success rate while learning (last 10%)" in data["summary"]  # the real env's 0/1 returns


def test_learn_other_algorithms_and_explorations(cli):
    for algo, eps in [("expected_sarsa", "softmax:0.5"), ("double_q", "ucb:1"), ("q", "exp:1:0.05:0.999")]:
        code, out, _ = cli(
            "learn",
            algo,
            "robot-line",
            "--steps",
            "2000",
            "--seeds",
            "2",
            "--epsilon",
            eps,
            "--format",
            "json",
        )
        assert code == 0 and json.loads(out)["summary"]


def test_learn_errors_name_the_bad_value(cli):
    code, _, err = cli("learn", "td0", "robot-line")
    assert code == 2 and "unknown algorithm 'td0'" in err and "q_learning" in err
    code, _, err = cli("learn", "q", "robot-line", "--epsilon", "fast")
    assert code == 2 and "unknown exploration 'fast'" in err
    code, _, err = cli("learn", "q", "robot-line", "--alpha", "big")
    assert code == 2 and "unknown step size 'big'" in err


def test_load_q_table_rejects_other_files(tmp_path):
    import pytest

    import bellkit as bk

    path = tmp_path / "m.npz"
    bk.examples.robot_line().save(path)
    with pytest.raises(ValueError, match="not a bellkit.QTable file"):
        load_q_table(path)
