"""The explorer's web server: Starlette routes over :mod:`bellkit.view.api`, served by uvicorn.

- ``GET /`` the page, ``GET /static/...`` its script and style (from the package: no CDN, works
  offline), ``GET /api/models`` the menu, ``POST /api/plan``, ``/api/learn``, ``/api/bandit``.
- Bodies are parsed as strict JSON (``NaN`` and ``Infinity`` are refused) and answers are strict
  RFC 8259. A bad request gets ``400 {"error": ..., "field": ...}`` naming the field; an unknown
  path 404, a wrong method 405; nothing a request sends stops the server.
- The work of a request runs in a worker thread, so one slow plan does not block the page.
"""

from __future__ import annotations

import json
import socket
import sys
import threading
import time
import webbrowser
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bellkit.view import api

__all__ = ["STATIC", "bind", "create_app", "serve"]

#: The page's files, shipped inside the package.
STATIC = Path(__file__).resolve().parent / "static"
#: The largest request body accepted (a rewards table of 20,000 pairs fits easily).
MAX_BODY = 2_000_000


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (RFC 8259 has no NaN or Infinity)")


def _dumps(data: Any) -> bytes:
    return json.dumps(data, allow_nan=False, separators=(",", ":")).encode()


def create_app(model: str | None = None) -> Any:
    """The Starlette application; ``model`` is the one the page opens with.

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

    def answer(data: Any, status: int = 200) -> Response:
        return Response(
            _dumps(data),
            status_code=status,
            media_type="application/json",
            headers={"Cache-Control": "no-store"},
        )

    def error(status: int, message: str, field: str | None = None) -> Response:
        return answer({"error": message, "field": field}, status)

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def models(request: Request) -> Response:
        data = await run_in_threadpool(api.models, model)
        data["initial"] = model or api.MODELS[0].name
        return answer(data)

    async def post(request: Request) -> Response:
        name = request.path_params["name"]
        handler: Callable[[Any], dict[str, Any]] | None = api.POST_ROUTES.get(name)
        if handler is None:
            return error(404, f"no endpoint /api/{name}; POST /api/plan, /api/learn or /api/bandit")
        if request.method != "POST":
            response = error(405, f"/api/{name} takes POST with a JSON body, not {request.method}")
            response.headers["Allow"] = "POST"
            return response
        raw = await request.body()
        if len(raw) > MAX_BODY:
            return error(413, f"the request body is {len(raw):,} bytes; at most {MAX_BODY:,}")
        try:
            body = json.loads(raw or b"{}", parse_constant=_reject_constant)
        except ValueError as exc:  # JSONDecodeError and our NaN refusal
            return error(400, f"the body is not valid JSON: {exc}")
        try:
            return answer(await run_in_threadpool(handler, body))
        except api.RequestError as exc:
            return error(400, str(exc), exc.field)
        except ValueError as exc:  # a library check the request tripped (same messages as the CLI)
            return error(400, str(exc))

    async def not_found(request: Request, exc: Exception) -> Response:
        status = exc.status_code if isinstance(exc, HTTPException) else 500
        detail = exc.detail if isinstance(exc, HTTPException) else "internal error"
        if not request.url.path.startswith("/api/") and status == 404:
            return Response("not found", status_code=404, media_type="text/plain")
        return error(status, f"{detail}: {request.method} {request.url.path}")

    async def crashed(request: Request, exc: Exception) -> Response:
        return error(500, f"internal error ({type(exc).__name__}: {exc}); please report it")

    return Starlette(
        routes=[
            Route("/", index),
            Route("/api/models", models, methods=["GET"]),
            Route("/api/{name}", post, methods=["GET", "POST", "PUT", "DELETE", "PATCH"]),
            Mount("/static", StaticFiles(directory=STATIC), name="static"),
        ],
        exception_handlers={HTTPException: not_found, Exception: crashed},
    )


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
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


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
    app = create_app(model)
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on")
    server = uvicorn.Server(config)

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
