"""How fast bellkit answers where a user waits: the figures the test suite no longer times.

The suite checks what happens (a refusal, an answer, a clean stop) and bounds time only where a
hang is the failure; the targets live here, printed with their figures (``make bench-responsiveness``):

1. ``refusals``: an absurd number of seeds refused before any is spawned (target < 10 s), and a
   sweep of 300 configurations shown as a capped HTML card (target < 1 s).
2. ``ctrl-c``: each compiled driver (``explore``, ``learn``, ``dqn train --compiled``) and each
   other long command (``sweep`` on a process pool, ``collect``, ``ope`` with the bootstrap,
   ``bandit testbed``, ``solve`` of a large model) gets SIGINT while it works; seconds from the
   signal to the exit (target < 2 s, exit 130).
3. ``view``: ``bellkit view`` in a subprocess: over-budget and mistyped requests refused from the
   estimate (target < 2 s each), the page and the menu answered while heavy simulations run
   (target < 1 s each), and Ctrl-C under load to exit (target < 2 s). Medians of ``--repeat`` runs.

Run it on a quiet machine; it prints each figure beside its target and the ratio.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HEAVY = {"policies": ["klucb"], "k": 10, "runs": 200, "steps": 1000}
REFUSED = [
    ("/api/bandit", {"policies": ["klucb"], "k": 1000, "runs": 200, "steps": 1000}),
    ("/api/plan", {"model": "random:2000x4x2000", "method": "lp"}),
    ("/api/plan", {"model": "random:1000000x4x10"}),
    ("/api/learn", {"model": "Taxi-v4", "steps": 1_000_000, "frames": 1000}),
]


def line(name: str, seconds: float, target: float) -> dict:
    verdict = "met" if seconds < target else "MISSED"
    print(f"{name:<58} {seconds:8.3f} s   target < {target:g} s   {target / seconds:6.1f}x margin  {verdict}")
    return {"name": name, "seconds": seconds, "target_s": target, "met": seconds < target}


def quadratic(config: dict, seed: int) -> dict:
    return {"v": float(config["x"]) ** 2}


def refusals(repeat: int) -> list[dict]:
    import bellkit as bk
    from bellkit.experiments import sweep
    from bellkit.seeding import MAX_SEEDS

    out = []
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        with contextlib.suppress(ValueError):
            bk.q_learning(bk.examples.robot_line(), steps=10, seeds=10 * MAX_SEEDS)
        times.append(time.perf_counter() - t0)
    out.append(line("q_learning(seeds=10**7) refused", statistics.median(times), 10.0))
    with tempfile.TemporaryDirectory() as d:
        res = sweep(
            quadratic,
            {"x": [float(i) for i in range(300)]},
            seeds=2,
            store=Path(d) / "r.sqlite",
            workers=1,
        )
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            res._repr_html_()
            times.append(time.perf_counter() - t0)
    out.append(line("a 300-configuration sweep's HTML card", statistics.median(times), 1.0))
    return out


class View:
    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "bellkit", "view", "--no-browser", "--port", "0"],
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        for text in self.proc.stderr:
            found = re.search(r"serving http://127\.0\.0\.1:(\d+)", text)
            if found:
                self.port = int(found.group(1))
                return
        raise RuntimeError("bellkit view did not start")

    def open(self, method: str, path: str, body: dict | None = None) -> socket.socket:
        data = json.dumps(body).encode() if body is not None else b""
        head = (
            f"{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{self.port}\r\nConnection: close\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(data)}\r\n\r\n"
        )
        sock = socket.create_connection(("127.0.0.1", self.port), timeout=120)
        sock.sendall(head.encode() + data)
        return sock

    def request(self, method: str, path: str, body: dict | None = None) -> int:
        sock = self.open(method, path, body)
        data = b""
        while chunk := sock.recv(65536):
            data += chunk
        sock.close()
        return int(data.split(b" ", 2)[1])


def view(repeat: int) -> list[dict]:
    refused, under_load, stops = [], [], []
    for _ in range(repeat):
        srv = View()
        for path, body in REFUSED:
            t0 = time.perf_counter()
            assert srv.request("POST", path, body) == 400
            refused.append(time.perf_counter() - t0)
        threads = [
            threading.Thread(target=srv.request, args=("POST", "/api/bandit", HEAVY)) for _ in range(4)
        ]
        for t in threads:
            t.start()
        time.sleep(0.5)
        for path in ("/api/models", "/", "/static/app.js"):
            t0 = time.perf_counter()
            assert srv.request("GET", path) == 200
            under_load.append(time.perf_counter() - t0)
        socks = [srv.open("POST", "/api/bandit", HEAVY) for _ in range(4)]
        time.sleep(1.0)
        t0 = time.perf_counter()
        srv.proc.send_signal(signal.SIGINT)
        srv.proc.wait(timeout=120)
        stops.append(time.perf_counter() - t0)
        for sock in socks:
            sock.close()
        for t in threads:
            t.join(120)
    return [
        line("view: an over-budget request refused (median)", statistics.median(refused), 2.0),
        line("view: page, menu, script under load (median)", statistics.median(under_load), 1.0),
        line("view: page, menu, script under load (slowest)", max(under_load), 1.0),
        line("view: Ctrl-C to exit under load (median)", statistics.median(stops), 2.0),
    ]


DRIVERS = {
    "explore": ["explore", "riverswim", "--agents", "mbie,psrl,ucrl2", "--steps", "2000000", "--seeds", "64"],
    "learn": ["learn", "q_learning", "FrozenLake-v1", "--steps", "50000000", "--seeds", "16"],
    "dqn train --compiled": [
        "dqn",
        "train",
        "CartPole-v1",
        "--compiled",
        "--seeds",
        "4",
        "--steps",
        "200000",
    ],
    "sweep (2 worker processes)": ["sweep", "big.toml", "--workers", "2", "--no-progress"],
    "collect": ["collect", "FrozenLake-v1", "--steps", "50000000", "--out", "c.npz"],
    "ope (bootstrap)": ["ope", "logged.npz", "--policy", "optimal.npz", "--interval", "bootstrap"],
    "bandit testbed": ["bandit", "testbed", "--runs", "20000", "--steps", "10000"],
    "solve random:2000000x4x10": ["solve", "random:2000000x4x10", "--tol", "1e-12"],
}
SWEEP = """name = "big"
algorithm = "q_learning"
env = "FrozenLake-v1"
seeds = 8
metric = "greedy_value"
[fixed]
steps = 20000000
[grid]
alpha = ["0.05", "0.2"]
"""


def _inputs(folder: Path) -> None:
    """The files the commands above read: a sweep file, a logged dataset and a target policy."""
    (folder / "big.toml").write_text(SWEEP)
    for args in (
        ["collect", "FrozenLake-v1", "--steps", "200000", "--out", "logged.npz"],
        ["solve", "FrozenLake-v1", "--gamma", "0.9", "--out", "optimal.npz"],
    ):
        subprocess.run([sys.executable, "-m", "bellkit", *args], cwd=folder, check=True, capture_output=True)


def ctrl_c(repeat: int, after: float = 12.0) -> list[dict]:
    out = []
    folder = Path(tempfile.mkdtemp(prefix="bellkit-ctrl-c-"))
    _inputs(folder)
    for name, args in DRIVERS.items():
        times = []
        for _ in range(repeat):
            proc = subprocess.Popen(
                [sys.executable, "-m", "bellkit", *args],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                cwd=folder,
            )
            time.sleep(after)
            proc.send_signal(signal.SIGINT)
            t0 = time.perf_counter()
            _, err = proc.communicate(timeout=600)
            times.append(time.perf_counter() - t0)
            assert proc.returncode == 130, (name, proc.returncode, err[-500:])
        out.append(line(f"Ctrl-C to exit: {name}", statistics.median(times), 2.0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="refusals,ctrl-c,view")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    machine = {"cpu": platform.processor(), "cores": os.cpu_count(), "python": platform.python_version()}
    print(f"machine: {machine}; load average {os.getloadavg()[0]:.2f}")
    results: list[dict] = []
    parts = set(args.parts.split(","))
    if "refusals" in parts:
        results += refusals(args.repeat)
    if "ctrl-c" in parts:
        results += ctrl_c(max(1, args.repeat // 2))
    if "view" in parts:
        results += view(args.repeat)
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine, "results": results}, indent=1) + "\n")


if __name__ == "__main__":
    main()
