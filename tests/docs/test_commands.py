"""Every ``bellkit`` command shown in the README and the docs runs, with small budgets.

The commands are read from the ```bash blocks of README.md and docs/*.md and run in order, one
folder per page (so a later command can use a file an earlier one wrote, as a reader would). Only
the budgets change: steps, seeds, runs and episodes are made small, sweeps get ``--seeds 2`` and a
``--set`` for their budget plus a results file in the test's folder, and the tour runs ``--quick``.
"""

import re
import shlex
from pathlib import Path

import pytest

from bellkit.cli.main import main

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SWEEP_BUDGETS = {
    "frozenlake-q-learning": ["--set", "steps=2000"],
    "testbed-policies": ["--set", "runs=20", "--set", "steps=100"],
    "planning-gamma": ["--set", "tol=1e-3"],
    "cartpole-dqn": ["--set", "steps=1024", "--set", "hidden_sizes=[32]", "--set", "buffer_size=2000"],
}


def commands(page: Path) -> list[str]:
    out = []
    for block in re.findall(r"```bash\n(.*?)```", page.read_text(), flags=re.S):
        for line in block.splitlines():
            line = line.split(" #")[0].strip()
            if line.startswith("bellkit "):
                out.append(line)
    return out


def small(argv: list[str], folder: Path) -> list[str]:
    args = list(argv)
    command = args[0]
    budgets = {"--seeds": "2", "--runs": "20", "--episodes": "2", "--eval-episodes": "2"}
    budgets["--steps"] = {"dqn": "1024", "bandit": "200"}.get(command, "2000")
    for i, a in enumerate(args[:-1]):
        if a in budgets:
            args[i + 1] = budgets[a]
    if command == "dqn" and args[1] in ("train", "ablation") and "--steps" not in args:
        args += ["--steps", "1024" if args[1] == "train" else "2000"]
    if command == "tour":
        args += ["--quick", "--no-progress", "--out", str(folder / "tour")]
    if command == "sweep":
        spec = Path(args[1])
        args[1] = str(ROOT / spec)
        args += ["--seeds", "2", "--no-progress", "--db", str(folder / f"{spec.stem}.sqlite")]
        args += SWEEP_BUDGETS[spec.stem]
    return args


def test_the_pages_show_commands():
    assert sum(len(commands(p)) for p in PAGES) >= 30


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # Ray starts its processes after JAX loaded
def _param(page: Path):  # pages that start Ray run with the other Ray tests (make test: --dist loadgroup)
    marks = [pytest.mark.xdist_group("ray")] if "--backend ray" in page.read_text() else []
    return pytest.param(page, id=page.name, marks=marks)


@pytest.mark.parametrize("page", [_param(p) for p in PAGES])
def test_every_command_on_the_page_runs(page, tmp_path, monkeypatch, capsys):
    cmds = commands(page)
    if not cmds:
        return
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))  # `collect --to minari:` stays here
    import bellkit as bk

    bk.examples.robot_line().save(tmp_path / "model.npz")  # the README's `solve model.npz` example file
    # `bellkit view` serves until Ctrl-C: here its arguments are checked and the server is not started
    # (tests/view/ starts the real one and stops it with SIGINT)
    started = []
    monkeypatch.setattr("bellkit.view.server.serve", lambda *args, **kwargs: started.append(args))
    for line in cmds:
        argv = small(shlex.split(line)[1:], tmp_path)
        code = main(argv)
        err = capsys.readouterr().err
        assert code == 0, (
            f"{page.name}: `{line}` (run as `bellkit {' '.join(argv)}`) exited {code}:\n{err[-2000:]}"
        )
