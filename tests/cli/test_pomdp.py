"""``bellkit pomdp solve|simulate``: the library's numbers, strict JSON, one-line errors."""

import json

from bellkit import pomdp


def test_solve_json_is_the_librarys_policy(cli):
    code, out, err = cli("pomdp", "solve", "tiger", "--tol", "1e-9", "--format", "json", "--no-progress")
    assert code == 0 and err == ""
    doc = json.loads(out)
    lib = pomdp.incremental_pruning(pomdp.tiger(), tol=1e-9)
    assert doc["lower"] == lib.lower and doc["upper"] == lib.upper and len(doc["vectors"]) == 9
    assert doc["actions"].count("listen") == 7 and doc["converged"] is True
    code, out, _ = cli("pomdp", "solve", "tiger", "--method", "fib", "--format", "json")
    assert code == 0 and json.loads(out)["lower"] is None  # FIB proves no lower bound: null, not -Infinity


def test_solve_prints_its_log_on_stderr_and_the_table_on_stdout(cli):
    code, out, err = cli("pomdp", "solve", "baby", "--progress")
    assert code == 0
    assert "iter" in err.splitlines()[0] and "gap" in err.splitlines()[0]
    assert "-16.3055" in out and "bounds on V*(b0)" in out


def test_a_saved_policy_is_simulated(cli, tmp_path):
    path = tmp_path / "policy.npz"
    assert cli("pomdp", "solve", "tiger", "--gamma", "0.75", "--out", str(path))[0] == 0
    saved = pomdp.AlphaVectorPolicy.load(path)
    assert saved.n_vectors == 9 and abs(saved.lower - 1.933439) < 1e-5
    code, out, _ = cli(
        "pomdp", "simulate", "tiger", "--gamma", "0.75", "--policy", str(path), "--episodes", "500",
        "--format", "json",
    )  # fmt: skip
    doc = json.loads(out)
    assert code == 0 and doc["interval"][0] <= doc["mean return"] <= doc["interval"][1]
    again = json.loads(cli("pomdp", "simulate", "tiger", "--gamma", "0.75", "--policy", str(path),
                           "--episodes", "500", "--format", "json")[1])  # fmt: skip
    assert again["mean return"] == doc["mean return"]  # same seed, same numbers


def test_user_errors_are_one_line_with_exit_2(cli, tmp_path):
    policy = tmp_path / "p.npz"
    pomdp.blind(pomdp.tiger()).save(policy)
    for argv, words in [
        (("pomdp", "solve", "nosuch"), "unknown POMDP 'nosuch'"),
        (("pomdp", "solve", "tiger", "--tol", "0"), "--tol must be a positive number"),
        (("pomdp", "solve", "tiger", "--gamma", "1"), "needs gamma < 1"),
        (("pomdp", "solve", "tiger", "--out", str(tmp_path)), "is a directory"),
        (("pomdp", "solve", "rock-sample:zmdp-3-3"), "NAME must be one of zmdp-4-4"),
        (
            ("pomdp", "simulate", "baby", "--policy", str(policy)),
            "has vectors over 2 states and actions up to 2",
        ),
    ]:
        code, out, err = cli(*argv)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and words in err, (argv, err)


def test_named_benchmark_models_and_pbvis_seed(cli):
    args = ("pomdp", "solve", "rock-sample:zmdp-4-4", "--method", "pbvi", "--seed", "3", "--format", "json")
    code, out, _ = cli(*args)
    doc = json.loads(out)
    lib = pomdp.point_based(pomdp.rock_sample("zmdp-4-4"), seed=3)
    assert code == 0 and doc["seed"] == 3 and doc["lower"] == lib.lower and doc["lower"] > 12
    assert json.loads(cli(*args)[1])["vectors"] == doc["vectors"]  # same seed, same vectors
    code, out, _ = cli("pomdp", "solve", "4x3", "--method", "qmdp", "--format", "json")
    assert code == 0 and json.loads(out)["upper"] == pomdp.qmdp(pomdp.four_by_three()).upper
