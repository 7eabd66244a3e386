"""The older seam problems (issue 41, class 7), each closed at its root with a test."""

import argparse
import os
import subprocess
import sys

import numpy as np
import pytest

import bellkit as bk
from bellkit.cli.main import HelpFormatter, _parsers, build_parser


def _run(*args: str, tmp_path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bellkit", *args], capture_output=True, text=True, timeout=300, cwd=tmp_path,
        env={**os.environ, "COLUMNS": "100"},
    )  # fmt: skip


@pytest.mark.parametrize(
    "args",
    [
        ["learn", "q_learning", "robot-line", "--steps", "20000", "--seeds", "2"],
        ["bandit", "bernoulli", "0.5,0.6", "--steps", "200", "--runs", "10"],
        ["explore", "robot-line", "--seeds", "2", "--steps", "300"],
        ["collect", "robot-line", "--steps", "20000", "--out", "d.npz"],
    ],
    ids=lambda a: a[0],
)
def test_progress_asked_for_on_a_pipe_writes_plain_lines(args, tmp_path):
    out = _run(*args, "--progress", tmp_path=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines, "--progress printed nothing on a pipe"
    assert "\x1b[" not in out.stderr, "no terminal escapes in a pipe"
    quiet = _run(*args, tmp_path=tmp_path)
    assert quiet.stderr.strip() == "", "without --progress a pipe gets no progress"


def test_every_option_with_a_default_shows_it_and_every_command_says_what_it_does():
    parser = build_parser()
    missing, bare = [], []
    for p, _ in _parsers(parser):
        assert p.formatter_class is HelpFormatter
        text = p.format_help()
        if p is not parser and not p.description:
            bare.append(p.prog)
        for action in p._actions:
            has_default = action.default not in (None, False, argparse.SUPPRESS) and action.nargs != 0
            if action.option_strings and has_default:
                flag = action.option_strings[-1]
                options = text.split("\noptions:\n", 1)[1]
                block = options.split(f"  {action.option_strings[0]}", 1)[1].split("\n  -", 1)[0]
                if "default" not in block:
                    missing.append(f"{p.prog} {flag}")
    assert not missing, missing
    assert not bare, bare


def test_the_api_takes_the_clis_spec_strings():
    res = bk.q_learning(
        bk.examples.robot_line(), steps=500, alpha="count:0.6", epsilon="linear:1:0.05:200", seed=0
    )
    assert res.config.alpha == bk.tabular.CountStep(0.6)
    with pytest.raises(ValueError, match="invalid step size 'count:x'"):
        bk.q_learning(bk.examples.robot_line(), steps=10, alpha="count:x")


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_a_data_file_with_no_rows_is_refused_naming_it(suffix, tmp_path):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow", reason="the parquet extra (pyarrow) is not installed")
    path = tmp_path / f"empty{suffix}"
    bk.Transitions.empty().save(path)
    with pytest.raises(ValueError, match=rf"{path.name}: the file holds no transitions \(0 rows\)"):
        bk.Transitions.load(path)
    out = _run("estimate", str(path), "--states", "7", "--actions", "2", tmp_path=tmp_path)
    assert out.returncode == 2 and "holds no transitions" in out.stderr and str(path) in out.stderr


def test_backward_induction_and_specs_refuse_before_work():
    with pytest.raises(ValueError, match="needs about"):
        bk.backward_induction(bk.examples.robot_line(), horizon=10**9)
    assert np.isfinite(bk.backward_induction(bk.examples.robot_line(), horizon=10).V).all()


def test_learn_save_records_spec_strings_that_parse_back(tmp_path):
    from bellkit.tabular.io import load_q_table, save_q_table
    from bellkit.tabular.parsing import parse_alpha, parse_exploration

    res = bk.q_learning(
        bk.examples.robot_line(), steps=500, alpha="count:0.6", epsilon="linear:1:0.05:200", seed=0
    )
    save_q_table(tmp_path / "q.npz", res, "robot-line")
    config = load_q_table(tmp_path / "q.npz").config
    assert config["alpha"] == "count:0.6" and config["epsilon"] == "linear:1.0:0.05:200", config
    assert parse_alpha(config["alpha"]) == res.config.alpha
    assert parse_exploration(config["epsilon"]) == res.config.epsilon
    for spec in ("0.1", "exp:1.0:0.01:0.999", "softmax:0.5", "ucb:2.0"):
        assert bk.tabular.parsing.spec_text(parse_exploration(spec)) == spec


def test_an_interval_never_leaves_the_range_its_quantity_can_take(tmp_path):
    """Issue 41: a probability's interval was [-0.94, 2.21] with two seeds."""
    import json

    res = _run("learn", "q_learning", "FrozenLake-v1", "--steps", "20000", "--seeds", "2", "--format", "json",
               tmp_path=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)["summary"]
    optimal = summary["optimal value"][0]
    for key, (mean, low, high) in summary.items():
        assert low <= mean <= high, (key, mean, low, high)
    for key in ("greedy success probability (exact)", "return while learning (last 10% of episodes)"):
        assert summary[key][1] >= 0 and summary[key][2] <= 1, (key, summary[key])
    assert (
        summary["greedy policy value (exact)"][1] >= 0
        and summary["greedy policy value (exact)"][2] <= optimal
    )
    assert summary["||Q - Q*||_inf"][1] >= 0
    res = _run("bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "3", "--format", "json",
               tmp_path=tmp_path)  # fmt: skip
    for name, row in json.loads(res.stdout)["policies"].items():
        low, high = row["cumulative regret 95% interval"]
        assert 0 <= low <= row["cumulative regret"] <= high, (name, row)
    table = _run("bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "3", tmp_path=tmp_path).stdout
    import re

    cells = re.findall(r"(-?[\d.]+) (?:± ([\d.]+)|\[(-?[\d.]+), [\d.]+\]) │\n", table)
    assert len(cells) == 3, table
    for mean, half, low in cells:  # "m ± h" only while m - h >= 0, else the cut ends "m [0.0, hi]"
        assert (float(mean) - float(half) >= -0.05) if half else float(low) >= 0, (mean, half, low)


def test_a_warning_is_one_line_naming_the_command(tmp_path):
    """Python's format printed the library's file and line, then that line of source code."""
    mdp = bk.mdp.registry.resolve("FrozenLake-v1", gamma=0.99).mdp
    data = bk.ope.sample_episodes(mdp, np.full((16, 4), 0.25), 50, 100, seed=0)
    data.save(tmp_path / "d.npz")
    np.save(tmp_path / "pi.npy", bk.value_iteration(mdp).policy)
    res = _run("ope", "d.npz", "--policy", "pi.npy", "--behavior", "uniform", "--states", "16", "--actions", "4",
               "--estimators", "is,wis", tmp_path=tmp_path)  # fmt: skip
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("bellkit ope: warning: estimator '") for line in lines), (
        lines
    )
    assert "RuntimeWarning" not in res.stderr and ".py:" not in res.stderr
