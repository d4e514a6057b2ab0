"""The FastAPI application: motion and teach APIs, WebSocket, static page, 3D view."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles

from app.camera import api as camera_api
from app.lab import pendant as lab_pendant

from . import api_bringup, api_docs, api_link, api_motion, api_teach, bringup, link_memory, ws
from .compute import ComputePool
from .controller import MotionController
from .errors import Refusal, error_body, install_error_handlers
from .host_check import HostCheck
from .security import FOREIGN_ORIGIN, bearer, check_token, host_names, origin_allowed
from .settings import Settings

log = logging.getLogger("armpendant.app")

# POSTs that compute and change nothing: no token needed. E-stop is always accepted.
_READ_ONLY_POSTS = {"/api/v1/fk", "/api/v1/ik", "/api/v1/verify", "/api/v1/estop"}
_WRITE_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


def _load_robot(settings: Settings):
    import kinematics

    if settings.robot_file:
        return kinematics.load_robot(settings.robot_file)
    return kinematics.default_robot()


def _open_store(settings: Settings):
    from app.paths import data_dir, lock_data_dir

    from .store import Store

    directory = data_dir(settings.data_dir)
    lock_data_dir(directory, host=settings.host, port=settings.port)  # held already by serve
    return Store(directory)


def _make_link(settings: Settings, port: str | None = None, baud: int | None = None):
    from app.link import ArmLink

    kw = {"robot_file": settings.robot_file} if settings.robot_file else {}
    return ArmLink(port or settings.serial, baud or settings.baud, **kw)


def _link_factory(settings: Settings, data: Path):
    """New links for ``POST /link``; each switch is remembered for the next start."""

    def make(port: str, baud: int):
        with contextlib.suppress(OSError):
            link_memory.remember(data, port, baud)
        return _make_link(settings, port, baud)

    return make


class _Parts:
    """What the lifespan builds; kept on ``app.state`` for the routes."""

    def __init__(self) -> None:
        self.viewer = None
        self.removers: list = []


def _attach_viewer(app: FastAPI, settings: Settings, ctl, store, robot):
    if not settings.viewer:
        return None
    try:
        from app import viewer

        return viewer.attach(app, ctl, store, robot, viser_port=settings.viser_port)
    except Exception:  # the pendant works without the 3D view
        log.exception("3D view failed to start")
        return None


def _start_runner(app: FastAPI, ctl: MotionController, store):
    from .programs import ProgramRunner

    runner = ProgramRunner(ctl.program_port(), store)  # the controller's robot
    ctl.runner = runner
    ctl.program_info = runner.progress  # published as state["program"]
    runner.add_listener(app.state.hub.on_event)
    return runner


@asynccontextmanager
async def _lifespan(app: FastAPI):
    settings: Settings = app.state.settings
    parts = _Parts()
    robot = app.state.robot = _load_robot(settings)
    app.state.compute = ComputePool(settings.robot_file)  # IK and imports, off the loop
    store = app.state.store = _open_store(settings)
    link = app.state.link = _make_link(settings)
    ctl = app.state.controller = MotionController(
        robot,
        link,
        store,
        settings=settings,
        link_factory=_link_factory(settings, store.path.parent),
    )
    ctl.bringup = bringup.BringUp(ctl, store.path.parent)  # narrows ctl.robot: captured limits
    app.state.compute.narrowing = ctl.bringup.narrowing
    hub: ws.Hub = app.state.hub
    lab = app.state.lab = lab_pendant.bridge_for(settings, ctl, lambda: app.state.runner)
    on_state = lab.stamp(hub.on_state) if lab is not None else hub.on_state  # + lab link
    parts.removers += [ctl.add_listener(on_state), ctl.add_event_listener(hub.on_event)]
    app.state.runner = _start_runner(app, ctl, store)
    await link.start()
    await ctl.start()
    if lab is not None:
        lab.start()
    parts.viewer = app.state.viewer = _attach_viewer(app, settings, ctl, store, robot)
    gc.freeze()  # start-up objects leave the collector's generations: shorter GC pauses
    try:
        yield
    finally:
        if lab is not None:
            with contextlib.suppress(Exception):
                await lab.close()  # 'offline' while the broker is up, then disconnect
        if parts.viewer is not None:
            with contextlib.suppress(Exception):
                parts.viewer.stop()
        if app.state.runner is not None:
            with contextlib.suppress(Exception):
                await app.state.runner.close()
        await ctl.close()
        await ctl.link.close()  # the link in use now (POST /link may have switched it)
        for remove in parts.removers:
            remove()
        await asyncio.to_thread(app.state.compute.close)
        store.close()


def _install_token_check(app: FastAPI, settings: Settings) -> None:
    @app.middleware("http")
    async def _token(request: Request, call_next):
        path = request.url.path
        writes = request.method in _WRITE_METHODS and path.startswith("/api/")
        if (
            writes
            and path != "/api/v1/estop"
            and not origin_allowed(
                request.headers.get("origin"), request.headers.get("host"), settings.cors_origins
            )
        ):
            return JSONResponse(error_body("unauthorized", FOREIGN_ORIGIN), status_code=403)
        if settings.token and writes and path not in _READ_ONLY_POSTS:
            try:
                check_token(settings.token, bearer(request.headers.get("authorization")))
            except Refusal as exc:
                return JSONResponse(
                    exc.body(), status_code=exc.status, headers={"WWW-Authenticate": "Bearer"}
                )
        return await call_next(request)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = (settings or Settings()).with_token()
    app = FastAPI(
        title="armpendant",
        version="1.0",
        description="Teach pendant for a 5-axis hobby-servo arm. See docs/api.md.",
        lifespan=_lifespan,
        docs_url=None,  # api_docs serves both pages with assets from the package, no CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.hub = ws.Hub()
    app.state.runner = None
    app.state.lab = None
    install_error_handlers(app)
    _install_token_check(app, settings)
    if settings.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["*"],
            allow_headers=["*"],
        )
    # added last: the outermost layer, before CORS, the token and every route (and WebSockets)
    app.add_middleware(HostCheck, names=host_names(settings.host, settings.allow_hosts))

    @app.get("/healthz", tags=["health"])
    async def healthz(request: Request) -> JSONResponse:
        """200 ``ok`` only while the arm's link is connected, else 503 ``degraded``: a
        supervisor's HTTP check fails while the arm is unreachable (docs/api.md)."""
        ctl = getattr(request.app.state, "controller", None)
        link = ctl.link if ctl is not None else None
        link_state = link.state if link is not None else "none"
        ok = link_state == "connected"
        body = {
            "status": "ok" if ok else "degraded",
            "link": link_state,
            "estop": bool(ctl.estop_latched) if ctl is not None else None,
            "mode": ctl.mode if ctl is not None else None,
        }
        return JSONResponse(body, status_code=200 if ok else 503)

    app.include_router(api_motion.router)
    app.include_router(api_link.router)
    app.include_router(api_bringup.router)
    app.include_router(api_teach.router)
    app.include_router(camera_api.router)
    app.include_router(ws.router)
    app.include_router(lab_pendant.router)
    api_docs.install(app)
    _mount_static(app)
    return app


def _mount_static(app: FastAPI) -> None:
    try:
        from app.paths import static_dir

        directory = Path(static_dir())
    except Exception:
        return
    if directory.is_dir():
        import mimetypes  # the installable app's manifest: not in every system's table

        mimetypes.add_type("application/manifest+json", ".webmanifest")
        app.mount("/", StaticFiles(directory=directory, html=True), name="static")
