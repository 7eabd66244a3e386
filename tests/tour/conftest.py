import pytest

from bellkit.cli.main import main


@pytest.fixture
def cli(capsys):
    """Run ``bellkit ARGS...`` in-process; returns ``(exit code, stdout, stderr)``."""

    def run(*args: str) -> tuple[int, str, str]:
        code = main(list(args))
        out = capsys.readouterr()
        return code, out.out, out.err

    return run
