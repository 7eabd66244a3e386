import json

import pytest


def test_explore_agents_table_and_plot(cli, tmp_path):
    plot = tmp_path / "regret.png"
    code, out, err = cli(
        "explore", "riverswim", "--agents", "mbie,rmax:16,q-learning:0.1", "--steps", "1000",
        "--seeds", "5", "--plot", str(plot), "--no-progress",
    )  # fmt: skip
    assert code == 0, err
    for text in ("ceiling (exact)", "mbie:0.05:0.1", "rmax:16", "q-learning:0.1:0.1", "of ceiling", "regret"):
        assert text in out
    assert plot.stat().st_size > 10_000


def test_explore_agents_json_is_strict_and_complete(cli):
    code, out, _ = cli(
        "explore", "riverswim-osband", "deep-sea:5", "--agents", "psrl,ucbvi", "--steps", "400",
        "--seeds", "3", "--format", "json",
    )  # fmt: skip
    assert code == 0
    report = json.loads(out)
    assert set(report) == {"riverswim-osband", "deep-sea:5"}
    osb = report["riverswim-osband"]
    assert osb["horizon"] == 20 and osb["steps"] == 400 and report["deep-sea:5"]["horizon"] == 5
    row = osb["agents"]["ucbvi:bernstein:1"]
    assert row["seeds"] == 3 and 0 <= row["fraction of ceiling"] <= 1.0 + 1e-9
    assert row["ceiling"] == pytest.approx(osb["ceiling"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agents", "e3"], "unknown exploration agent 'e3'"),
        (["--agents", "mbie:0"], "delta must be in (0, 1)"),
        (["--agents", "ucbvi"], "ucbvi is episodic: give --horizon H"),
        (["--agents", ","], "at least one agent"),
        (["--agents", "psrl", "--horizon", "0"], "--horizon must be"),
        (["--agents", "psrl", "--m", "5"], "--m was retired in 0.2.0; give it in the agent's spec (rmax:M)"),
        (["--epsilon", "0.2"], "--epsilon was retired in 0.2.0"),
        (["--agents", "psrl", "--seeds", "10000000", "--steps", "100000000"], "at most 1,000,000"),
        (["--agents", "psrl", "--seeds", "1000000", "--steps", "100000000"], "needs about"),
    ],
)
def test_explore_agents_user_errors_are_one_line(cli, args, message):
    code, out, err = cli("explore", "riverswim", "--steps", "50", "--seeds", "1", *args)
    assert code == 2 and out == ""
    assert message in err and len(err.strip().splitlines()) == 1
