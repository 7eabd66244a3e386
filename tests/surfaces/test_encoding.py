"""Output that survives the terminal: a stream that cannot encode a character never loses the result.

One rule (``bellkit.cli.output.safe_streams``, set once in ``main``): what the encoding cannot hold
is written as ASCII (``±`` as ``+/-``), never raised as ``UnicodeEncodeError``.
"""

import os
import subprocess
import sys

import pytest

from bellkit.cli.output import ASCII_FALLBACK


def _ascii(*args: str, tmp_path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONIOENCODING": "ascii", "COLUMNS": "100"}
    return subprocess.run(
        [sys.executable, "-m", "bellkit", *args], capture_output=True, timeout=300, cwd=tmp_path, env=env
    )


@pytest.mark.parametrize(
    "args",
    [
        ["bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "10"],
        ["solve", "robot-line"],
        ["learn", "q_learning", "robot-line", "--steps", "2000", "--seeds", "2"],
        ["explore", "robot-line", "--seeds", "2", "--steps", "300"],
        ["solve", "robot-line", "--format", "json"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_an_ascii_terminal_gets_the_whole_result(args, tmp_path):
    out = _ascii(*args, tmp_path=tmp_path)
    assert out.returncode == 0, out.stderr.decode("ascii", "replace")
    out.stdout.decode("ascii")  # every byte is ASCII
    assert out.stdout.strip(), "the result was printed"


def test_the_plus_minus_sign_reads_as_ascii(tmp_path):
    out = _ascii("bandit", "bernoulli", "0.5,0.6", "--steps", "100", "--runs", "10", tmp_path=tmp_path)
    assert b" +/- " in out.stdout and b"\\xb1" not in out.stdout, out.stdout


def test_every_fallback_is_ascii():
    assert all(v.isascii() and not k.isascii() for k, v in ASCII_FALLBACK.items())
