"""The explorer's web server: Starlette routes over :mod:`bellkit.view.api`, served by uvicorn.

- ``GET /`` the page, ``GET /static/...`` its script and style (from the package: no CDN, works
  offline), ``GET /api/models`` the menu, ``POST /api/plan``, ``/api/learn``, ``/api/bandit``.
- Only the user's own browser is served: the ``Host`` header must name the bound address
  (``127.0.0.1``, ``localhost`` or the ``--host`` given, with the port), a request from another
  page's ``Origin`` is refused, and a POST must be ``Content-Type: application/json`` (which a
  foreign page cannot send without a CORS preflight, and none is ever granted). This closes DNS
  rebinding and cross-site requests.
- Bodies are read as a stream and cut off past :data:`MAX_BODY` bytes, then parsed as strict JSON
  (``NaN`` and ``Infinity`` are refused); answers are strict RFC 8259. A bad request gets
  ``400 {"error": ..., "field": ...}`` naming the field; an unknown path 404, a wrong method 405.
- The work of a request runs in a small pool of worker processes (:class:`WorkerPool`), never in
  the server's own process: the page, ``/api/models`` and the other requests answer at once while
  a plan runs. At most :data:`WORKERS` requests run and :data:`QUEUE` wait; more get ``503`` with
  ``Retry-After``. A request whose client goes away, or that runs past :data:`TIME_LIMIT_S`, has
  its worker killed (and replaced). Ctrl-C stops the server within about a second.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import multiprocessing
import signal
import socket
import sys
import threading
import time
import webbrowser
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any

from bellkit._json import dumps
from bellkit.view import api

__all__ = [
    "MAX_BODY",
    "QUEUE",
    "STATIC",
    "TIME_LIMIT_S",
    "WORKERS",
    "WorkerPool",
    "bind",
    "create_app",
    "serve",
]

#: The page's files, shipped inside the package.
STATIC = Path(__file__).resolve().parent / "static"
#: The largest request body accepted (a rewards table of 20,000 pairs fits easily).
MAX_BODY = 2_000_000
#: Worker processes: requests computed at once.
WORKERS = 2
#: Requests that may wait for a worker; beyond them the server answers 503.
QUEUE = 6
#: Wall-clock seconds a request may run before its worker is killed (the budget is 10 s of work).
TIME_LIMIT_S = 60.0


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (RFC 8259 has no NaN or Infinity)")


def _dumps(data: Any) -> bytes:
    return dumps(data, separators=(",", ":")).encode()


def _error_body(message: str, field: str | None = None) -> bytes:
    return _dumps({"error": message, "field": field})


# ---------------------------------------------------------------------- the worker processes
def _compute(name: str, body: Any) -> tuple[int, bytes]:
    """One request, computed: the status and the JSON answer."""
    try:
        return 200, _dumps(api.POST_ROUTES[name](body))
    except api.RequestError as exc:
        return 400, _error_body(str(exc), exc.field)
    except ValueError as exc:  # a library check the request tripped (same messages as the CLI)
        return 400, _error_body(str(exc))
    except MemoryError:
        return 507, _error_body("the request needs more memory than this machine has available")
    except Exception as exc:  # a bug: say so, keep the worker
        return 500, _error_body(f"internal error ({type(exc).__name__}: {exc}); please report it")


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


# ---------------------------------------------------------------------- who may ask
def allowed_hosts(host: str, port: int) -> frozenset[str] | None:
    """The ``Host`` header values that name this server, or ``None`` (any) when bound to every address."""
    if host in ("0.0.0.0", "::", ""):
        return None
    names = {"127.0.0.1", "localhost", "[::1]", f"[{host}]" if ":" in host else host}
    return frozenset({*names, *(f"{n}:{port}" for n in names)})


class Guard:
    """ASGI middleware: only requests from this server's own page, with a JSON body that fits.

    Refuses, before any route runs: a ``Host`` that does not name the bound address (403), an
    ``Origin`` other than the server's own (403), a POST that is not ``application/json`` (415), and
    a declared ``Content-Length`` over :data:`MAX_BODY` (413).
    """

    def __init__(self, app: Any, hosts: frozenset[str] | None) -> None:
        self.app, self.hosts = app, hosts

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        refusal = self._refusal(scope["method"], headers)
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, message = refusal
        body = _error_body(message)
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    def _refusal(self, method: str, headers: dict[str, str]) -> tuple[int, str] | None:
        host = headers.get("host", "").lower()
        if self.hosts is not None and host not in self.hosts:
            shown = sorted(h for h in self.hosts if ":" in h and not h.startswith("["))
            return 403, f"Host {host!r} is not this server; the explorer answers only {', '.join(shown)}"
        origin = headers.get("origin")
        if origin is not None and origin.lower() != f"http://{host}":
            return 403, f"requests from other pages (Origin {origin!r}) are refused; open http://{host}/"
        if method == "POST":
            kind = headers.get("content-type", "").split(";")[0].strip().lower()
            if kind != "application/json":
                return 415, f"a POST body must be Content-Type: application/json, got {kind or 'none'!r}"
            length = headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
                return 413, f"the request body is {length} bytes; at most {MAX_BODY:,}"
        return None


def create_app(
    model: str | None = None, hosts: frozenset[str] | None = None, pool: WorkerPool | None = None
) -> Any:
    """The Starlette application; ``model`` is the one the page opens with.

    Args:
        model: The model the page opens with.
        hosts: The ``Host`` values accepted (:func:`allowed_hosts`); ``None`` accepts any.
        pool: The worker processes; by default one of :data:`WORKERS`, started with the app and
            stopped with it.

    Raises:
        ModuleNotFoundError: Without the ``view`` extra (starlette).
    """
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException
    from starlette.requests import ClientDisconnect, Request
    from starlette.responses import FileResponse, Response
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    workers = pool if pool is not None else WorkerPool()

    def answer(data: Any, status: int = 200) -> Response:
        return raw(_dumps(data), status)

    def raw(content: bytes, status: int = 200, headers: dict[str, str] | None = None) -> Response:
        return Response(
            content,
            status_code=status,
            media_type="application/json",
            headers={"Cache-Control": "no-store", **(headers or {})},
        )

    def error(status: int, message: str, field: str | None = None) -> Response:
        return answer({"error": message, "field": field}, status)

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    menu: dict[str, Any] = {}

    async def models(request: Request) -> Response:
        if not menu:  # the menu's models are small and fixed: built once, then answered at once
            menu.update(await run_in_threadpool(api.models, model))
            menu["initial"] = model or api.MODELS[0].name
        return answer(menu)

    async def read_body(request: Request) -> bytes | None:
        """The body, read as a stream; ``None`` once it passes :data:`MAX_BODY` (reading stops)."""
        chunks, size = [], 0
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY:
                return None
            chunks.append(chunk)
        return b"".join(chunks)

    async def post(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in api.POST_ROUTES:
            return error(404, f"no endpoint /api/{name}; POST /api/plan, /api/learn or /api/bandit")
        if request.method != "POST":
            response = error(405, f"/api/{name} takes POST with a JSON body, not {request.method}")
            response.headers["Allow"] = "POST"
            return response
        try:
            raw_body = await read_body(request)
        except ClientDisconnect:
            return error(400, "the client went away while sending the body")
        if raw_body is None:
            return error(413, f"the request body is over {MAX_BODY:,} bytes")
        try:
            body = json.loads(raw_body or b"{}", parse_constant=_reject_constant)
        except ValueError as exc:  # JSONDecodeError and our NaN refusal
            return error(400, f"the body is not valid JSON: {exc}")
        except RecursionError:
            return error(400, "the body nests arrays or objects too deeply")
        try:
            status, content = await workers.run(name, body, request.is_disconnected)
        except asyncio.CancelledError:
            # uvicorn cancels what is still running when it stops (Ctrl-C); the worker is gone
            # already, and this answer ends the request instead of a logged traceback
            return error(503, "the server is stopping")
        except BusyError:
            message = (
                f"the explorer is busy ({workers.size} requests running, {workers.queue} waiting); retry"
            )
            return raw(_error_body(message), 503, {"Retry-After": "1"})
        except AbandonedError as exc:
            return error(503, f"the request was stopped: {exc}")
        return raw(content, status)

    async def not_found(request: Request, exc: Exception) -> Response:
        status = exc.status_code if isinstance(exc, HTTPException) else 500
        detail = exc.detail if isinstance(exc, HTTPException) else "internal error"
        if not request.url.path.startswith("/api/") and status == 404:
            return Response("not found", status_code=404, media_type="text/plain")
        return error(status, f"{detail}: {request.method} {request.url.path}")

    async def crashed(request: Request, exc: Exception) -> Response:
        return error(500, f"internal error ({type(exc).__name__}: {exc}); please report it")

    @contextlib.asynccontextmanager
    async def lifespan(app: Any) -> AsyncIterator[None]:
        workers.start()
        try:
            yield
        finally:
            workers.close()

    app = Starlette(
        routes=[
            Route("/", index),
            Route("/api/models", models, methods=["GET"]),
            Route("/api/{name}", post, methods=["GET", "POST", "PUT", "DELETE", "PATCH"]),
            Mount("/static", StaticFiles(directory=STATIC), name="static"),
        ],
        exception_handlers={HTTPException: not_found, Exception: crashed},
        lifespan=lifespan,
    )
    return Guard(app, hosts)


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: any free port).

    Raises:
        OSError: When the address is taken or cannot be bound (the message names it).
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise OSError(exc.errno, f"cannot listen on {host}:{port}: {exc.strerror}") from None
    sock.listen(accept_backlog())
    sock.set_inheritable(True)
    return sock


#: Seconds a connection may take to send a request's head (and to start the next one after a
#: response); a client that trickles a header byte by byte is closed then.
HEADER_TIMEOUT_S = 10.0
#: Seconds an idle keep-alive connection stays open.
KEEP_ALIVE_S = 5
#: File descriptors kept free for everything else the server opens (workers' pipes, files).
RESERVED_FDS = 64
#: At most one line a minute about failed accepts (the accept loop retries every second).
_ACCEPT_NOTE_EVERY_S = 60.0


def _nofile() -> int:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    except (ImportError, ValueError, OSError):  # pragma: no cover - not a POSIX system
        return 1024
    return 1 << 20 if soft == resource.RLIM_INFINITY or soft <= 0 else int(soft)


def accept_backlog() -> int:
    """The listen backlog, which is also how many connections asyncio accepts in one burst."""
    return max(8, min(128, _nofile() // 8))


def max_connections() -> int:
    """Open connections the server keeps, at most 1,000.

    Below the descriptor limit (``ulimit -n``, read at start) by :data:`RESERVED_FDS` and by one
    accept burst (:func:`accept_backlog`), so an accept never fails for want of a descriptor.
    """
    return max(8, min(1000, _nofile() - RESERVED_FDS - accept_backlog()))


def bounded_protocol(limit: int) -> type:
    """The HTTP/1.1 protocol of uvicorn, with connections treated as a resource.

    - A connection must send its request head within :data:`HEADER_TIMEOUT_S` of opening (or of
      its previous response); a slow trickle is closed then (uvicorn has no such timeout).
    - At most ``limit`` connections are open: a new one beyond that closes the connection that
      has waited longest without a request, so the page and the menu keep answering while idle
      connections pile up; a connection with a request in progress is never closed for this.
    """
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class BoundedH11(H11Protocol):
        def connection_made(self, transport: Any) -> None:
            self._head_timer: asyncio.TimerHandle | None = None
            self._waiting_since = time.monotonic()
            super().connection_made(transport)
            self._arm()
            if len(self.connections) > limit:
                others: list[Any] = [c for c in self.connections if c is not self]
                idle = [c for c in others if not c._busy()]
                victim = min(idle, key=lambda c: c._waiting_since, default=None)
                if victim is not None:
                    victim.transport.close()
                else:
                    transport.close()  # every connection is working: this one waits its turn

        def _busy(self) -> bool:
            return self.cycle is not None and not self.cycle.response_complete

        def _arm(self) -> None:
            self._disarm()
            self._head_timer = self.loop.call_later(HEADER_TIMEOUT_S, self._head_timeout)

        def _disarm(self) -> None:
            if self._head_timer is not None:
                self._head_timer.cancel()
                self._head_timer = None

        def _head_timeout(self) -> None:
            if not self._busy() and not self.transport.is_closing():
                self.transport.close()

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            if self._busy():
                self._disarm()  # the head arrived: the request's own limits apply now

        def on_response_complete(self) -> None:
            super().on_response_complete()
            self._waiting_since = time.monotonic()
            if not self.transport.is_closing():
                self._arm()

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

    return BoundedH11


def _quiet_accept_errors(loop: asyncio.AbstractEventLoop) -> None:
    """Failed accepts (out of descriptors) say so in one line a minute, not a traceback each."""
    last = [-_ACCEPT_NOTE_EVERY_S]
    default = loop.get_exception_handler()

    def handler(loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        exc = context.get("exception")
        if isinstance(exc, OSError) and "accept" in str(context.get("message", "")):
            now = time.monotonic()
            if now - last[0] >= _ACCEPT_NOTE_EVERY_S:
                last[0] = now
                print(f"bellkit view: warning: cannot accept connections ({exc.strerror})", file=sys.stderr)
            return
        if default is not None:
            default(loop, context)
        else:
            loop.default_exception_handler(context)

    loop.set_exception_handler(handler)


def serve(model: str | None, host: str, port: int, open_browser: bool) -> None:
    """Serve the explorer until Ctrl-C; prints its address on stderr and opens it unless told not to.

    Raises:
        OSError: When ``host:port`` cannot be bound.
        ModuleNotFoundError: Without the ``view`` extra.
    """
    import uvicorn

    sock = bind(host, port)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{sock.getsockname()[1]}/"
    if model:
        url += f"?model={model}"
    if allowed_hosts(host, port) is None:
        print(
            f"bellkit view: warning: listening on {host} opens the explorer to the network: anyone who "
            "can reach this machine can use it (use --host 127.0.0.1 to keep it to this machine)",
            file=sys.stderr,
            flush=True,
        )
    # A worker killed mid-request (its client left, Ctrl-C) cannot release what its libraries
    # allocated; multiprocessing's resource tracker frees it at exit, and need not say so on stderr.
    sys.warnoptions.append("ignore::UserWarning:multiprocessing.resource_tracker")
    pool = WorkerPool()
    app = create_app(model, allowed_hosts(host, sock.getsockname()[1]), pool)
    config = uvicorn.Config(
        app,
        log_level="warning",
        access_log=False,
        lifespan="on",
        timeout_graceful_shutdown=1,
        timeout_keep_alive=KEEP_ALIVE_S,
        http=bounded_protocol(max_connections()),
        backlog=accept_backlog(),
    )

    class _Server(uvicorn.Server):
        async def startup(self, sockets: Any = None) -> None:
            _quiet_accept_errors(asyncio.get_running_loop())
            await super().startup(sockets=sockets)

        def handle_exit(self, sig: int, frame: Any) -> None:
            pool.abort()  # running requests answer 503 now, so the connections close at once
            super().handle_exit(sig, frame)

    server = _Server(config)

    def announce() -> None:
        while not server.started and not server.should_exit:
            time.sleep(0.05)
        if server.started:
            print(f"bellkit view: serving {url} (Ctrl-C to stop)", file=sys.stderr, flush=True)
            if open_browser:
                webbrowser.open(url)

    threading.Thread(target=announce, daemon=True).start()
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
