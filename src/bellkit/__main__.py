"""``python -m bellkit``: the same command line as ``bellkit``."""

from bellkit.cli.main import run

if __name__ == "__main__":
    run()
