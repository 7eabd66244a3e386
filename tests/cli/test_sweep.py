import json
import shutil
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "sweeps"

SMALL = """
name = "tiny"
algorithm = "q_learning"
env = "robot-line"
seeds = 3
metric = "greedy_value"

[fixed]
steps = 2000

[grid]
alpha = ["0.5", "1.0"]
"""


def test_sweep_table_resume_export_and_plots(cli, tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text(SMALL)
    code, out, err = cli(
        "sweep", str(spec), "--workers", "1", "--no-progress", "--plot", str(tmp_path / "plots")
    )
    assert code == 0, err
    assert "alpha=0.5" in out and "alpha=1.0" in out and "6 runs" in out
    assert (tmp_path / "tiny.sqlite").exists()
    assert (tmp_path / "plots" / "iqm.png").exists() and (
        tmp_path / "plots" / "curve-greedy_value.png"
    ).exists()
    code, _, err = cli("sweep", str(spec), "--workers", "1", "--no-progress")
    assert code == 2 and "already has 6 runs" in err and "--resume" in err
    code, out, err = cli(
        "sweep",
        str(spec),
        "--resume",
        "--no-progress",
        "--format",
        "json",
        "--export",
        str(tmp_path / "runs.csv"),
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["ran"] == 0 and report["runs"] == 6 and report["metric"] == "greedy_value"
    assert [c["ok"] for c in report["configs"]] == [3, 3]
    assert (tmp_path / "runs.csv").read_text().count("\n") == 7


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("algorithm = 'q_learning'\nenv = 'robot-line'\n", "missing 'grid'"),
        (
            "algorithm = 'q_learning'\nenv = 'robot-line'\ncolour = 1\n[grid]\nalpha=[1]\n",
            "unknown key(s) colour",
        ),
        ("algorithm = 'nope'\nenv = 'robot-line'\n[grid]\nalpha=[1]\n", "unknown algorithm 'nope'"),
        ("this is = not toml [", "not valid TOML"),
        (
            "algorithm = 'q_learning'\nenv = 'robot-line'\n[grid]\nbogus=[1]\n",
            "unknown tabular option(s) bogus",
        ),
    ],
)
def test_bad_sweep_files(cli, tmp_path, text, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    code, _, err = cli("sweep", str(spec), "--workers", "1", "--no-progress")
    assert code in (1, 2)
    if code == 2:
        assert message in err
    else:  # the runs themselves failed: recorded with the reason, exit status 1
        from bellkit.experiments import ResultStore

        with ResultStore(tmp_path / "bad.sqlite") as store:
            assert all(message in r.error for r in store.records())


@pytest.mark.parametrize(
    "name", ["frozenlake-q-learning", "testbed-policies", "planning-gamma", "cartpole-dqn"]
)
def test_example_sweep_files_parse_and_run_small(cli, tmp_path, name):
    import tomllib

    text = (EXAMPLES / f"{name}.toml").read_text()
    spec = tomllib.loads(text)
    # shrink the budgets so the example runs in seconds, keeping its grid and algorithm
    fixed = spec.get("fixed", {})
    small = {"steps": 1024 if spec["algorithm"] == "dqn" else 500, "runs": 20}
    lines = [line for line in text.splitlines() if not line.startswith(("seeds", "steps", "runs", "env ="))]
    env = "random:200x4x5" if spec["env"].startswith("random") else spec["env"]
    body = "\n".join(lines).replace(
        "[fixed]", "[fixed]\n" + "\n".join(f"{k} = {small[k]}" for k in small if k in fixed)
    )
    if spec["algorithm"] == "dqn":
        body = body.replace(
            "[fixed]",
            "[fixed]\nlearning_starts = 100\nbatch_size = 32\nbuffer_size = 2000\nhidden_sizes = [32]",
        )
    target = tmp_path / f"{name}.toml"
    target.write_text(f'seeds = 2\nenv = "{env}"\n' + body)
    shutil.copy(target, tmp_path / "copy.toml")
    code, out, err = cli("sweep", str(target), "--workers", "2", "--no-progress", "--format", "json")
    assert code == 0, err
    report = json.loads(out)
    assert report["failed"] == 0 and report["runs"] == 2 * len(report["configs"])
