"""bellkit where users install it: without extras, read-only for a user with no home, and under -O.

Each install is a new virtual environment in a temporary folder, made by uv from
``requirements/core.lock`` (the core dependencies at the versions of the dev lock, so uv takes them
from its cache) and a wheel of this checkout: nothing is resolved here. The commands run in
subprocesses, as a user would run them.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
UV = Path(sys.executable).with_name("uv")
SMOKE = Path(__file__).with_name("smoke.py")

pytestmark = [
    pytest.mark.xdist_group("install"),
    pytest.mark.skipif(
        not UV.exists(), reason=f"uv is not installed at {UV} (make installs it from the lock)"
    ),
]


def _run(cmd: list[str], **kwargs) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kwargs)


def _check(out: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert out.returncode == 0, f"{out.args}: exit {out.returncode}\n{out.stdout}\n{out.stderr}"
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel of this checkout, built from a copy of it (the checkout gets no build/ or egg-info)."""
    src = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    out = src / "dist"
    _check(
        _run(
            [
                sys.executable,
                "-m",
                "pip",
                "wheel",
                "--quiet",
                "--no-deps",
                "--no-build-isolation",
                "-w",
                str(out),
                str(src),
            ]
        )
    )
    (path,) = out.glob("bellkit-*.whl")
    return path


def _venv(folder: Path, wheel: Path, python: str) -> Path:
    """A new venv at ``folder`` with bellkit's core dependencies (from the lock) and ``wheel``."""
    _check(_run([str(UV), "venv", "--quiet", "--python", python, str(folder)]))
    py = folder / "bin" / "python"
    lock = ROOT / "requirements" / "core.lock"
    _check(
        _run([str(UV), "pip", "install", "--quiet", "--python", str(py), "--require-hashes", "-r", str(lock)])
    )
    _check(_run([str(UV), "pip", "install", "--quiet", "--python", str(py), "--no-deps", str(wheel)]))
    return py


@pytest.fixture(scope="module")
def plain(tmp_path_factory, wheel) -> Path:
    """``pip install bellkit`` without extras: the venv's python."""
    return _venv(tmp_path_factory.mktemp("plain") / "venv", wheel, sys.executable)


def _bellkit(py: Path, *args: str, cwd: Path, env: dict[str, str] | None = None):
    return _run([str(py.with_name("bellkit")), *args], cwd=cwd, env=env)


def test_the_plain_install_has_no_extra(plain):
    extras = ("jax", "starlette", "sklearn", "pyarrow", "minari", "ray", "nbclient")
    code = f"import importlib.util as u; print([m for m in {extras!r} if u.find_spec(m)])"
    out = _check(_run([str(plain), "-c", code]))
    assert out.stdout.strip() == "[]", out.stdout


def test_the_core_commands_work_without_extras(plain, tmp_path):
    _check(_run([str(plain), str(SMOKE)], cwd=tmp_path))  # numba's kernels: the read-only test's learn
    _check(_bellkit(plain, "bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "10", cwd=tmp_path))
    _check(_bellkit(plain, "collect", "robot-line", "--steps", "200", "--out", "d.npz", cwd=tmp_path))
    assert (tmp_path / "d.npz").stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "extra"),
    [
        (["dqn", "train", "CartPole-v1", "--steps", "100"], "deep"),
        (["dqn", "train", "CartPole-v1", "--compiled", "--seeds", "2", "--steps", "100"], "deep"),
        (["view", "--no-browser", "--port", "0"], "view"),
        (["collect", "robot-line", "--steps", "100", "--to", "minari:bellkit/plain-v0"], "offline"),
        (["collect", "robot-line", "--steps", "100", "--out", "d.parquet"], "parquet"),
        (["bandit", "digits", "--policy", "linucb:0.5"], "datasets"),
        (["solve", "random:100x2x5", "--backend", "ray", "--workers", "1"], "ray"),
    ],
    ids=lambda v: v if isinstance(v, str) else " ".join(v[:2]),
)
def test_a_command_that_needs_an_extra_names_it_in_one_line(plain, tmp_path, args, extra):
    out = _bellkit(plain, *args, cwd=tmp_path)
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert f"pip install 'bellkit[{extra}]'" in lines[0], lines[0]
    assert lines[0].startswith(f"bellkit {args[0]}"), lines[0]


def test_the_tour_without_extras_names_each_extra_it_skips(plain, tmp_path):
    out = _check(_bellkit(plain, "tour", "--section", "2", "--section", "7", "--out", "t", cwd=tmp_path))
    assert "pip install 'bellkit[datasets]'" in out.stdout, out.stdout  # not eaten as rich markup
    assert "pip install 'bellkit[deep]'" in out.stdout, out.stdout


def test_importing_a_module_that_needs_an_extra_says_which(plain, tmp_path):
    out = _run([str(plain), "-c", "import bellkit.deep"], cwd=tmp_path)
    assert out.returncode == 1 and "MissingExtraError" in out.stderr, out.stderr
    assert "needs the 'deep' extra (jax is not installed): pip install 'bellkit[deep]'" in out.stderr


