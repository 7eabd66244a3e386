"""``bellkit ope`` on bandit logs, transition files and Minari datasets; ``collect --to minari:``."""

import json

import numpy as np
import pytest

import bellkit as bk
from bellkit import ope


@pytest.fixture
def bandit_files(tmp_path):
    data = ope.synthetic_logged_data(3000, 5, 3, beta=-1.0, seed=0)
    data.save(tmp_path / "log.npz")
    pi = ope.synthetic.softmax(3 * data.expected_reward)
    np.save(tmp_path / "pi.npy", pi)
    return tmp_path, data, pi


def test_bandit_log_json_matches_the_library(cli, bandit_files):
    tmp, data, pi = bandit_files
    code, out, err = cli(
        "ope",
        str(tmp / "log.npz"),
        "--policy",
        str(tmp / "pi.npy"),
        "--estimators",
        "dm,ipw:100,dros",
        "--format",
        "json",
    )
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["kind"] == "bandit" and list(doc["estimates"]) == ["dm", "ipw:100", "dros"]
    lib = ope.evaluate(data, pi, ["dm", "ipw:100", "dros"], seed=0)
    for k, e in lib.items():
        assert doc["estimates"][k]["value"] == e.value and doc["estimates"][k]["low"] == e.low
    assert doc["estimates"]["dros"]["used"] == f"dros:{lib['dros'].parameter:g}"
    code, out, _ = cli("ope", str(tmp / "log.npz"), "--policy", "uniform")
    assert code == 0 and "switch-dr" in out and "bipw" in out


def test_confidence_and_resamples_reach_the_estimates(cli, bandit_files, monkeypatch):
    tmp, data, pi = bandit_files
    monkeypatch.chdir(tmp)
    code, out, err = cli(
        "ope", "log.npz", "--policy", "pi.npy", "--estimators", "ipw", "--interval", "bootstrap",
        "--bootstrap", "50", "--confidence", "0.5", "--format", "json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    lib = ope.evaluate(data, pi, ["ipw"], interval="bootstrap", n_bootstrap=50, confidence=0.5, seed=0)
    assert doc["confidence"] == 0.5 and doc["estimates"]["ipw"]["low"] == lib["ipw"].low


def test_episodes_from_collect_and_a_solution(cli, tmp_path):
    code, _, _ = cli("solve", "robot-line", "--out", str(tmp_path / "sol.npz"))
    assert code == 0
    mdp = bk.examples.robot_line()
    mu = np.full((7, 2), 0.5)
    data = ope.sample_episodes(mdp, mu, 200, 20, seed=0)
    data.save(tmp_path / "d.parquet")
    np.save(tmp_path / "mu.npy", mu)
    code, out, _ = cli(
        "ope",
        str(tmp_path / "d.parquet"),
        "--policy",
        str(tmp_path / "sol.npz"),
        "--horizon",
        "20",
        "--format",
        "json",
    )
    doc = json.loads(out)
    lib = ope.evaluate(data, bk.value_iteration(mdp).policy, None, 0.9, horizon=20)
    assert code == 0 and doc["kind"] == "mdp" and doc["estimates"]["dr"]["value"] == lib["dr"].value
    code, out2, _ = cli(
        "ope",
        str(tmp_path / "d.parquet"),
        "--policy",
        str(tmp_path / "sol.npz"),
        "--behavior",
        str(tmp_path / "mu.npy"),
        "--horizon",
        "20",
        "--format",
        "json",
    )
    assert code == 0 and json.loads(out2)["estimates"] == doc["estimates"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policy", "pi.txt"], "give 'uniform' or a .npy array"),
        (["--policy", "missing.npy"], "missing.npy: no such .npy file"),
        (["--policy", "pi.npy", "--estimators", "dm,,ipw"], "has an empty entry"),
        (["--policy", "pi.npy", "--estimators", "dr:x"], "invalid OPE estimator 'dr:x'"),
        (["--policy", "pi.npy", "--behavior", "pi.npy"], "--behavior is for episodes"),
        (["--policy", "pi.npy", "--actions", "9"], "--actions 9 but the log has 5 actions"),
        (["--policy", "bad.npy"], "action_dist row 0 is not a probability"),
        (["--policy", "pi.npy", "--confidence", "nan"], "--confidence must be a number, got nan"),
        (["--policy", "pi.npy", "--confidence", "1"], "--confidence must be in (0, 1), got 1.0"),
        (["--policy", "pi.npy", "--bootstrap", "-1"], "--bootstrap must be a non-negative integer"),
        (["--policy", "pi.npy", "--interval", "bootstrap", "--bootstrap", "0"], "needs n_bootstrap >= 1"),
        (
            ["--policy", "pi.npy", "--interval", "bootstrap", "--bootstrap", str(10**12)],
            "bootstrap resamples needs",
        ),
    ],
)
def test_bandit_errors_are_one_line(cli, bandit_files, args, message, monkeypatch):
    tmp, _, _ = bandit_files
    np.save(tmp / "bad.npy", np.full((3000, 5), 0.5))
    (tmp / "pi.txt").write_text("x")
    monkeypatch.chdir(tmp)
    code, out, err = cli("ope", "log.npz", *args)
    assert code == 2 and out == "" and message in err and err.count("\n") == 1


