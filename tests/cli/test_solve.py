import json
import subprocess
import sys

import numpy as np
import pytest

import bellkit as bk


def test_robot_line_prints_the_lecture_tables(cli):
    code, out, _ = cli("solve", "robot-line")
    assert code == 0
    for expected in [
        "Q^1",
        "Q^2",
        "Q^3",
        "0.009",
        "0.891",
        "89.1",
        "276.38",
        "277.73",
        "471.16",
        "306.75",
        "524.04",
        "424.52",
        "470.73",
        "errata",
    ]:
        assert expected in out, expected
    pi_row = next(line for line in out.splitlines() if line.strip().startswith("pi*"))
    assert pi_row.count("right") == 6 and pi_row.count("left") == 1
    assert pi_row.rstrip().endswith("left")


def test_json_output_is_complete(cli):
    code, out, _ = cli("solve", "robot-line", "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["converged"] and data["states"] == [str(s) for s in range(-1, 6)]
    assert data["policy"] == ["right"] * 6 + ["left"]
    np.testing.assert_allclose(np.array(data["iterates"][2])[:, 0], [0.009, 1, 0.891, 0, 0.9, 0, 89.1])
    assert round(data["Q"][0][1], 2) == 306.75


@pytest.mark.parametrize("method", ["vi", "gs", "pi", "ipi", "mpi", "lp"])
def test_every_method_solves_gridworld(cli, method):
    code, out, _ = cli("solve", "gridworld-5x5", "--method", method, "--format", "json")
    assert code == 0
    V = np.array(json.loads(out)["V"])
    assert V[1] == pytest.approx(24.4, abs=0.05)


def test_gymnasium_id_npz_and_random(cli, tmp_path):
    code, out, _ = cli(
        "solve",
        "FrozenLake-v1",
        "--gym-kwargs",
        "map_name=8x8,is_slippery=false",
        "--gamma",
        "0.9",
        "--format",
        "json",
    )
    assert code == 0 and json.loads(out)["n_states"] == 64
    path = tmp_path / "m.npz"
    bk.examples.gambler(goal=20).save(path)
    code, out, _ = cli("solve", str(path), "--method", "pi", "--format", "json")
    assert code == 0 and json.loads(out)["n_states"] == 21
    code, out, _ = cli("solve", "random:200x3x4", "--seed", "1", "--format", "json")
    assert code == 0 and json.loads(out)["n_actions"] == 3


def test_plot_and_out_files(cli, tmp_path):
    for name in ("robot-line", "gridworld-5x5", "FrozenLake-v1"):
        png = tmp_path / f"{name}.png"
        code, _, _ = cli("solve", name, "--plot", str(png), "--out", str(tmp_path / "sol.npz"))
        assert code == 0 and png.stat().st_size > 5000
    with np.load(tmp_path / "sol.npz", allow_pickle=False) as f:
        assert f["Q"].shape == (16, 4)


def test_unknown_name_lists_known_ones(cli):
    code, _, err = cli("solve", "robot-lime")
    assert code == 2
    assert "unknown MDP 'robot-lime'" in err and "robot-line" in err and "gridworld-5x5" in err


def test_bad_values_are_reported(cli):
    code, _, err = cli("solve", "robot-line", "--gamma", "1.5")
    assert code == 2 and "gamma must be in [0, 1], got 1.5" in err
    code, _, err = cli("solve", "robot-line", "--tol", "-1")
    assert code == 2 and "tol must be a positive number" in err
    code, _, err = cli("solve", "robot-line", "--gamma", "1")
    assert code == 2 and "not finite" in err


def test_iteration_limit_exit_code(cli):
    code, _, err = cli("solve", "robot-line", "--iterations", "3")
    assert code == 1 and "iteration limit" in err


def test_help_lists_options():
    out = subprocess.run(
        [sys.executable, "-m", "bellkit.cli.main", "solve", "--help"], capture_output=True, text=True
    )
    assert out.returncode == 0
    for opt in ("--method", "--gamma", "--tol", "--iterations", "--format", "--plot", "--seed"):
        assert opt in out.stdout


def test_average_reward_criterion(cli):
    code, out, _ = cli(
        "solve", "mdptoolbox-small", "--criterion", "average", "--format", "json", "--tol", "1e-9"
    )
    data = json.loads(out)
    assert code == 0 and data["method"] == "relative_value_iteration" and data["criterion"] == "average"
    assert abs(data["gain"] - 35 / 9) <= data["gain_bound"] <= 1e-9 and data["policy_index"] == [1, 0]
    code, out, _ = cli("solve", "mdptoolbox-small", "--method", "pi", "--criterion", "average")
    assert code == 0 and "gain (average reward per step) = 3.88889" in out and "h (bias)" in out
    code, _, err = cli("solve", "mdptoolbox-small", "--method", "mpi", "--criterion", "average")
    assert code == 2 and "--method mpi does not solve --criterion average; methods that do: pi, rvi" in err
    assert len(err.strip().splitlines()) == 1


def test_slow_grid_by_name(cli):
    code, out, _ = cli("solve", "slow-grid:12", "--method", "pi", "--gamma", "0.9999", "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["n_states"] == 144 and data["V"][-1] == 0.0
    code, _, err = cli("solve", "slow-grid:1")
    assert code == 2 and "expected the grid side N, an integer >= 2, got '1'" in err


def test_backend_ray_only_for_value_iteration(cli):
    code, _, err = cli("solve", "random:200x3x5", "--method", "pi", "--backend", "ray")
    assert code == 2 and "method 'pi' runs in this process only; ['backend'] apply to: vi" in err


@pytest.mark.ray
@pytest.mark.xdist_group("ray")
@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_backend_ray_solves_like_the_local_sweep(cli):
    pytest.importorskip("ray", reason="the Ray backend needs Ray: pip install 'bellkit[ray]'")
    args = ("solve", "random:3000x3x5", "--seed", "4", "--format", "json", "--tol", "1e-9")
    code, out, _ = cli(*args, "--backend", "ray", "--workers", "2")
    assert code == 0
    on_ray = json.loads(out)
    code, out, _ = cli(*args)
    local = json.loads(out)
    assert on_ray["policy_index"] == local["policy_index"] and on_ray["iterations"] == local["iterations"]
    np.testing.assert_allclose(on_ray["V"], local["V"], atol=1e-9)
