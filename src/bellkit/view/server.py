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
import socket
import sys
import threading
import time
import webbrowser
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bellkit.view import api
from bellkit.view.pool import (
    QUEUE,
    TIME_LIMIT_S,
    WORKERS,
    AbandonedError,
    BusyError,
    WorkerPool,
    answer_json,
    error_body,
    reject_constant,
)

if TYPE_CHECKING:
    from starlette.responses import Response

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


# ---------------------------------------------------------------------- the worker processes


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
        body = error_body(message)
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


def _raw(content: bytes, status: int = 200, headers: dict[str, str] | None = None) -> Response:
    """A JSON response that is never cached."""
    from starlette.responses import Response

    return Response(
        content,
        status_code=status,
        media_type="application/json",
        headers={"Cache-Control": "no-store", **(headers or {})},
    )


def _answer(data: Any, status: int = 200) -> Response:
    return _raw(answer_json(data), status)


def _error(status: int, message: str, field: str | None = None) -> Response:
    return _answer({"error": message, "field": field}, status)


@dataclass(frozen=True)
class _Refusal:
    """Why a request's body is refused: the status and the message."""

    status: int
    message: str


async def _json_body(request: Any) -> Any:
    """The request's JSON body, read as a stream and stopped past :data:`MAX_BODY`, or a :class:`_Refusal`."""
    from starlette.requests import ClientDisconnect

    chunks, size = [], 0
    try:
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY:
                return _Refusal(413, f"the request body is over {MAX_BODY:,} bytes")
            chunks.append(chunk)
    except ClientDisconnect:
        return _Refusal(400, "the client went away while sending the body")
    try:
        return json.loads(b"".join(chunks) or b"{}", parse_constant=reject_constant)
    except ValueError as exc:  # JSONDecodeError and our NaN refusal
        return _Refusal(400, f"the body is not valid JSON: {exc}")
    except RecursionError:
        return _Refusal(400, "the body nests arrays or objects too deeply")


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
    from starlette.requests import Request
    from starlette.responses import FileResponse, Response
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    workers = pool if pool is not None else WorkerPool()

    answer, raw, error = _answer, _raw, _error

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    menu: dict[str, Any] = {}

    async def models(request: Request) -> Response:
        if not menu:  # the menu's models are small and fixed: built once, then answered at once
            menu.update(await run_in_threadpool(api.models, model))
            menu["initial"] = model or api.MODELS[0].name
        return answer(menu)

    async def post(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in api.POST_ROUTES:
            return error(404, f"no endpoint /api/{name}; POST /api/plan, /api/learn or /api/bandit")
        if request.method != "POST":
            response = error(405, f"/api/{name} takes POST with a JSON body, not {request.method}")
            response.headers["Allow"] = "POST"
            return response
        body = await _json_body(request)
        if isinstance(body, _Refusal):
            return error(body.status, body.message)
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
            return raw(error_body(message), 503, {"Retry-After": "1"})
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