# ------------------------------------------------------------ read-only, a user with no home folder

NOBODY = 65534


def _as_user() -> list[str]:
    """The command prefix that runs as an unprivileged user (root: nobody; otherwise this user)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv (util-linux) to drop to an unprivileged user")
    return [setpriv, f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups"]


def _python_for(prefix: list[str]) -> str:
    """A Python 3.11 the unprivileged user can run (pyenv's may sit under root's private home)."""
    candidates = [os.path.realpath(sys.executable), shutil.which("python3.11"), "/usr/bin/python3.11"]
    for python in dict.fromkeys(c for c in candidates if c):
        if (
            _run([*prefix, python, "-c", "import sys; assert sys.version_info[:2] == (3, 11)"]).returncode
            == 0
        ):
            return python
    pytest.skip("no Python 3.11 that an unprivileged user can run (pyenv's is under a private /root)")


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.fixture(scope="module")
def read_only(wheel) -> Iterator[tuple[Path, list[str], Path]]:
    """A venv whose every folder is read-only, a user who cannot write to it, and their TMPDIR."""
    prefix = _as_user()
    base = Path(tempfile.mkdtemp(prefix="bellkit-ro-"))
    base.chmod(0o755)
    py = _venv(base / "venv", wheel, _python_for(prefix))
    folders = [base / "venv", *(p for p in (base / "venv").rglob("*") if p.is_dir() and not p.is_symlink())]
    for folder in folders:
        folder.chmod(folder.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    tmp = base / "tmp"
    tmp.mkdir(mode=0o777)
    tmp.chmod(0o1777)
    try:
        yield py, prefix, tmp
    finally:
        for folder in folders:
            folder.chmod(folder.stat().st_mode | stat.S_IWUSR)
        shutil.rmtree(base, ignore_errors=True)


def test_a_read_only_install_run_by_a_user_without_home_works(read_only):
    py, prefix, tmp = read_only
    venv = py.parents[1]
    before = _tree(venv)
    work = tmp / "work"
    work.mkdir(mode=0o777)
    work.chmod(0o777)
    env = {"PATH": f"{py.parent}:/usr/bin:/bin", "TMPDIR": str(tmp), "LANG": "C.UTF-8"}  # no HOME at all
    bellkit = [*prefix, str(py.with_name("bellkit"))]
    commands = [
        ["learn", "q_learning", "robot-line", "--steps", "2000", "--seeds", "2"],
        ["learn", "q_learning", "robot-line", "--steps", "2000", "--seeds", "2"],  # the cache is read back
        ["solve", "robot-line"],
        ["bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "10", "--plot", "b.png"],
    ]
    for args in commands:
        out = _check(_run([*bellkit, *args], cwd=work, env=env))
        assert "Traceback" not in out.stderr and "Matplotlib created a temporary" not in out.stderr, (
            out.stderr
        )
    assert (work / "b.png").stat().st_size > 0
    assert _tree(venv) == before, sorted(_tree(venv) - before)  # nothing was written beside the package
    uid = NOBODY if prefix else os.getuid()
    caches = list((tmp / f"bellkit-{uid}" / "numba").rglob("*.nbi"))
    assert caches, "numba's cache went to the private folder in TMPDIR"
    assert stat.S_IMODE((tmp / f"bellkit-{uid}").stat().st_mode) == 0o700


def test_the_cache_folder_follows_the_settings(tmp_path, monkeypatch):
    from bellkit import _cache

    def root(**env: str) -> Path | None:
        for name in ("BELLKIT_CACHE_DIR", "XDG_CACHE_HOME", "HOME"):
            monkeypatch.delenv(name, raising=False)
        for name, value in env.items():
            monkeypatch.setenv(name, value)
        monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "t"))
        (tmp_path / "t").mkdir(exist_ok=True)
        _cache.cache_root.cache_clear()
        try:
            return _cache.cache_root()
        finally:
            _cache.cache_root.cache_clear()

    assert root(BELLKIT_CACHE_DIR=str(tmp_path / "mine")) == tmp_path / "mine"
    assert root(XDG_CACHE_HOME=str(tmp_path / "xdg")) == tmp_path / "xdg" / "bellkit"
    assert root(HOME=str(tmp_path / "home")) == tmp_path / "home" / ".cache" / "bellkit"
    uid = os.getuid()
    if os.geteuid() != 0:  # root writes anywhere: an unwritable home cannot be made for it
        (tmp_path / "ro").mkdir(mode=0o555)
        assert root(HOME=str(tmp_path / "ro")) == tmp_path / "t" / f"bellkit-{uid}"
    assert root(HOME="/proc/self") == tmp_path / "t" / f"bellkit-{uid}"  # cannot hold a folder
    # Someone else's folder (here: a symlink planted in the shared temporary folder) is never used.
    (tmp_path / "t" / f"bellkit-{uid}").rmdir()
    (tmp_path / "t" / f"bellkit-{uid}").symlink_to(tmp_path)
    assert root(HOME="/proc/self") is None
