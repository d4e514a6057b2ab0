"""Refuse requests for a Host this server is not (DNS rebinding), before anything else runs.

An ASGI middleware, not an ``@app.middleware("http")``: it must also see every WebSocket
handshake (``/api/v1/ws`` and the 3D view's ``/viser`` relay).
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import error_body
from .security import foreign_host, host_allowed

STATUS = 421  # Misdirected Request: not a name of this server
# E-stop is accepted from anyone, always (as from a page of another Origin): at worst a stop
ALWAYS = ("POST", "/api/v1/estop")


class HostCheck:
    def __init__(self, app: ASGIApp, names: frozenset[str]) -> None:
        self.app = app
        self.names = names

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        hosts = [v.decode("latin-1") for k, v in scope.get("headers") or () if k == b"host"]
        header = ", ".join(hosts) if hosts else None  # two Host headers: malformed, refused
        if host_allowed(header, self.names) or (scope.get("method"), scope["path"]) == ALWAYS:
            await self.app(scope, receive, send)
            return
        message, allowed = foreign_host(header, self.names)
        body = json.dumps(error_body("host_not_allowed", message, allowed)).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
        if scope["type"] == "http":
            await send({"type": "http.response.start", "status": STATUS, "headers": headers})
            await send({"type": "http.response.body", "body": body})
        elif "websocket.http.response" in (scope.get("extensions") or {}):
            start = {"type": "websocket.http.response.start", "status": STATUS}
            await send({**start, "headers": headers})
            await send({"type": "websocket.http.response.body", "body": body})
        else:  # a server without denial responses: a plain refusal of the handshake
            await send({"type": "websocket.close", "code": 1008, "reason": "host not allowed"})
