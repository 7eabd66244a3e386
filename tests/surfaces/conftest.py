import json
import os
import subprocess
import sys

import pytest

from tests.cli.conftest import cli  # noqa: F401  (the in-process `bellkit ARGS...` fixture)


def strict_json(text: str):
    """Parse one RFC 8259 document: NaN, Infinity and trailing text are errors."""

    def refuse(name: str):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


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
