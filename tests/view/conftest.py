import os
import re
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("starlette", reason="the 'view' extra (starlette, uvicorn) is not installed")


class Server:
    """``bellkit view --no-browser --port 0`` in a subprocess; ``url`` is where it listens."""

    def __init__(self, *args: str) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "bellkit", "view", "--no-browser", "--port", "0", *args],
            stderr=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.lines: list[str] = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line:
                break
            self.lines.append(line)
            found = re.search(r"serving (http://\S+)", line)
            if found:
                self.url = found.group(1)
                return
        self.proc.kill()
        raise RuntimeError(f"bellkit view did not start: {''.join(self.lines)}")

    def stop(self) -> tuple[int, str]:
        """Ctrl-C, as a user at the terminal would; returns the exit status and the rest of stderr."""
        self.proc.send_signal(signal.SIGINT)
        _, err = self.proc.communicate(timeout=30)
        return self.proc.returncode, err


@pytest.fixture(scope="module")
def server():
    srv = Server()
    yield srv
    if srv.proc.poll() is None:
        srv.stop()
