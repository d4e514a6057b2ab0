"""The 3D twin (viser), served through the pendant's own port under ``/viser/``.

``attach(app, controller, store, robot, viser_port=...)`` starts the viser server on
127.0.0.1:viser_port (0: a free port), draws the arm from the controller's state, and adds the
same-origin page and WebSocket relay to the FastAPI app. ``handle.stop()`` undoes it.

The relay admits a WebSocket by the API's rules (Host, Origin, token); viser's own port
answers only the relay (gate.py), so the 3D view has no other way in. The page's own embedded
view acts as the page's client (identity.py); its camera frames the arm's reach (camera.py).
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass

from fastapi import FastAPI, WebSocket
from starlette.routing import BaseRoute

from app.server.security import (
    FOREIGN_ORIGIN,
    foreign_host,
    host_allowed,
    host_names,
    origin_allowed,
    token_matches,
)

from . import camera, gate, identity, relay
from .twin import Twin

__all__ = ["ViewerHandle", "admission", "attach"]

TOKEN_NEEDED = (
    "this server needs a token: open the pendant page with the URL 'armpendant serve' printed "
    "(it keeps the token in a cookie), or send 'Authorization: Bearer TOKEN'"
)


@dataclass
class ViewerHandle:
    app: FastAPI
    twin: Twin
    routes: list[BaseRoute]
    remove_listener: object

    def stop(self) -> None:
        relay.uninstall(self.app, self.routes)
        if callable(self.remove_listener):
            with contextlib.suppress(Exception):
                self.remove_listener()
        self.twin.stop()


def admission(app: FastAPI) -> relay.Admit:
    """The API's rules for a 3D-view WebSocket, from ``app.state.settings`` (read per call)."""

    def admit(ws: WebSocket) -> relay.Refused | None:
        settings = app.state.settings
        host = ws.headers.get("host")
        names = host_names(settings.host, settings.allow_hosts)
        if not host_allowed(host, names):
            return relay.Refused(421, "host_not_allowed", foreign_host(host, names)[0])
        if not origin_allowed(ws.headers.get("origin"), host, settings.cors_origins):
            return relay.Refused(403, "unauthorized", FOREIGN_ORIGIN)
        expected = settings.token
        presented = relay.presented_token(ws)
        if not token_matches(expected or None, presented):
            return relay.Refused(401, "unauthorized", TOKEN_NEEDED)
        return None

    return admit


def attach(fastapi_app: FastAPI, controller, store, robot, *, viser_port: int = 0) -> ViewerHandle:
    twin = Twin(controller, store, robot, port=viser_port)
    with contextlib.suppress(RuntimeError):
        twin.bridge.set_loop(asyncio.get_running_loop())

    def capture_loop() -> None:
        twin.bridge.set_loop(asyncio.get_running_loop())

    admit = admission(fastapi_app)
    routes = relay.make_routes(
        twin.port,  # the port viser bound, not the one asked for
        admit,
        capture_loop,
        upstream_headers={gate.RELAY_HEADER: twin.relay_secret},
        known_key=lambda key: twin.keys.resolve(key) is not None,
    )
    routes += identity.make_routes(
        twin.keys, admit, twin.frame_key, tuple(camera.PRESETS), twin.cameras_of
    )
    relay.install(fastapi_app, routes)
    remove = controller.add_listener(twin.on_state)
    with contextlib.suppress(Exception):
        twin.state = controller.snapshot()
    return ViewerHandle(fastapi_app, twin, routes, remove)
