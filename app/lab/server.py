"""The lab server (``armpendant lab``): subscribes to every arm's tree and pushes it to the lab
page over its own WebSocket; the page's stop and stop-all go out as ``cmd/estop``.

The page never talks MQTT itself: the broker account (the lab's, allowed to E-stop every
arm) stays on the server, and the browser needs no MQTT client. The page's socket gets the
same Host, Origin and token rules as the pendant's.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
import time
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse

from app.server.errors import error_body
from app.server.host_check import HostCheck
from app.server.security import host_names, origin_allowed, token_matches

from . import topics
from .config import MqttConfig
from .link import MqttLink

log = logging.getLogger("armpendant.lab")
PAGE_QUEUE = 2000  # messages waiting for one slow page; beyond it states are dropped
LINK_PUSH_S = 1.0
MAX_PAGE_MESSAGE = 4096


@dataclass
class Arm:
    name: str
    state: dict | None = None
    online: dict | None = None
    last_reply: dict | None = None
    seen: float = 0.0  # the lab server's clock, last message of any kind

    def to_dict(self) -> dict:
        return {
            "arm": self.name,
            "state": self.state,
            "online": self.online,
            "reply": self.last_reply,
            "seen": self.seen,
        }


@dataclass(eq=False)  # one per socket, kept in a set
class Page:
    ws: WebSocket
    out: asyncio.Queue = field(default_factory=lambda: asyncio.Queue(PAGE_QUEUE))
    dropped: int = 0

    def push(self, text: str) -> None:
        try:
            self.out.put_nowait(text)
        except asyncio.QueueFull:
            self.dropped += 1


class Lab:
    """Every arm heard of, the pages watching, and the lab's own broker link."""

    def __init__(self, cfg: MqttConfig, *, name: str = "lab page") -> None:
        self.cfg = cfg
        self.name = name
        self.client_id = secrets.token_urlsafe(12)  # who the lab is to each pendant's lock
        self.arms: dict[str, Arm] = {}
        self.pages: set[Page] = set()
        root = topics.ROOT
        self.link = MqttLink(
            cfg,
            client_id=f"armpendant-lab-{secrets.token_hex(4)}",
            subscriptions=tuple(
                f"{root}/+/{kind}" for kind in ("state", "online", "event", "reply")
            ),
            on_message=self.on_message,
            on_change=lambda status, error: self.broadcast(self.link_message()),
            log=log,
        )

    def link_message(self) -> dict:
        return {"type": "link", "link": self.link.health(), "time": time.time()}

    def snapshot(self) -> dict:
        return {
            "type": "arms",
            "arms": {name: arm.to_dict() for name, arm in sorted(self.arms.items())},
            "link": self.link.health(),
            "time": time.time(),
        }

    def broadcast(self, msg: dict) -> None:
        if not self.pages:
            return
        text = json.dumps(msg, separators=(",", ":"), default=str)
        for page in self.pages:
            page.push(text)

    def on_message(self, topic: str, payload: bytes) -> None:
        where = topics.split(topic)
        if where is None or where[1] not in ("state", "online", "event", "reply"):
            return
        name, kind, _ = where
        try:
            topics.check_arm(name)
            data = json.loads(payload) if payload else None
        except ValueError:
            return
        if data is not None and not isinstance(data, dict):
            return
        now = time.time()
        arm = self.arms.get(name)
        if arm is None:
            if data is None:  # a cleared retained message of an arm we never saw
                return
            arm = self.arms[name] = Arm(name)
        arm.seen = now
        if kind == "state":
            arm.state = data
        elif kind == "online":
            arm.online = data
        elif kind == "reply":
            arm.last_reply = data
        self.broadcast({"type": kind, "arm": name, "data": data, "recv": now})

    def estop(self, names: list[str], ref: str | None) -> dict:
        """Queue ``cmd/estop`` for each arm named (known or not: a stop is never held back)."""
        sent = time.time()
        body = {"ref": ref, "sent": sent, "client_id": self.client_id, "name": self.name}
        payload = json.dumps(body).encode()
        for name in names:
            self.link.publish(topics.cmd(name, "estop"), payload, qos=1)
        return {"type": "sent", "verb": "estop", "arms": names, "ref": ref, "sent": sent}


