import json
import os
import subprocess
import sys

import pytest

from bellkit.cli.main import main


def strict_json(text: str):
    """Parse one RFC 8259 document: NaN, Infinity and trailing text are errors."""

    def refuse(name: str):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def cli(capsys):
    """Run ``bellkit ARGS...`` in-process; returns ``(exit code, stdout, stderr)``."""

    def run(*args: str) -> tuple[int, str, str]:
        code = main(list(args))
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def shell(tmp_path):
    """Run ``python -m bellkit ARGS...`` in a subprocess (stdout and stderr are pipes, not a tty)."""

    def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        env = {**os.environ, "COLUMNS": "80"}
        return subprocess.run(
            [sys.executable, "-m", "bellkit", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=tmp_path,
            env=env,
        )

    return run
