"""The 3D twin (viser), served through the pendant's own port under ``/viser/``.

``attach(app, controller, store, robot, viser_port=...)`` starts the viser server on
127.0.0.1:viser_port, draws the arm from the controller's state, and adds the same-origin page
and WebSocket relay to the FastAPI app. ``handle.stop()`` undoes it.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
from dataclasses import dataclass

from fastapi import FastAPI
from starlette.routing import BaseRoute

from . import relay
from .twin import Twin

__all__ = ["ViewerHandle", "attach"]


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


def _token_checker(app: FastAPI):
    """Same rule as the REST API: a token is needed only when the server has one."""

    def ok(presented: str | None) -> bool:
        settings = getattr(app.state, "settings", None)
        expected = getattr(settings, "token", None)
        if not expected:
            return True
        return presented is not None and secrets.compare_digest(presented, expected)

    return ok


def attach(fastapi_app: FastAPI, controller, store, robot, *, viser_port: int) -> ViewerHandle:
    twin = Twin(controller, store, robot, port=viser_port)
    with contextlib.suppress(RuntimeError):
        twin.bridge.set_loop(asyncio.get_running_loop())

    def capture_loop() -> None:
        twin.bridge.set_loop(asyncio.get_running_loop())

    routes = relay.make_routes(viser_port, _token_checker(fastapi_app), capture_loop)
    relay.install(fastapi_app, routes)
    remove = controller.add_listener(twin.on_state)
    with contextlib.suppress(Exception):
        twin.state = controller.snapshot()
    return ViewerHandle(fastapi_app, twin, routes, remove)
