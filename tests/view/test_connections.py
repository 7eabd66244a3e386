"""The explorer's connections are a resource too (issue 41, class 1).

A real ``bellkit view`` runs under a small descriptor limit (``ulimit -n 256``); a bounded client on
127.0.0.1 opens more half-sent requests than the limit allows. The page and the menu keep
answering, a trickling client is closed after the header timeout, and stderr stays a few lines.
"""

import re
import resource
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("starlette", reason="the 'view' extra (starlette, uvicorn) is not installed")

from bellkit.view.server import HEADER_TIMEOUT_S, RESERVED_FDS

NOFILE = 256


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_NOFILE, (NOFILE, NOFILE))


@pytest.fixture
def limited_server():
    proc = subprocess.Popen(
        [sys.executable, "-m", "bellkit", "view", "--no-browser", "--port", "0"],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
        preexec_fn=_limit,
    )
    port = None
    for line in proc.stderr:
        found = re.search(r"serving http://127\.0\.0\.1:(\d+)", line)
        if found:
            port = int(found.group(1))
            break
    assert port is not None, "bellkit view did not start"
    yield proc, port
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)


def _get(port: int, path: str) -> int:
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        sock.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n".encode())
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
    return int(data.split(b" ", 2)[1])


def test_idle_connections_beyond_the_descriptor_limit_never_lock_out_the_page(limited_server):
    proc, port = limited_server
    half = f"GET /api/models HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode()  # the head never ends
    socks = []
    try:
        for _ in range(NOFILE + 100):  # more than the server could hold open
            try:
                sock = socket.create_connection(("127.0.0.1", port), timeout=10)
            except OSError:
                continue
            sock.sendall(half)
            socks.append(sock)
        for path in ("/api/models", "/", "/api/models"):
            assert _get(port, path) == 200, path
        assert len(socks) > NOFILE - RESERVED_FDS, len(socks)
    finally:
        for sock in socks:
            sock.close()
    assert proc.poll() is None, "the server is still up"


def test_a_trickled_header_is_closed_after_the_timeout(limited_server):
    _, port = limited_server
    sock = socket.create_connection(("127.0.0.1", port), timeout=HEADER_TIMEOUT_S + 20)
    sock.sendall(b"GET / HTTP/1.1\r\n")
    start = time.monotonic()
    closed = False
    while time.monotonic() - start < HEADER_TIMEOUT_S + 15:
        try:
            sock.sendall(b"X")  # a byte a second, as a slow-header client sends
            sock.settimeout(1.0)
            if sock.recv(1) == b"":
                closed = True
                break
        except TimeoutError:
            continue
        except OSError:
            closed = True
            break
    sock.close()
    assert closed, f"a header trickled for {HEADER_TIMEOUT_S + 15:.0f} s was never timed out"
    assert _get(port, "/") == 200


def test_failed_accepts_do_not_flood_stderr(limited_server):
    proc, port = limited_server
    socks = []
    for _ in range(NOFILE + 64):  # past the descriptor limit, had the server kept them all
        try:
            socks.append(socket.create_connection(("127.0.0.1", port), timeout=5))
        except OSError:
            break
    time.sleep(1.0)
    for sock in socks:
        sock.close()
    assert _get(port, "/api/models") == 200
    proc.terminate()
    _, err = proc.communicate(timeout=30)
    assert len(err.splitlines()) < 10 and "Traceback" not in err, err[-3000:]
