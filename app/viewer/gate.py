"""Start viser so that its own port is useless except through the pendant's relay.

viser listens on 127.0.0.1 (any local process, or a browser page, can reach that) and checks
neither token nor Origin. So every request to it, WebSocket or page, must carry a per-process
secret in the ``X-Armpendant-Relay`` header, which only the relay (same process) knows and a
browser cannot set on a WebSocket. Without it the handshake is refused with 403: no scene, no
GUI, nothing can be moved.

viser starts its server with ``websockets.asyncio.server.serve(..., process_request=...)``
inside ``ViserServer()``; the check wraps that ``process_request`` for the duration of the
constructor only (no file of viser is changed). If a viser release starts its server some other
way the wrapper is not reached, and ``start`` refuses to run the 3D view rather than leave an
open port.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import secrets
import threading
from collections.abc import Callable
from http import HTTPStatus
from typing import Any

import viser
import websockets.asyncio.server as ws_server

from app.viewer import loop_safe

RELAY_HEADER = "X-Armpendant-Relay"
VIEW_HEADER = "X-Armpendant-View"  # the page's view key, set by the relay (identity.py)
# The view key the connection being handled came with (None: a view of its own). Set for the
# whole of viser's connection handler, so its callbacks, which run in tasks the handler starts,
# see the key of the connection they serve.
VIEW_KEY: contextvars.ContextVar[str | None] = contextvars.ContextVar("view_key", default=None)
REFUSED = "the 3D view is served only through the pendant's /viser/ page\n"
_patching = threading.Lock()  # one ViserServer construction at a time may see the wrapper


class GateNotInstalled(RuntimeError):
    """viser did not start its server through the hooked call: its port would be open."""


def _guard(inner: Callable | None, secret: bytes) -> Callable:
    def process_request(connection: Any, request: Any):
        presented = (request.headers.get(RELAY_HEADER) or "").encode()
        if not secrets.compare_digest(presented, secret):
            return connection.respond(HTTPStatus.FORBIDDEN, REFUSED)
        return inner(connection, request) if inner is not None else None

    return process_request


def _with_view_key(handler: Callable) -> Callable:
    async def handle(connection: Any) -> None:
        key = connection.request.headers.get(VIEW_HEADER) if connection.request else None
        VIEW_KEY.set(key or None)  # this handler's task only
        await handler(connection)

    return handle


def start(**kwargs: Any) -> tuple[viser.ViserServer, str]:
    """``viser.ViserServer(**kwargs)`` whose port demands the returned secret; its status
    box (it prints its own address, which nobody should use) is not printed."""
    loop_safe.install()  # before the server builds its first buffer
    secret = secrets.token_urlsafe(32)
    original = ws_server.serve
    hooked = threading.Event()

    def serve(handler: Callable, *args: Any, **kw: Any):
        kw["process_request"] = _guard(kw.get("process_request"), secret.encode())
        hooked.set()
        return original(_with_view_key(handler), *args, **kw)

    with _patching:
        ws_server.serve = serve  # type: ignore[assignment]
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                server = viser.ViserServer(**kwargs)
        finally:
            ws_server.serve = original  # type: ignore[assignment]
    if not hooked.is_set():
        stop(server)
        raise GateNotInstalled(
            f"viser {viser.__version__} did not start its server through "
            "websockets.asyncio.server.serve: its port cannot be locked, so the 3D view is off"
        )
    return server, secret


def stop(server: viser.ViserServer) -> None:
    """``server.stop()`` without its "(viser) Server stopped" line."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
