"""Serve viser's client through the pendant's own port and relay its WebSocket.

One origin for the page and the 3D view: one place for the token, no second port to open.
The viser client builds its WebSocket URL from the page address (``/viser/`` -> ``ws://host/viser``),
so the relay accepts the socket there and pipes frames both ways to the viser server on
127.0.0.1, passing viser's versioned subprotocol through (viser refuses a missing or wrong one).

The handshake is checked (``admit``: Host, Origin, token, as for the API) before anything is
opened upstream; a refusal is an HTTP 4xx with a JSON error body, or, where the ASGI server
cannot send one, a close with code 1008. Upstream, the relay presents the per-process secret
without which viser's port refuses everyone (gate.py).
"""

from __future__ import annotations

import asyncio
import contextlib
import gzip
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import viser
import websockets
from fastapi import FastAPI, Request, WebSocket
from fastapi.responses import JSONResponse, RedirectResponse, Response
from starlette.routing import BaseRoute, Route, WebSocketRoute
from starlette.websockets import WebSocketDisconnect

from app.server.errors import error_body

from .gate import VIEW_HEADER  # upstream only: the page's view key (identity.py)

log = logging.getLogger(__name__)

PREFIX = "/viser"
TOKEN_COOKIE = "armpendant_token"

# Embedded in the pendant page on a phone, viser's bottom sheet would cover the 3D view; the
# pendant's own controls replace it there. Viser's sheet is the only fixed-position Mantine
# Paper in its client.
EMBED_STYLE = (
    "<style id='armpendant-embed'>@media (max-width: 575px) {"
    ' .mantine-Paper-root[style*="position: fixed"] { display: none !important; } }</style>'
)
# Embedded, the 3D view shares the page's main thread: cap its frame rate (``?fps=N``, default
# 30) so drawing cannot starve the pendant's own work. Callbacks of one frame share its
# timestamp, so every requestAnimationFrame user runs in the frames that are drawn.
EMBED_FPS_CAP = """<script id='armpendant-fps'>(() => {
  const fps = parseFloat(new URLSearchParams(location.search).get("fps") || "30");
  if (!(fps > 0)) return;
  const min = 1000 / fps - 2, raf = window.requestAnimationFrame.bind(window);
  const caf = window.cancelAnimationFrame.bind(window), live = new Map();
  let last = -1e9, seq = 0;
  window.requestAnimationFrame = (cb) => {
    const id = ++seq;
    const tick = (t) => {
      if (t !== last && t - last < min) { live.set(id, raf(tick)); return; }
      live.delete(id); last = t; cb(t);
    };
    live.set(id, raf(tick));
    return id;
  };
  window.cancelAnimationFrame = (id) => {
    const r = live.get(id);
    if (r !== undefined) { caf(r); live.delete(id); }
  };
})();</script>"""


def client_build_dir() -> Path:
    """The prebuilt viser client shipped inside the viser wheel."""
    return Path(viser.__file__).resolve().parent / "client" / "build"


@cache
def _page(embed: bool) -> tuple[bytes, bytes]:
    html = (client_build_dir() / "index.html").read_text(encoding="utf-8")
    if embed:
        html = html.replace("<head>", "<head>" + EMBED_FPS_CAP, 1)
        html = html.replace("</head>", EMBED_STYLE + "</head>", 1)
    raw = html.encode("utf-8")
    return raw, gzip.compress(raw, compresslevel=6)


def _page_response(request: Request, embed: bool = False) -> Response:
    embed = embed or request.query_params.get("embed") not in (None, "", "0")
    raw, packed = _page(embed)
    headers = {"Cache-Control": "no-cache", "Vary": "Accept-Encoding"}
    body = raw
    if "gzip" in request.headers.get("accept-encoding", ""):
        headers["Content-Encoding"] = "gzip"
        body = packed
    if request.method == "HEAD":
        headers["Content-Length"] = str(len(body))
        return Response(b"", media_type="text/html; charset=utf-8", headers=headers)
    return Response(body, media_type="text/html; charset=utf-8", headers=headers)


@dataclass(frozen=True)
class Refused:
    """Why a 3D-view WebSocket is not let through (an HTTP status and the API's error body)."""

    status: int
    code: str
    message: str


Admit = Callable[[WebSocket], Refused | None]


