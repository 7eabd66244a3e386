"""The explorer against a hostile client: foreign hosts and origins, oversized and streamed bodies,
over-budget requests refused before work, load, abandoned requests and Ctrl-C under load.

Every test drives a real ``bellkit view`` subprocess over raw sockets on the loopback address.
"""

from __future__ import annotations

import contextlib
import json
import signal
import socket
import threading
import time

import pytest

from tests.view.conftest import Server

JSON = {"Content-Type": "application/json"}
#: About two to six seconds of KL-UCB on one core: inside the budget, long enough to overlap.
#: Where a test's clock only catches a hang: generous, so a busy machine never fails it.
HANG_S = 30.0
HEAVY = json.dumps({"policies": ["klucb"], "k": 10, "runs": 200, "steps": 1000}).encode()


class Raw:
    """HTTP/1.1 by hand, so that headers, bodies and disconnects are exactly what a test says."""

    def __init__(self, url: str) -> None:
        self.port = int(url.split(":")[2].split("/")[0])
        self.host = f"127.0.0.1:{self.port}"

    def open(
        self, method: str, path: str, headers: dict[str, str] | None = None, body: bytes = b""
    ) -> socket.socket:
        h = {"Host": self.host, "Connection": "close", **(headers or {})}
        if body and "Transfer-Encoding" not in h:
            h.setdefault("Content-Length", str(len(body)))
        sock = socket.create_connection(("127.0.0.1", self.port), timeout=60)
        head = f"{method} {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items()) + "\r\n"
        sock.sendall(head.encode() + body)
        return sock

    @staticmethod
    def read(sock: socket.socket) -> tuple[int, dict[str, str], bytes]:
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
        sock.close()
        head, _, body = data.partition(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
        return int(lines[0].split()[1]), {k.lower(): v for k, v in headers.items()}, body

    def request(self, method: str, path: str, headers: dict[str, str] | None = None, body: bytes = b""):
        return self.read(self.open(method, path, headers, body))


@pytest.fixture(scope="module")
def raw():
    srv = Server()
    yield Raw(srv.url)
    srv.stop()


def test_only_the_bound_address_and_its_own_page_are_served(raw):
    status, _, body = raw.request("GET", "/api/models", {"Host": "evil.example"})
    assert status == 403 and b"Host 'evil.example' is not this server" in body
    assert raw.request("GET", "/", {"Host": "evil.example:80"})[0] == 403  # DNS rebinding
    assert raw.request("GET", "/", {"Host": f"localhost:{raw.port}"})[0] == 200
    plan = b'{"model": "robot-line"}'
    status, _, body = raw.request("POST", "/api/plan", {**JSON, "Origin": "http://evil.example"}, plan)
    assert status == 403 and b"requests from other pages" in body
    assert raw.request("POST", "/api/plan", {**JSON, "Origin": "null"}, plan)[0] == 403
    for kind in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x"):
        status, _, body = raw.request("POST", "/api/plan", {"Content-Type": kind}, plan)
        assert status == 415 and b"Content-Type: application/json" in body, kind
    assert raw.request("POST", "/api/plan", {}, plan)[0] == 415  # no type at all
    own = {**JSON, "Origin": f"http://{raw.host}"}
    assert raw.request("POST", "/api/plan", own, plan)[0] == 200  # the page itself


def test_oversized_bodies_are_refused_declared_or_streamed(raw):
    status, _, body = raw.request("POST", "/api/plan", {**JSON, "Content-Length": str(10**9)})
    assert status == 413 and b"at most 2,000,000" in body  # refused before a byte of the body is read
    sock = raw.open("POST", "/api/plan", {**JSON, "Transfer-Encoding": "chunked"})
    chunk = b"x" * 65536
    sent = 0
    with contextlib.suppress(OSError):  # the server closes the connection once it has answered
        while sent < 8_000_000:  # the server stops reading past its limit and answers
            sock.sendall(f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n")
            sent += len(chunk)
    status, _, body = Raw.read(sock)
    assert status == 413 and b"over 2,000,000 bytes" in body
    assert raw.request("GET", "/api/models")[0] == 200  # and it is still there


@pytest.mark.parametrize(
    ("path", "body", "field", "message"),
    [
        (
            "/api/bandit",
            {"policies": ["klucb"], "k": 1000, "runs": 200, "steps": 1000},
            "runs",
            "estimated at",
        ),
        ("/api/plan", {"model": "random:2000x4x2000", "method": "lp"}, "model", "estimated at"),
        ("/api/plan", {"model": "random:1000000x4x10"}, "model", "at most 20,000 pairs"),
        ("/api/plan", {"model": "slow-grid:100000"}, "model", "at most 20,000 pairs"),
        (
            "/api/learn",
            {"model": "random:100x200x2", "steps": 1000, "frames": 500},
            "steps",
            "the explorer sends at most",
        ),
        ("/api/learn", {"model": "Taxi-v4", "steps": 1_000_000, "frames": 1000}, "steps", "estimated at"),
        ("/api/plan", {"model": "robot-line", "gamma": "0.9"}, "gamma", "must be a JSON number"),
        ("/api/learn", {"model": "robot-line", "seed": 1e30}, "seed", "must be a JSON integer"),
        ("/api/bandit", {"runs": 20.0}, "runs", "must be a JSON integer"),
        ("/api/plan", {"model": "robot-line", "record": "yes"}, "record", "true or false"),
    ],
)
def test_over_budget_and_mistyped_requests_are_refused_before_any_work(raw, path, body, field, message):
    start = time.monotonic()
    status, _, answer = raw.request("POST", path, JSON, json.dumps(body).encode())
    elapsed = time.monotonic() - start
    data = json.loads(answer)
    assert status == 400 and data["field"] == field and message in data["error"], data
    # The message is the estimator's, so nothing was built or simulated; the bound only catches a hang.
    assert elapsed < HANG_S, f"{path} {body} took {elapsed:.0f} s to be refused"


def test_the_page_and_the_menu_answer_at_once_under_load(raw):
    answers: list[int] = []

    def heavy() -> None:
        answers.append(raw.request("POST", "/api/bandit", JSON, HEAVY)[0])

    threads = [threading.Thread(target=heavy) for _ in range(16)]
    for t in threads:
        t.start()
    time.sleep(0.5)
    for path in ("/api/models", "/", "/static/app.js") * 3:
        assert raw.request("GET", path)[0] == 200
        # Answered while the heavy work still runs: the page never waits behind a simulation.
        assert any(t.is_alive() for t in threads), f"GET {path} came back only after the heavy requests"
    for t in threads:
        t.join(120)
    assert answers.count(200) >= 2 and answers.count(503) >= 1 and set(answers) <= {200, 503}
    status, _, _ = raw.request("POST", "/api/bandit", JSON, b"{}")
    assert status == 200  # the load is over: served again


def test_a_full_server_says_when_to_retry(raw):
    socks = [raw.open("POST", "/api/bandit", JSON, HEAVY) for _ in range(12)]
    time.sleep(0.5)
    status, headers, body = raw.request("POST", "/api/bandit", JSON, HEAVY)
    assert status == 503 and headers.get("retry-after") == "1" and b"busy" in body
    for sock in socks:
        sock.close()  # abandon them all: their workers are killed


def test_an_abandoned_request_frees_its_worker(raw):
    """Two heavy requests take both workers; their clients leave; a small request is answered at once.

    "At once" is measured against the heavy request itself, on the same server under the same load:
    the small answer must come well before an abandoned simulation would have finished.
    """
    time.sleep(1.0)  # the previous test's abandoned workers are replaced
    start = time.monotonic()
    assert raw.request("POST", "/api/bandit", JSON, HEAVY)[0] == 200
    heavy_s = time.monotonic() - start
    socks = [raw.open("POST", "/api/bandit", JSON, HEAVY) for _ in range(2)]
    time.sleep(0.7)
    for sock in socks:
        sock.shutdown(socket.SHUT_RDWR)
        sock.close()
    start = time.monotonic()
    status, _, body = raw.request("POST", "/api/plan", JSON, b'{"model": "robot-line"}')
    assert status == 200 and json.loads(body)["policy"][1] == "right"
    small_s = time.monotonic() - start
    assert small_s < heavy_s / 2, f"{small_s:.1f} s: waited for the abandoned work ({heavy_s:.1f} s each)"


def test_ctrl_c_stops_the_server_under_load():
    """Ctrl-C with simulations running stops the server cleanly (how fast: benchmarks/responsiveness.py)."""
    srv = Server()
    client = Raw(srv.url)
    socks = [client.open("POST", "/api/bandit", JSON, HEAVY) for _ in range(4)]
    time.sleep(1.0)
    start = time.monotonic()
    srv.proc.send_signal(signal.SIGINT)
    _, err = srv.proc.communicate(timeout=60)
    elapsed = time.monotonic() - start
    assert elapsed < HANG_S, f"bellkit view took {elapsed:.0f} s to stop after Ctrl-C under load: {err}"
    assert srv.proc.returncode == 0 and "Traceback" not in err, err
    assert err.strip().endswith("bellkit view: stopped"), err
    for sock in socks:
        sock.close()


def test_listening_on_every_address_warns():
    srv = Server("--host", "0.0.0.0")
    try:
        assert any("opens the explorer to the network" in line for line in srv.lines)
    finally:
        srv.stop()


def test_deeply_nested_bodies_are_a_400(raw):
    body = b"[" * 100_000 + b"]" * 100_000
    status, _, answer = raw.request("POST", "/api/plan", JSON, body)
    assert status == 400 and b"nests" in answer
