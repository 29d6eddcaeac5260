"""The labelling page's HTTP server: Starlette on uvicorn, in a background thread of the run.

Routes (every request needs `?token=<the run's token>`, else 403):
    GET  /                 the page (pbrl/human/static/index.html; its assets below)
    GET  /app.js, /style.css
    GET  /api/state?since=V   what the page shows; waits up to 20 s for a version > V (long poll)
    POST /api/answer       JSON {query_id, label, labeler}: 200, 409 (stale or repeated), 422 (malformed)

The socket is bound before the server starts, so a port in use or a host that cannot be bound
is a BindError naming the key, before any compute.
"""

from __future__ import annotations

import asyncio
import json
import secrets
import threading
from importlib import resources
from pathlib import Path

import uvicorn
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route

from pbrl.human.net import BindError, bind
from pbrl.human.session import Conflict, Invalid, Session

__all__ = ["BindError", "LabelServer", "app", "bind"]

STATIC = Path(str(resources.files("pbrl.human") / "static"))
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8"}
LONG_POLL_S = 20.0


def _asset(name: str, token: str) -> Response:
    path = STATIC / name
    body = path.read_text(encoding="utf-8")
    if name == "index.html":
        body = body.replace("__TOKEN__", token)
    return Response(body, media_type=_TYPES[path.suffix], headers={"Cache-Control": "no-store"})


class TokenGate:
    """ASGI middleware: any request without the run's token (query `token` or header
    X-PBRL-Token) gets 403, before routing."""

    def __init__(self, app, token: str):
        self.app, self.token = app, token.encode()

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            request = Request(scope)
            given = request.query_params.get("token", "") or request.headers.get("x-pbrl-token", "")
            if not secrets.compare_digest(given.encode(), self.token):
                response = PlainTextResponse("403: this page needs the run's token (the full URL the run printed)", status_code=403)
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


def app(session: Session, token: str) -> Starlette:
    changed: dict[str, asyncio.Event] = {}

    def notify() -> None:  # in the server's event loop
        event = changed.pop("event", None)
        if event is not None:
            event.set()

    async def page(request: Request) -> Response:
        return _asset("index.html", token)

    async def asset(request: Request) -> Response:
        return _asset(request.url.path.lstrip("/"), token)

    async def state(request: Request) -> Response:
        try:
            since = int(request.query_params.get("since", "-1"))
        except ValueError:
            return JSONResponse({"error": "since must be an integer"}, status_code=422)
        event = changed.setdefault("event", asyncio.Event())
        if session.version <= since and not session.done:
            try:
                await asyncio.wait_for(event.wait(), LONG_POLL_S)
            except asyncio.TimeoutError:
                pass
        return JSONResponse(session.state(), headers={"Cache-Control": "no-store"})

    async def answer(request: Request) -> Response:
        try:
            body = json.loads(await request.body())
            reply = session.submit(body)
        except (ValueError, Invalid) as err:
            return JSONResponse({"error": str(err)}, status_code=422)
        except Conflict as err:
            return JSONResponse({"error": str(err)}, status_code=409)
        return JSONResponse({"ok": True, "label": reply.label, "response_s": reply.response_s})

    application = Starlette(
        routes=[
            Route("/", page),
            Route("/app.js", asset),
            Route("/style.css", asset),
            Route("/api/state", state),
            Route("/api/answer", answer, methods=["POST"]),
        ],
        middleware=[Middleware(TokenGate, token=token)],
    )
    application.state.notify = notify
    return application


class LabelServer:
    """Serves `session` on (host, port) from a daemon thread until `close()`; `url` has the token."""

    def __init__(self, session: Session, host: str = "127.0.0.1", port: int = 0, host_key: str = "teacher.host", port_key: str = "teacher.port"):
        self.session = session
        self.token = secrets.token_urlsafe(16)
        self._sock = bind(host, port, host_key, port_key)
        self.host, self.port = host, self._sock.getsockname()[1]
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{self.port}/?token={self.token}"
        self._app = app(session, self.token)
        config = uvicorn.Config(self._app, log_level="warning", access_log=False, lifespan="off", timeout_graceful_shutdown=1)
        self._server = uvicorn.Server(config)
        self._loop: asyncio.AbstractEventLoop | None = None
        started = threading.Event()

        async def serve() -> None:
            self._loop = asyncio.get_running_loop()
            started.set()
            await self._server.serve(sockets=[self._sock])

        def wake() -> None:
            if self._loop is not None and not self._loop.is_closed():
                self._loop.call_soon_threadsafe(self._app.state.notify)

        session.on_change = wake
        self._thread = threading.Thread(target=lambda: asyncio.run(serve()), name="pbrl-label-server", daemon=True)
        self._thread.start()
        started.wait(10)

    def close(self) -> None:
        self._server.should_exit = True
        wake = self.session.on_change
        wake()
        self._thread.join(5)
        self._sock.close()

    def __enter__(self) -> "LabelServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