async def _refuse(ws: WebSocket, why: Refused) -> None:
    if "websocket.http.response" in (ws.scope.get("extensions") or {}):
        body = error_body(why.code, why.message)
        await ws.send_denial_response(JSONResponse(body, status_code=why.status))
    else:
        await ws.close(code=1008, reason=why.code)


def presented_token(ws: WebSocket) -> str | None:
    auth = ws.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    return ws.query_params.get("token") or ws.cookies.get(TOKEN_COOKIE)


async def _pipe_down(upstream, ws: WebSocket) -> None:
    async for frame in upstream:
        if isinstance(frame, bytes):
            await ws.send_bytes(frame)
        else:
            await ws.send_text(frame)


async def _pipe_up(ws: WebSocket, upstream) -> None:
    while True:
        msg = await ws.receive()
        if msg["type"] == "websocket.disconnect":
            return
        if msg.get("bytes") is not None:
            await upstream.send(msg["bytes"])
        elif msg.get("text") is not None:
            await upstream.send(msg["text"])


def make_routes(
    viser_port: int,
    admit: Admit,
    on_connect: Callable[[], None] | None = None,
    upstream_headers: Mapping[str, str] | None = None,
    known_key: Callable[[str], bool] | None = None,
) -> list[BaseRoute]:
    """The ``/viser/`` page and the ``/viser`` WebSocket relay, as Starlette routes; with
    ``known_key``, also the page's own view at ``/viser/k/KEY/`` (identity.py).

    ``viser_port`` is the port viser really bound; ``upstream_headers`` go with each upstream
    handshake (the gate's secret)."""
    upstream_url = f"ws://127.0.0.1:{viser_port}"
    headers = dict(upstream_headers or {})

    async def page(request: Request) -> Response:
        return _page_response(request)

    async def redirect(request: Request) -> Response:
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"{PREFIX}/{query}", status_code=307)

    async def keyed_page(request: Request) -> Response:
        return _page_response(request, embed=True)

    async def relay(ws: WebSocket) -> None:
        if on_connect:
            on_connect()
        why = admit(ws)
        key = ws.path_params.get("key")
        if why is None and key is not None and not (known_key and known_key(key)):
            why = Refused(
                403, "unauthorized", "this 3D view's key is not known: reload the pendant page"
            )
        if why is not None:
            await _refuse(ws, why)
            return
        offered = list(ws.scope.get("subprotocols") or [])
        sent = dict(headers)
        sent.pop(VIEW_HEADER, None)
        if key is not None:
            sent[VIEW_HEADER] = key
        try:
            upstream = await websockets.connect(
                upstream_url,
                subprotocols=offered or None,
                additional_headers=sent,
                max_size=None,
                compression=None,
                open_timeout=5,
                ping_interval=None,
            )
        except (OSError, websockets.WebSocketException, TimeoutError) as exc:
            log.warning("3D view relay: cannot reach viser on %s: %s", upstream_url, exc)
            await ws.close(code=1011, reason="3D view server not reachable")
            return
        await ws.accept(subprotocol=upstream.subprotocol)
        tasks = [
            asyncio.create_task(_pipe_down(upstream, ws)),
            asyncio.create_task(_pipe_up(ws, upstream)),
        ]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t
            code = upstream.close_code or 1000
            await upstream.close()
            with contextlib.suppress(RuntimeError, WebSocketDisconnect):
                await ws.close(code=code if code != 1006 else 1011)

    routes: list[BaseRoute] = [
        Route(f"{PREFIX}/", page, methods=["GET", "HEAD"]),
        Route(PREFIX, redirect, methods=["GET", "HEAD"]),
        WebSocketRoute(PREFIX, relay),
        WebSocketRoute(f"{PREFIX}/", relay),
    ]
    if known_key is not None:
        routes += [
            Route(f"{PREFIX}/k/{{key}}/", keyed_page, methods=["GET", "HEAD"]),
            WebSocketRoute(f"{PREFIX}/k/{{key}}", relay),
            WebSocketRoute(f"{PREFIX}/k/{{key}}/", relay),
        ]
    return routes


def install(app: FastAPI, routes: list[BaseRoute]) -> None:
    """Put the routes first: the pendant's static mount at ``/`` would otherwise shadow them."""
    app.router.routes[0:0] = routes


def uninstall(app: FastAPI, routes: list[BaseRoute]) -> None:
    for r in routes:
        with contextlib.suppress(ValueError):
            app.router.routes.remove(r)
