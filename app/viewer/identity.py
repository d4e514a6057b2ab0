"""The pendant page and its own embedded 3D view act as one client.

The page asks ``POST /viser/key`` (its ``X-Client-Id``, and the API's Host, Origin and token
rules) for a view key: a random string the server maps to that client id. The page loads the
view from ``/viser/k/KEY/``; viser's client opens its WebSocket at ``/viser/k/KEY``, and the
relay passes the key upstream in a header (with the gate's secret, so only the relay can). The
twin reads it when the viser client connects (``gate.VIEW_KEY``) and acts for that client id:
its sliders move the arm when the page holds control, and its "Take control" takes it for the
page.

What this does not open: the key is not the client id (a key seen in a URL lets one steer the
3D view's sliders as that page, no more, and only with the token and from the pendant's own
origin); an unknown key is refused; a raw viser connection has no relay secret at all; a view
without a key (``/viser/``, the full-screen view) stays the client ``3D view``.

``POST /viser/camera`` (``{"key": KEY, "view": "default|front|side|top"}``) frames the
page's own view from a named direction: the page's buttons over the view, for phones, where
viser's panel is hidden. ``GET /viser/camera?key=KEY`` says where those views' cameras are
(position, look-at, direction, canvas size).
"""

from __future__ import annotations

import secrets
import threading
from collections import OrderedDict
from collections.abc import Callable

from fastapi import Request
from fastapi.responses import JSONResponse
from starlette.routing import BaseRoute, Route

from app.server.errors import Refusal, error_body
from app.server.security import ANONYMOUS, check_client_id

from . import relay

MAX_KEYS = 256


class ViewKeys:
    """View key -> client id, the newest ``MAX_KEYS`` (a page mints one per load)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._ids: OrderedDict[str, str] = OrderedDict()

    def mint(self, client_id: str) -> str:
        key = secrets.token_urlsafe(24)
        with self._lock:
            self._ids[key] = client_id
            while len(self._ids) > MAX_KEYS:
                self._ids.popitem(last=False)
        return key

    def resolve(self, key: str | None) -> str | None:
        if not key:
            return None
        with self._lock:
            return self._ids.get(key)


def _refused(status: int, code: str, message: str) -> JSONResponse:
    return JSONResponse(error_body(code, message), status_code=status)


def make_routes(
    keys: ViewKeys,
    admit: relay.Admit,
    set_view: Callable[[str, str], int],
    presets: tuple[str, ...],
    cameras: Callable[[str], list[dict]],
) -> list[BaseRoute]:
    """``POST /viser/key``, ``POST /viser/camera`` and ``GET /viser/camera?key=KEY``.
    ``set_view(key, preset)`` frames the views opened with ``key`` and returns how many there
    were; ``cameras(key)`` describes their cameras."""

    async def mint(request: Request) -> JSONResponse:
        why = admit(request)  # type: ignore[arg-type]  (reads headers, query and cookies)
        if why is not None:
            return _refused(why.status, why.code, why.message)
        try:
            client_id = check_client_id(request.headers.get("x-client-id"))
        except Refusal as exc:
            return _refused(exc.status, exc.code, exc.message)
        if client_id == ANONYMOUS:
            return _refused(
                422,
                "validation",
                "a view key needs the page's client id: send the 'X-Client-Id' header",
            )
        key = keys.mint(client_id)
        return JSONResponse({"key": key, "path": f"{relay.PREFIX}/k/{key}/"})

    async def camera(request: Request) -> JSONResponse:
        why = admit(request)  # type: ignore[arg-type]
        if why is not None:
            return _refused(why.status, why.code, why.message)
        if request.method == "GET":
            key = request.query_params.get("key")
            if keys.resolve(key) is None:
                return _refused(404, "not_found", "no 3D view has this key")
            return JSONResponse({"views": cameras(key)})
        try:
            body = await request.json()
        except ValueError:
            body = None
        key = body.get("key") if isinstance(body, dict) else None
        view = body.get("view", "default") if isinstance(body, dict) else None
        if not isinstance(key, str) or keys.resolve(key) is None:
            return _refused(
                404, "not_found", "no 3D view has this key: reload the page to get a new one"
            )
        if view not in presets:
            return _refused(
                422, "validation", f"view must be one of {', '.join(presets)}, not {view!r}"
            )
        return JSONResponse({"framed": set_view(key, view), "view": view})

    return [
        Route(f"{relay.PREFIX}/key", mint, methods=["POST"]),
        Route(f"{relay.PREFIX}/camera", camera, methods=["GET", "POST"]),
    ]