def _page_file(name: str) -> Path:
    from app.paths import static_dir

    return Path(static_dir()) / name


async def _page_messages(lab: Lab, ws: WebSocket) -> None:
    while True:
        text = await ws.receive_text()
        if len(text) > MAX_PAGE_MESSAGE:
            await ws.send_text(json.dumps(error_body("validation", "message too long")))
            continue
        try:
            msg = json.loads(text)
        except ValueError:
            msg = None
        if not isinstance(msg, dict):
            await ws.send_text(json.dumps(error_body("validation", "send a JSON object")))
            continue
        ref = str(msg.get("ref"))[:64] if msg.get("ref") is not None else None
        if msg.get("type") == "estop" and isinstance(msg.get("arm"), str):
            try:
                topics.check_arm(msg["arm"])
            except ValueError as exc:
                await ws.send_text(json.dumps(error_body("validation", str(exc))))
                continue
            await ws.send_text(json.dumps(lab.estop([msg["arm"]], ref)))
        elif msg.get("type") == "estop_all":
            names = sorted(lab.arms)
            if msg.get("count") != len(names):  # the page confirmed a different lab
                body = error_body(
                    "confirm_mismatch",
                    f"the lab has {len(names)} arms, the confirmation was for "
                    f"{msg.get('count')}: confirm again",
                    allowed={"count": len(names)},
                )
                await ws.send_text(json.dumps(body))
                continue
            await ws.send_text(json.dumps(lab.estop(names, ref)))
        else:
            allowed = {"types": ["estop (with arm)", "estop_all (with count)"]}
            body = error_body("validation", "unknown message", allowed=allowed)
            await ws.send_text(json.dumps(body))


async def _page_sender(page: Page) -> None:
    while True:
        await page.ws.send_text(await page.out.get())


def create_lab_app(
    cfg: MqttConfig,
    *,
    host: str = "127.0.0.1",
    token: str | None = None,
    allow_hosts: tuple[str, ...] = (),
) -> FastAPI:
    lab = Lab(cfg)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        lab.link.start()
        ticker = asyncio.get_running_loop().create_task(_push_link(lab))
        try:
            yield
        finally:
            ticker.cancel()
            await lab.link.close()

    app = FastAPI(title="armpendant lab", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.lab = lab

    @app.get("/", include_in_schema=False)
    async def page() -> FileResponse:
        return FileResponse(_page_file("lab.html"), headers={"Cache-Control": "no-cache"})

    @app.get("/lab.js", include_in_schema=False)
    async def script() -> FileResponse:
        return FileResponse(_page_file("lab.js"), media_type="text/javascript")

    @app.get("/api/lab/arms")
    async def arms(request: Request) -> JSONResponse:
        """Every arm heard of (its latest state, online message and reply) and the link."""
        if token and not token_matches(token, request.query_params.get("token")):
            body = error_body("unauthorized", "send ?token=<the token printed at start>")
            return JSONResponse(body, status_code=401)
        return JSONResponse(json.loads(json.dumps(lab.snapshot(), default=str)))

    @app.websocket("/api/lab/ws")
    async def socket(ws: WebSocket) -> None:
        if not origin_allowed(ws.headers.get("origin"), ws.headers.get("host")):
            await ws.close(code=1008, reason="foreign origin")
            return
        if token and not token_matches(token, ws.query_params.get("token")):
            await ws.close(code=1008, reason="token required")
            return
        await ws.accept()
        page = Page(ws)
        lab.pages.add(page)
        page.push(json.dumps(lab.snapshot(), separators=(",", ":"), default=str))
        sender = asyncio.get_running_loop().create_task(_page_sender(page))
        try:
            await _page_messages(lab, ws)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            lab.pages.discard(page)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender

    app.add_middleware(HostCheck, names=host_names(host, allow_hosts))
    return app


async def _push_link(lab: Lab) -> None:
    while True:
        await asyncio.sleep(LINK_PUSH_S)
        lab.broadcast(lab.link_message())
