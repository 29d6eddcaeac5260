"""The labelling page's HTTP server: Starlette on uvicorn, in a background thread of the run.

Routes (every request needs `?token=<the run's token>`, else 403, and a Host header naming the
address the page is bound to, else 403: a page of another site that a DNS rebinding points at
127.0.0.1 is refused):
    GET  /                 the page (pbrl/feedback/human/static/index.html; its assets below)
    GET  /app.js, /style.css
    GET  /api/state?since=V   what the page shows; waits up to 20 s for a version > V (long poll)
    POST /api/answer       JSON {query_id, label, labeler}: 200 (recorded: after the run confirmed it
                           written and flushed, where it asks for that: Session.confirm_s), 409 (stale or
                           repeated), 422 (malformed, a string that is not UTF-8, or nested deeper than
                           Python's parser allows), 413 (a body over MAX_BODY bytes, refused before more
                           than that is read), 503 (the run is stopping, or never confirmed the record)

No request, whatever it holds, makes the server print a traceback: an unexpected error is a plain 500.

The socket is bound before the server starts, so a port in use or a host that cannot be bound
is a BindError naming the key, before any compute.
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import secrets
import socket
import threading
from importlib import resources
from pathlib import Path

import uvicorn
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import JSONResponse, PlainTextResponse, Response
from starlette.routing import Route

from pbrl.feedback.human.session import Conflict, Invalid, Session, Unavailable
from pbrl.net import BindError, bind

__all__ = ["BindError", "LabelServer", "app", "bind"]

STATIC = Path(str(resources.files("pbrl.feedback.human") / "static"))
_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
}
LONG_POLL_S = 20.0
MAX_BODY = 64 * 1024  # bytes of a request body; an answer is well under 200


class BodyTooLarge(ValueError):
    pass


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
                response = PlainTextResponse(
                    "403: this page needs the run's token (the full URL the run printed)", status_code=403
                )
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


def _host_name(header: str) -> str:
    """The host part of a Host header ("[::1]:8000" -> "::1", "Example.org.:80" -> "example.org")."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1 : header.find("]")] if "]" in header else header
    return (header.rsplit(":", 1)[0] if header.count(":") == 1 else header).rstrip(".")


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def allowed_hosts(host: str) -> tuple[set[str], bool]:
    """The Host names a page bound to `host` answers to, and whether any IP literal also is (a wildcard bind).
    A loopback address also answers to `localhost` and the other loopback literals; the port is not checked
    (an ssh forward may use another one)."""
    name = _host_name(host) if host.startswith("[") else host.strip().lower().rstrip(".")
    names = {name}
    loopback = name == "localhost" or (_is_ip(name) and ipaddress.ip_address(name).is_loopback)
    wildcard = name in ("", "0.0.0.0", "::")
    if loopback or wildcard:
        names |= {"localhost", "127.0.0.1", "::1"}
    if wildcard:
        names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
    return names, wildcard


class Guard:
    """ASGI middleware, outermost: a Host header that does not name the bound address gets 403
    (DNS rebinding), and an error no route handled becomes a plain 500 with nothing printed."""

    def __init__(self, app, host: str):
        self.app = app
        self.names, self.any_ip = allowed_hosts(host)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        given = _host_name(Request(scope).headers.get("host", ""))
        if not (given in self.names or (self.any_ip and _is_ip(given))):
            response = PlainTextResponse("403: this page answers only at the address the run printed", status_code=403)
            return await response(scope, receive, send)
        started = False

        async def tracked(message):
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, tracked)
        except Exception:
            if not started:
                await PlainTextResponse("500: the page could not answer this request", status_code=500)(
                    scope, receive, send
                )


async def _read_body(request: Request) -> bytes:
    """The request body, refused (BodyTooLarge) as soon as it exceeds MAX_BODY bytes."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_BODY:
        raise BodyTooLarge(f"the body is {declared} bytes; at most {MAX_BODY}")
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY:
            raise BodyTooLarge(f"the body exceeds {MAX_BODY} bytes")
    return bytes(body)


def app(session: Session, token: str, host: str = "127.0.0.1") -> Starlette:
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
            body = json.loads(await _read_body(request))
            reply = await run_in_threadpool(session.submit, body)  # it may wait for the record: not in the event loop
        except BodyTooLarge as err:
            return JSONResponse({"error": str(err)}, status_code=413)
        except RecursionError:
            return JSONResponse({"error": "the JSON is nested too deep"}, status_code=422)
        except (ValueError, TypeError, Invalid) as err:  # ValueError: malformed JSON or bytes that are not UTF-8
            return JSONResponse({"error": str(err)[:200]}, status_code=422)
        except Conflict as err:
            return JSONResponse({"error": str(err)}, status_code=409)
        except Unavailable as err:
            return JSONResponse({"error": str(err)}, status_code=503)
        return JSONResponse({"ok": True, "label": reply.label, "response_s": reply.response_s})

    application = Starlette(
        routes=[
            Route("/", page),
            Route("/app.js", asset),
            Route("/style.css", asset),
            Route("/api/state", state),
            Route("/api/answer", answer, methods=["POST"]),
        ],
        middleware=[Middleware(Guard, host=host), Middleware(TokenGate, token=token)],
    )
    application.state.notify = notify
    return application


class LabelServer:
    """Serves `session` on (host, port) from a daemon thread until `close()`; `url` has the token."""

    def __init__(
        self,
        session: Session,
        host: str = "127.0.0.1",
        port: int = 0,
        host_key: str = "teacher.host",
        port_key: str = "teacher.port",
    ):
        self.session = session
        self.token = secrets.token_urlsafe(16)
        self._sock = bind(host, port, host_key, port_key)
        self.host, self.port = host, self._sock.getsockname()[1]
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{self.port}/?token={self.token}"
        self._app = app(session, self.token, host)
        config = uvicorn.Config(
            self._app, log_level="warning", access_log=False, lifespan="off", timeout_graceful_shutdown=1
        )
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

    def __enter__(self) -> LabelServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
