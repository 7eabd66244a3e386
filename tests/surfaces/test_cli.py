"""The command line's surfaces: strict JSON on stdout, one-line user errors, help, non-TTY output.

Each command quoted in issue 12 as a defect is run here (in-process, or as ``python -m bellkit`` in a
subprocess where a real pipe matters).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import bellkit as bk

from .conftest import strict_json


def one_line_error(code: int, err: str, *needles: str) -> None:
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("bellkit ") and ": error: " in lines[0], err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_explore_json_is_strict_with_unreached_runs_as_null(cli):
    code, out, _ = cli("explore", "robot-line", "--seeds", "2", "--steps", "200", "--format", "json")
    data = strict_json(out)
    assert code == 0
    agents = data["robot-line"]["agents"]
    runs = [v for a in agents.values() for v in a["steps to optimal"]["runs"]]
    assert None in runs  # inf (never) became null


def test_learn_python_backend_json_is_strict(cli):
    code, out, _ = cli(
        "learn",
        "sarsa",
        "Taxi-v4",
        "--backend",
        "python",
        "--steps",
        "300",
        "--seeds",
        "1",
        "--format",
        "json",
    )
    assert code == 0 and strict_json(out)["backend"] == "python"


@pytest.mark.slow
def test_dqn_train_json_with_progress_keeps_stdout_clean(shell):
    res = shell("dqn", "train", "CartPole-v1", "--steps", "300", "--format", "json", "--progress")
    assert res.returncode == 0, res.stderr
    data = strict_json(res.stdout)
    assert data["steps"] == 300 and data["env"] == "CartPole-v1"
    assert "DQN" in res.stderr  # the bar went to stderr


def test_sweep_json_is_strict(cli, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text("algorithm = 'vi'\nenv = 'robot-line'\nseeds = 2\n[grid]\ntol = [1e-3, 1e-6]\n")
    code, out, err = cli("sweep", str(spec), "--workers", "1", "--format", "json", "--progress")
    assert code == 0, err
    data = strict_json(out)
    assert data["runs"] == 4 and data["ran"] == 4


def test_user_errors_are_one_line_and_exit_2(cli, tmp_path):
    one_line_error(*cli("dqn", "train", "NoSuchEnv-v0", "--steps", "10")[::2], "unknown Gymnasium env id")
    one_line_error(*cli("dqn", "train", "CartPol-v1", "--steps", "10")[::2], "did you mean CartPole-v1")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    one_line_error(
        *cli("collect", "robot-line", "--policy", str(bad), "--out", str(tmp_path / "d.npz"))[::2], "bad.npz"
    )
    text = tmp_path / "plain.npz"
    text.write_text("hello\n")
    code, _, err = cli("solve", str(text))
    one_line_error(code, err, "not a valid .npz file")
    assert "pickle" not in err
    one_line_error(*cli("solve", "FrozenLake-v1", "--gym-kwargs", "map_name=9x9")[::2], "map_name='9x9'")
    one_line_error(
        *cli("solve", "FrozenLake-v1", "--gym-kwargs", "is_slippery=maybe")[::2], "expected a boolean"
    )
    one_line_error(
        *cli("bandit", "bernoulli", "0.5,0.6", "--policies", "ts:weird")[::2], "prior must be one of"
    )
    one_line_error(
        *cli("bandit", "testbed", "--policies", "ucb:-1", "--runs", "2")[::2], "UCB c must be >= 0"
    )
    one_line_error(*cli("bandit", "testbed", "--policies", "grad:0", "--runs", "2")[::2], "must be > 0")
    for eps in ("1.5", "-1", "nan"):
        one_line_error(*cli("learn", "q", "robot-line", "--epsilon", eps, "--steps", "10")[::2], eps)
    one_line_error(*cli("learn", "q", "robot-line", "--steps", "0")[::2], "steps must be a positive integer")
    one_line_error(*cli("learn", "q", "robot-line", "--max-episode-steps", "0")[::2], "max_episode_steps")
    one_line_error(*cli("bandit", "testbed", "--steps", "0")[::2], "--steps must be >= 1")


def test_directories_where_files_go_are_refused_before_work(cli, tmp_path):
    folder = tmp_path / "adir"
    folder.mkdir()
    for args in (
        ("solve", "robot-line", "--out", str(folder)),
        ("solve", "robot-line", "--plot", str(folder)),
        ("learn", "q", "robot-line", "--steps", "100", "--save", str(folder)),
        ("collect", "robot-line", "--steps", "10", "--out", str(folder)),
        ("dqn", "train", "CartPole-v1", "--steps", "10", "--save", str(folder)),
        ("solve", "robot-line", "--out", str(tmp_path / "missing" / "x.npz")),
    ):
        code, _, err = cli(*args)
        one_line_error(code, err)
    assert not list(tmp_path.rglob("*.tmp*")) and list(folder.iterdir()) == []


def test_outputs_are_written_atomically(cli, tmp_path):
    out = tmp_path / "sol.npz"
    code, _, _ = cli("solve", "robot-line", "--out", str(out), "--plot", str(tmp_path / "v.png"))
    assert code == 0 and out.exists() and (tmp_path / "v.png").stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sol.npz", "v.png"]  # no temporaries left


def test_infeasible_lp_and_diverging_planners_are_user_errors(cli, tmp_path):
    T = np.zeros((3, 2, 3))
    T[0, 0, 1] = T[1, :, 0] = T[0, 1, 2] = T[2, :, 2] = 1.0
    R = np.zeros((3, 2))
    R[0, 0] = R[1, 0] = 1.0
    path = tmp_path / "cycle.npz"
    bk.FiniteMDP(T, R, 1.0, terminal=[2]).save(path)
    one_line_error(*cli("solve", str(path), "--method", "lp")[::2], "no finite V*")
    for method in ("vi", "mpi", "gs"):
        one_line_error(*cli("solve", str(path), "--method", method)[::2], "grow without bound", "state 0")


def test_safetensors_without_metadata(cli, tmp_path):
    pytest.importorskip("safetensors", reason="the deep extra (safetensors) is not installed")
    from safetensors.numpy import save_file

    path = tmp_path / "w.safetensors"
    save_file({"x": np.zeros(3, dtype=np.float32)}, str(path), metadata={"format": "bellkit-dqn-model"})
    code, _, err = cli("dqn", "eval", str(path))
    one_line_error(code, err, "without bellkit's 'meta' metadata")


def test_a_bug_still_shows_its_traceback(monkeypatch):
    from bellkit.cli import main as cli_main
    from bellkit.cli import solve

    def boom(args):
        raise RuntimeError("a genuine bug")

    monkeypatch.setattr(solve, "run", boom)
    with pytest.raises(RuntimeError, match="a genuine bug"):
        cli_main.main(["solve", "robot-line"])


def test_keyboard_interrupt_exits_130(cli, monkeypatch):
    from bellkit.cli import solve

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(solve, "run", interrupted)
    code, out, err = cli("solve", "robot-line")
    assert code == 130 and err.strip() == "bellkit solve: interrupted" and out == ""


#: ``python -m bellkit ...`` with SIGINT unblocked and handled as Python's default, as a terminal's
#: shell starts a command: a child inherits its parent's signal mask and ignored signals, and a test
#: worker whose threads left SIGINT blocked or ignored (seen in full-suite runs) would pass that on.
#: Reset in the child itself, not with ``preexec_fn`` (a fork of a multithreaded worker).
AS_A_SHELL_STARTS_IT = (
    "import runpy, signal, sys; signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
    "signal.signal(signal.SIGINT, signal.default_int_handler); sys.argv = ['bellkit', *sys.argv[1:]]; "
    "runpy.run_module('bellkit', run_name='__main__', alter_sys=True)"
)


@pytest.mark.slow
def test_ctrl_c_in_a_real_process(tmp_path):
    inherited = (signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, []))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            AS_A_SHELL_STARTS_IT,
            "bandit",
            "testbed",
            "--runs",
            "2000",
            "--steps",
            "20000",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    time.sleep(6)
    proc.send_signal(signal.SIGINT)
    try:
        _out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"the child ignored SIGINT for 60 s (this worker's SIGINT handler and mask: {inherited})")
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["bellkit bandit: interrupted"]


def test_help_shows_defaults_and_no_markup(capsys):
    from bellkit.cli.main import main

    def help_text(*args: str) -> str:
        with pytest.raises(SystemExit):
            main([*args, "--help"])
        return " ".join(capsys.readouterr().out.split())

    for args in (["learn"], ["sweep"], ["dqn", "train"], ["estimate"], ["bandit"], ["solve"]):
        text = help_text(*args)
        assert "``" not in text and "(default" in text, args
    learn = help_text("learn")
    assert "--alpha ALPHA step size" in learn and "(default: 0.1)" in learn
    assert "(default: 0.99)" in help_text("estimate")  # estimate --gamma, as every example uses


def test_python_dash_m_and_no_truncation_in_a_pipe(shell):
    res = shell("--version")
    assert res.returncode == 0 and res.stdout.startswith("bellkit ")
    res = shell(
        "bandit",
        "bernoulli",
        "0.5,0.6",
        "--policies",
        "klucb,ts,ucb:1.414,grad-nobase:0.1",
        "--steps",
        "300",
        "--runs",
        "20",
    )
    assert res.returncode == 0, res.stderr
    assert (
        "…" not in res.stdout
        and "grad-nobase:0.1" in res.stdout
        and "cumulative regret (95% CI)" in res.stdout
    )
    assert res.stderr == ""  # no progress when stderr is not a terminal


def test_resume_with_a_different_config_is_refused(cli, tmp_path):
    pytest.importorskip("jax", reason="the deep extra (JAX) is not installed")
    ckpt = tmp_path / "run.ckpt"
    code, _, err = cli(
        "dqn", "train", "CartPole-v1", "--steps", "200", "--checkpoint", str(ckpt), "--checkpoint-every", "100",
        "--config", "learning_starts=50,buffer_size=500,batch_size=16", "--eval-episodes", "1",
    )  # fmt: skip
    assert code == 0, err
    code, _, err = cli(
        "dqn", "train", "CartPole-v1", "--steps", "200", "--resume", str(ckpt),
        "--config", "learning_starts=50,buffer_size=500,batch_size=16,learning_rate=0.5", "--eval-episodes", "1",
    )  # fmt: skip
    one_line_error(code, err, "learning_rate", "0.5")
    code, out, err = cli(
        "dqn", "train", "CartPole-v1", "--steps", "200", "--resume", str(ckpt), "--eval-episodes", "1",
        "--format", "json",
    )  # fmt: skip
    assert code == 0, err
    assert strict_json(out)["config"]["learning_starts"] == 50  # the checkpoint's config is reported


def test_closed_stdout_or_stderr_is_no_traceback():
    """``bellkit solve robot-line >&-`` exits 2 with one line; ``2>&-`` still runs (notes go nowhere)."""

    def shell(redirect: str, **kwargs):  # the shell closes the stream, as a user's would
        line = f'exec "$0" -m bellkit solve robot-line {redirect}'
        return subprocess.run(["sh", "-c", line, sys.executable], text=True, timeout=120, **kwargs)

    closed_out = shell(">&-", stderr=subprocess.PIPE)
    assert closed_out.returncode == 2 and "Traceback" not in closed_out.stderr
    assert (
        closed_out.stderr.strip()
        == "bellkit: error: standard output is closed; redirect it (to a file or /dev/null)"
    )
    closed_err = shell("2>&-", stdout=subprocess.PIPE)
    assert closed_err.returncode == 0 and "471.16" in closed_err.stdout


def test_unwritable_results_files_and_oversized_models_are_one_line(cli, tmp_path):
    sweep = Path(__file__).parents[2] / "examples" / "sweeps" / "planning-gamma.toml"
    one_line_error(*cli("sweep", str(sweep), "--db", "/proc/bellkit.sqlite", "--seeds", "1")[::2],
                   "/proc/bellkit.sqlite: cannot open the results file")  # fmt: skip
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    if not os.access(folder, os.W_OK):  # root writes anywhere; the check is for everyone else
        one_line_error(*cli("sweep", str(sweep), "--db", str(folder / "r.sqlite"))[::2], "is not writable")
    one_line_error(*cli("solve", "slow-grid:100000")[::2], "slow_grid(100000) needs about")
    one_line_error(*cli("solve", "random:100000000x4x10")[::2], "random_mdp(100000000, 4, 10) needs about")


def test_an_edited_or_incomplete_checkpoint_is_one_line(cli, tmp_path):
    import json as _json

    from safetensors import safe_open
    from safetensors.numpy import save_file

    ckpt = tmp_path / "c.ckpt"
    code, _, _ = cli(
        "dqn", "train", "CartPole-v1", "--steps", "300", "--checkpoint", str(ckpt), "--eval-episodes", "1"
    )
    assert code == 0
    with safe_open(str(ckpt), "np") as f:
        header, arrays = dict(f.metadata()), {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
    meta = _json.loads(header["meta"])
    for field in ("config", "env_steps"):
        broken = {k: v for k, v in meta.items() if k != field}
        path = tmp_path / f"no-{field}.ckpt"
        save_file(arrays, str(path), metadata={**header, "meta": _json.dumps(broken)})
        args = ("dqn", "train", "CartPole-v1", "--steps", "600", "--resume", str(path))
        one_line_error(*cli(*args)[::2], "the file is corrupt or edited")
        one_line_error(*cli(*args, "--no-verify")[::2], f"the metadata has no {field!r}")
    one_line_error(*cli("dqn", "train", "CartPole-v0", "--steps", "600", "--resume", str(ckpt))[::2],
                   "was on 'CartPole-v1' and cannot resume on 'CartPole-v0'")  # fmt: skip
