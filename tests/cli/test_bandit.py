import json


def test_testbed_table_and_plot(cli, tmp_path):
    png = tmp_path / "b.png"
    code, out, _ = cli(
        "bandit",
        "testbed",
        "--policies",
        "eps:0.1,ucb:2,grad:0.1",
        "--runs",
        "200",
        "--steps",
        "300",
        "--plot",
        str(png),
    )
    assert code == 0 and "ucb:2" in out and "% optimal" in out
    assert png.stat().st_size > 10000


def test_bernoulli_json_with_lai_robbins(cli):
    code, out, _ = cli(
        "bandit",
        "bernoulli",
        "0.5,0.6",
        "--policies",
        "klucb,ts",
        "--runs",
        "50",
        "--steps",
        "500",
        "--format",
        "json",
    )
    data = json.loads(out)
    assert code == 0 and data["lai_robbins_constant"] > 0 and set(data["policies"]) == {"klucb", "ts"}


def test_bandit_errors(cli):
    code, _, err = cli("bandit", "bernoulli", "--policies", "ts")
    assert code == 2 and "needs arm means" in err
    code, _, err = cli("bandit", "bernoulli", "0.5,1.7")
    assert code == 2 and "arm 1 has mean 1.7" in err
    code, _, err = cli("bandit", "testbed", "--policies", "magic")
    assert code == 2 and "unknown bandit policy 'magic'" in err


def test_digits_command(cli):
    code, out, _ = cli("bandit", "digits", "--policy", "linucb:0.5,full", "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["rounds"] == 1797
    assert (
        data["policies"]["full"]["cumulative accuracy"]
        > data["policies"]["linucb:0.5"]["cumulative accuracy"]
        > 0.8
    )
    code, _, err = cli("bandit", "digits", "--policy", "bogus")
    assert code == 2 and "unknown contextual policy 'bogus'" in err