def test_episode_errors_are_one_line(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bk.collect(bk.examples.robot_line(), lambda s, rng: 0, 50, seed=0).save("nop.npz")
    code, _, err = cli("ope", "nop.npz", "--policy", "uniform", "--states", "7", "--actions", "2")
    assert code == 2 and "propensity column" in err
    code, _, err = cli("ope", "nop.npz", "--policy", "uniform")
    assert code == 2 and "uniform needs --states and --actions" in err
    code, _, err = cli(
        "ope", "nop.npz", "--policy", "uniform", "--states", "7", "--actions", "2", "--folds", "3"
    )
    assert code == 2 and "--folds is for bandit logs" in err
    code, _, err = cli("ope", "absent.npz", "--policy", "uniform")
    assert code == 2 and err.count("\n") == 1


def test_collect_to_minari_then_ope(cli, tmp_path, monkeypatch):
    pytest.importorskip("minari", reason="Minari (the offline extra) is not installed")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    code, out, err = cli("collect", "FrozenLake-v1", "--steps", "3000", "--to", "minari:bk/fl-random-v0")
    assert code == 0 and "minari:bk/fl-random-v0" in out and "Warning" not in err
    direct = bk.collect("FrozenLake-v1", "random", 3000, seed=0)
    back = bk.Transitions.from_minari("bk/fl-random-v0")
    for col in ("s", "a", "r", "s_next", "terminated", "truncated", "propensity"):
        assert np.array_equal(getattr(back, col), getattr(direct, col)), col
    code, out, _ = cli(
        "ope", "minari:bk/fl-random-v0", "--policy", "uniform", "--states", "16", "--actions", "4"
    )
    assert code == 0 and "pdis" in out
    code, _, err = cli("collect", "FrozenLake-v1", "--steps", "3", "--to", "minari:bk/fl-random-v0")
    assert code == 2 and "exists already" in err
    code, _, err = cli("collect", "FrozenLake-v1", "--steps", "3", "--to", "parquet:x")
    assert code == 2 and "write minari:ID" in err
    code, _, err = cli("collect", "FrozenLake-v1", "--steps", "3")
    assert code == 2 and "give one of --out" in err


def test_true_model_gives_each_error(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cli("solve", "FrozenLake-v1", "--out", "sol.npz")
    cli(
        "collect",
        "FrozenLake-v1",
        "--policy",
        "sol.npz",
        "--epsilon",
        "0.3",
        "--out",
        "fl.npz",
        "--steps",
        "5000",
    )
    code, out, _ = cli(
        "ope",
        "fl.npz",
        "--policy",
        "sol.npz",
        "--horizon",
        "100",
        "--true",
        "FrozenLake-v1",
        "--format",
        "json",
    )
    doc = json.loads(out)
    assert code == 0 and list(doc["estimates"]) == list(ope.mdp.DEFAULT_ESTIMATORS)
    pi = np.load("sol.npz")["policy"]
    assert doc["truth"] == ope.true_value(bk.FiniteMDP.from_gymnasium("FrozenLake-v1", gamma=0.9), pi, 100)
    code, out, _ = cli("ope", "fl.npz", "--policy", "sol.npz", "--horizon", "100", "--true", "FrozenLake-v1")
    assert code == 0 and "exact value" in out and "error" in out
    code, _, err = cli("ope", "fl.npz", "--policy", "sol.npz", "--true", "robot-line")
    assert code == 2 and "--true robot-line has 7 states" in err


def test_collect_to_minari_keeps_the_env_options_and_checks_the_id_first(cli, tmp_path, monkeypatch):
    minari = pytest.importorskip("minari", reason="Minari (the offline extra) is not installed")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    args = ["--gym-kwargs", "is_slippery=false", "--steps", "200", "--to", "minari:bk/fl-det-v0"]
    code, _, _ = cli("collect", "FrozenLake-v1", *args)
    assert code == 0
    assert minari.load_dataset("bk/fl-det-v0").spec.env_spec.kwargs["is_slippery"] is False
    code, _, _ = cli("collect", "robot-line", "--steps", "100", "--to", "minari:bk/robot-v0")
    assert code == 0 and len(bk.Transitions.from_minari("bk/robot-v0")) == 100
    # a taken or malformed id is refused before a billion steps are collected
    for bad in ("minari:bk/fl-det-v0", "minari:../out-v0"):
        code, _, err = cli("collect", "FrozenLake-v1", "--steps", str(10**9), "--to", bad)
        assert code == 2 and ("exists already" in err or "NAME-vVERSION" in err)
