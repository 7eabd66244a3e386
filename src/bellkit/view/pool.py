"""The explorer's work in worker processes, so that no request can hold the server.

A bounded pool: a request waits for a worker or is answered 503 when the queue is full, and a
worker is killed when its client goes away or it passes its time limit.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from typing import Any

from bellkit._json import dumps
from bellkit.view import api

__all__ = ["AbandonedError", "BusyError", "WorkerPool"]


#: Worker processes: requests computed at once.
WORKERS = 2


#: Requests that may wait for a worker; beyond them the server answers 503.
QUEUE = 6


#: Wall-clock seconds a request may run before its worker is killed (the budget is 10 s of work).
TIME_LIMIT_S = 60.0


def reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (RFC 8259 has no NaN or Infinity)")


def answer_json(data: Any) -> bytes:
    return dumps(data, separators=(",", ":")).encode()


def error_body(message: str, field: str | None = None) -> bytes:
    return answer_json({"error": message, "field": field})


def _compute(name: str, body: Any) -> tuple[int, bytes]:
    """One request, computed: the status and the JSON answer."""
    try:
        return 200, answer_json(api.POST_ROUTES[name](body))
    except api.RequestError as exc:
        return 400, error_body(str(exc), exc.field)
    except ValueError as exc:  # a library check the request tripped (same messages as the CLI)
        return 400, error_body(str(exc))
    except MemoryError:
        return 507, error_body("the request needs more memory than this machine has available")
    except Exception as exc:  # a bug: say so, keep the worker
        return 500, error_body(f"internal error ({type(exc).__name__}: {exc}); please report it")


def _worker_main(conn: Any) -> None:
    """A worker process: compute requests from ``conn`` until it closes (Ctrl-C is the server's)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            name, body = conn.recv()
        except (EOFError, OSError):
            return
        conn.send(_compute(name, body))


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True, name="bellkit-view-worker")
        self.proc.start()
        child.close()

    def kill(self, wait: bool = True) -> None:
        """Stop the process now (a request it is running is lost); ``wait`` reaps it too."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.kill()
            if wait:
                self.proc.join(2)
        with contextlib.suppress(OSError):
            self.conn.close()

    def stop(self, deadline: float) -> None:
        """Wait for an idle worker whose pipe was closed to exit; kill it if it has not by ``deadline``."""
        with contextlib.suppress(OSError, ValueError):
            self.proc.join(max(deadline - time.monotonic(), 0.0))
        if self.proc.is_alive():
            self.kill()


class BusyError(Exception):
    """Every worker is busy and the queue is full."""


class AbandonedError(Exception):
    """The client went away, or the request ran past its time limit (its worker was killed)."""


class WorkerPool:
    """A few worker processes that compute requests; a request's worker can be killed and replaced.

    Args:
        size: Worker processes.
        queue: Requests that may wait for one.
        time_limit: Seconds a request may run before its worker is killed.
    """

    def __init__(self, size: int = WORKERS, queue: int = QUEUE, time_limit: float = TIME_LIMIT_S) -> None:
        method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
        self._ctx = multiprocessing.get_context(method)
        if method == "forkserver":
            self._ctx.set_forkserver_preload(["bellkit.view.api", "numpy", "scipy.sparse"])
        self.size, self.queue, self.time_limit = size, queue, time_limit
        self._idle: list[_Worker] = []
        self._busy: set[_Worker] = set()
        self._lock = threading.Lock()
        self._slots: asyncio.Semaphore | None = None
        self._admitted = 0
        self._closed = False

    def start(self) -> None:
        """Start the workers now (in the background), so the first request does not wait for them."""

        def warm() -> None:
            for _ in range(self.size):
                try:
                    worker = _Worker(self._ctx)
                except OSError as exc:  # out of descriptors or processes: the first request starts one
                    print(
                        f"bellkit view: warning: cannot start a worker yet ({exc.strerror})", file=sys.stderr
                    )
                    return
                with self._lock:
                    if self._closed:
                        worker.kill()
                        return
                    self._idle.append(worker)

        threading.Thread(target=warm, daemon=True, name="bellkit-view-warm").start()

    def _take(self) -> _Worker:
        multiprocessing.active_children()  # reap the workers killed since (no zombies pile up)
        with self._lock:
            while self._idle:
                worker = self._idle.pop()
                if worker.proc.is_alive():
                    self._busy.add(worker)
                    return worker
                worker.kill()
        worker = _Worker(self._ctx)
        with self._lock:
            self._busy.add(worker)
        return worker

    def _give_back(self, worker: _Worker, healthy: bool) -> None:
        with self._lock:
            self._busy.discard(worker)
            if healthy and not self._closed:
                self._idle.append(worker)
                return
        worker.kill(wait=False)  # in the event loop: never wait; _take reaps the dead

    async def run(self, name: str, body: Any, gone: Callable[[], Awaitable[bool]]) -> tuple[int, bytes]:
        """Compute ``POST /api/{name}`` with ``body`` in a worker; ``gone()`` says whether the client left.

        Raises:
            BusyError: When :attr:`size` requests run and :attr:`queue` wait already.
            AbandonedError: When the client left or the time limit passed (the worker was killed).
        """
        if self._closed or self._admitted >= self.size + self.queue:
            raise BusyError
        if self._slots is None:
            self._slots = asyncio.Semaphore(self.size)
        self._admitted += 1
        try:
            async with self._slots:
                if self._closed:
                    raise AbandonedError("the server is stopping")
                if await gone():
                    raise AbandonedError("the client went away before its turn")
                loop = asyncio.get_running_loop()
                worker = await loop.run_in_executor(None, self._take)
                healthy = False
                try:
                    try:
                        if self._closed:  # stopped while the worker was being found
                            raise AbandonedError("the server is stopping")
                        worker.conn.send((name, body))
                        await self._wait(worker, gone)
                        status, answer = worker.conn.recv()
                    except (EOFError, OSError):  # the worker was killed under the request
                        why = "the server is stopping" if self._closed else "the worker process died"
                        raise AbandonedError(why) from None
                    healthy = True
                    return status, answer
                finally:
                    self._give_back(worker, healthy)
        finally:
            self._admitted -= 1

    async def _wait(self, worker: _Worker, gone: Callable[[], Awaitable[bool]]) -> None:
        loop = asyncio.get_running_loop()
        ready = loop.create_future()
        fd = worker.conn.fileno()

        def wake() -> None:
            if not ready.done():
                ready.set_result(None)

        loop.add_reader(fd, wake)
        deadline = loop.time() + self.time_limit
        try:
            while True:
                try:
                    await asyncio.wait_for(asyncio.shield(ready), timeout=0.1)
                    return
                except TimeoutError:
                    if self._closed:
                        raise AbandonedError("the server is stopping") from None
                    if not worker.proc.is_alive():
                        raise AbandonedError("the worker process died (out of memory?)") from None
                    if await gone():
                        raise AbandonedError("the client went away") from None
                    if loop.time() > deadline:
                        raise AbandonedError(f"the request ran past {self.time_limit:g} s") from None
        finally:
            loop.remove_reader(fd)

    def abort(self) -> None:
        """Stop taking requests and kill the busy workers: running requests end at once (Ctrl-C)."""
        with self._lock:
            self._closed = True
            busy = list(self._busy)
        for worker in busy:
            worker.kill(wait=False)  # from the signal handler: no waiting; close() reaps them

    def close(self) -> None:
        """Kill every worker (running requests then end as abandoned)."""
        with self._lock:
            self._closed = True
            idle, busy = list(self._idle), list(self._busy)
            self._idle.clear()
        for worker in busy:
            worker.kill()
        for worker in idle:  # closing the pipe tells an idle worker to exit...
            with contextlib.suppress(OSError):
                worker.conn.close()
        deadline = time.monotonic() + 0.3
        for worker in idle:  # ...which it does at once; one that does not is killed
            worker.stop(deadline)
