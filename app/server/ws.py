"""WebSocket ``/api/v1/ws``: state at 50 Hz to every client; jog, heartbeat, control, E-stop in.

Each state frame is serialised once and handed to every connection, which keeps only the
newest one unsent; replies and events are never dropped (a client that does not read them is
closed with code 1013 and a reason): see ``ws_outbox.py``. A malformed message gets an
``error`` reply and the connection stays open. An E-stop latches whatever else the message
carries (before hello, a bad id, even a message that is not quite JSON, the bare word
``estop`` in any case). From the client in control, any frame that is not a valid command (a
binary frame, one too long, not JSON, not an object, a bad id, an unknown type, fields that do
not validate) latches the E-stop too, as REST's E-stop does for any body: the one client that
can move the arm never sends garbage on a working page, so garbage means something is wrong.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import time
from dataclasses import dataclass, field

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from .api_common import HeartbeatIn, JogIn
from .errors import Refusal
from .security import check_client_id, check_token, origin_allowed
from .ws_outbox import Budget, Outbox, Slice

log = logging.getLogger("armpendant.ws")
router = APIRouter()

MAX_TEXT = 8192
COMMANDS = ("hello", "jog_start", "heartbeat", "jog_stop", "estop", "stop", "control", "ping")
_ESTOP = re.compile(r'"type"\s*:\s*"estop"|^\W*estop\W*$', re.IGNORECASE)


def _valid_ref(ref) -> bool:
    return isinstance(ref, str | int | float | type(None)) and not isinstance(ref, bool)


@dataclass(eq=False)
class WsClient:
    ws: WebSocket
    client_id: str | None = None
    name: str | None = None
    authorized: bool = False
    out: Outbox = field(init=False)

    def __post_init__(self) -> None:
        self.out = Outbox(self.ws)

    def push(self, text: str, *, droppable: bool) -> None:
        """A state frame (``droppable``: only the newest is kept) or a reply / event (never
        dropped: the client is closed with a reason instead)."""
        if droppable:
            self.out.state(text)
        else:
            self.out.put(text)


class Hub:
    """Every open connection; fed by the controller's state and event listeners."""

    def __init__(self) -> None:
        self.connections: set[WsClient] = set()

    def on_state(self, state: dict) -> None:
        if not self.connections:
            return
        text = json.dumps(state, separators=(",", ":"))
        for conn in self.connections:
            if conn.client_id is not None:
                conn.push(text, droppable=True)

    def on_event(self, event: dict) -> None:
        text = json.dumps(event, separators=(",", ":"), default=str)
        for conn in self.connections:
            if conn.client_id is not None:
                conn.push(text, droppable=False)


class ClientSession:
    """Turns one client's messages into controller calls."""

    def __init__(self, app, conn: WsClient) -> None:
        self.app, self.conn = app, conn
        self.ctl = app.state.controller

    def reply(self, obj: dict) -> None:
        """An ack, error or hello, stamped with the server's ``time`` (as state frames and
        events are) when it has none: when the command was handled, by the server's clock."""
        if "time" not in obj:
            obj = {**obj, "time": time.time()}
        self.conn.push(json.dumps(obj, separators=(",", ":"), default=str), droppable=False)

    def error(self, code: str, message: str, ref=None, allowed=None) -> None:
        msg = {"type": "error", "code": code, "message": message, "ref": ref}
        if allowed is not None:
            msg["allowed"] = allowed
        self.reply(msg)

    def in_control(self) -> bool:
        cid = self.conn.client_id
        return cid is not None and self.conn.authorized and self.ctl.lock.owner == cid

    async def malformed(self, message: str, ref=None, allowed=None) -> None:
        """A frame that is not a valid command: an error reply; from the client in control
        the E-stop latches first (its page is not what it should be)."""
        if self.in_control():
            await self.ctl.estop(self.conn.client_id)
            message += (
                "; the E-stop is latched: a frame that is not a valid command from the client"
                " in control stops the arm (reset to go on)"
            )
        self.error("validation", message, ref, allowed)

    async def _estop_first(self, text: str) -> bool:
        """An E-stop reads nothing it could refuse: latch, then ack (the id if it is one)."""
        msg = None
        if len(text) <= MAX_TEXT:
            with contextlib.suppress(ValueError, RecursionError):
                msg = json.loads(text)
        if isinstance(msg, dict):
            kind = msg.get("type")
            if not isinstance(kind, str) or kind.lower() != "estop":
                return False
        elif not _ESTOP.search(text):
            return False
        await self.do_estop(msg if isinstance(msg, dict) else {})
        ref = msg.get("id") if isinstance(msg, dict) else None
        self.reply({"type": "ack", "ref": ref if _valid_ref(ref) else None, "for": "estop"})
        return True

    async def handle_text(self, text: str) -> None:
        if "estop" in text.lower() and await self._estop_first(text):
            return
        if len(text) > MAX_TEXT:
            await self.malformed(f"message longer than {MAX_TEXT} characters")
            return
        try:
            msg = json.loads(text)
        except (ValueError, RecursionError):
            await self.malformed("not JSON: send one JSON object per message")
            return
        if not isinstance(msg, dict):
            await self.malformed("a message is a JSON object with a 'type'")
            return
        ref = msg.get("id")
        if not _valid_ref(ref):
            await self.malformed("id must be a string or a number (echoed as ref)")
            return
        kind = msg.get("type")
        if kind not in COMMANDS:
            await self.malformed(f"unknown message type {kind!r}", ref, {"types": list(COMMANDS)})
            return
        try:
            await getattr(self, f"do_{kind}")(msg)
        except Refusal as exc:
            if exc.code == "validation":  # a field that is not one of the allowed values
                await self.malformed(exc.message, ref, exc.allowed)
            else:  # a valid command refused (busy, limits, not in control): no latch
                self.error(exc.code, exc.message, ref, exc.allowed)
            return
        except ValidationError as exc:
            first = exc.errors()[0] if exc.errors() else {}
            loc = ".".join(str(p) for p in first.get("loc", ()))
            await self.malformed(f"{loc or kind}: {first.get('msg', 'invalid')}", ref)
            return
        except (TypeError, ValueError) as exc:
            await self.malformed(str(exc) or "invalid message", ref)
            return
        if ref is not None or kind in ("hello", "ping"):
            self.reply({"type": "ack", "ref": ref, "for": kind})

    def _need_hello(self) -> str:
        if self.conn.client_id is None:
            raise Refusal(
                "validation",
                'send hello first: {"type": "hello", "client_id": "...", "name": "..."}',
            )
        return self.conn.client_id

    def _need_token(self) -> str:
        cid = self._need_hello()
        if not self.conn.authorized:
            raise Refusal(
                "unauthorized",
                "this server needs a token: send it in hello "
                '({"type": "hello", ..., "token": "TOKEN"}); you can watch without',
            )
        return cid

    async def do_hello(self, msg: dict) -> None:
        cid = msg.get("client_id")
        if not isinstance(cid, str):
            raise Refusal("validation", "hello needs a client_id string (1..64 characters)")
        name = msg.get("name")
        name = name[:64] if isinstance(name, str) else None
        cid = check_client_id(cid)
        if self.conn.client_id is not None and self.conn.client_id != cid:
            await self.ctl.client_gone(self.conn.client_id)
            self.ctl.socket_closed(self.conn.client_id)
        if self.conn.client_id != cid:
            self.ctl.socket_opened(cid)  # an open socket keeps its client's control
        self.conn.client_id = cid
        self.conn.name = name
        self.ctl.remember_name(self.conn.client_id, name)
        token = msg.get("token")
        try:
            check_token(self.app.state.settings.token, token if isinstance(token, str) else None)
            self.conn.authorized = True
        except Refusal:
            self.conn.authorized = False
            if token is not None:
                raise
        # only this client is told its tag: the state publishes the holder's tag, not its id
        self.reply({"type": "hello", "tag": self.ctl.lock.tag_of(cid), "name": name})
        self.reply(self.ctl.snapshot())

    async def do_ping(self, msg: dict) -> None:
        self._need_hello()

    async def do_jog_start(self, msg: dict) -> None:
        cid = self._need_token()
        fields = {k: v for k, v in msg.items() if k not in ("type", "id")}
        fields["step"] = None
        body = JogIn.model_validate(fields)
        self.ctl.check_control(cid, self.conn.name)
        await self.ctl.jog_start(body.spec(), client_id=cid)

    async def do_heartbeat(self, msg: dict) -> None:
        cid = self._need_token()
        scale = None
        if "scale" in msg:
            scale = HeartbeatIn.model_validate({"scale": msg["scale"]}).scale
        await self.ctl.heartbeat(cid, scale)

    async def do_jog_stop(self, msg: dict) -> None:
        self._need_hello()
        await self.ctl.jog_stop(self.conn.client_id)

    async def do_stop(self, msg: dict) -> None:
        cid = self._need_token()
        runner = self.app.state.runner
        if runner is not None and runner.active:
            await runner.stop(cid)
        await self.ctl.stop(cid)

    async def do_estop(self, msg: dict) -> None:
        await self.ctl.estop(self.conn.client_id)

    async def do_control(self, msg: dict) -> None:
        cid = self._need_token()
        action = msg.get("action")
        if action not in ("acquire", "release", "takeover"):
            raise Refusal(
                "validation",
                f"control action {action!r} is not one of acquire, release, takeover",
                allowed={"actions": ["acquire", "release", "takeover"]},
            )
        await self.ctl.control(action, cid, self.conn.name)


async def _reader(ws: WebSocket, conn: WsClient, proto: ClientSession) -> None:
    """One message at a time within the client's budget, handing the loop back every slice
    (an E-stop skips the waits)."""
    budget, pace = Budget(), Slice()
    while not conn.out.closing:
        message = await ws.receive()
        if message["type"] == "websocket.disconnect":
            return
        text = message.get("text")
        if text is None:
            await proto.malformed("binary frames are not accepted: send JSON text")
            continue
        if "estop" not in text.lower():
            await budget.take()
            await conn.out.room()
            if conn.out.closing:
                return
        await proto.handle_text(text)
        await pace.step()


@router.websocket("/api/v1/ws")
async def websocket(ws: WebSocket) -> None:
    settings = ws.app.state.settings
    if not origin_allowed(ws.headers.get("origin"), ws.headers.get("host"), settings.cors_origins):
        await ws.close(code=1008, reason="foreign origin")  # cross-site WebSocket refused
        return
    await ws.accept()
    hub: Hub = ws.app.state.hub
    conn = WsClient(ws)
    proto = ClientSession(ws.app, conn)
    hub.connections.add(conn)
    sender = asyncio.create_task(conn.out.run(), name="ws-sender")
    reader = asyncio.create_task(_reader(ws, conn, proto), name="ws-reader")
    try:
        await asyncio.wait({sender, reader}, return_when=asyncio.FIRST_COMPLETED)
        if sender.done() and not reader.done():
            # closed for being too slow (or the send failed): the close frame is out, and
            # the reader ends on the disconnect that follows, or at once if the socket is gone
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(reader), 2.0)
        for task in (sender, reader):
            if task.done() and not task.cancelled():
                exc = task.exception()
                if exc is not None and not isinstance(exc, WebSocketDisconnect | RuntimeError):
                    log.error("websocket task failed", exc_info=exc)
    finally:
        hub.connections.discard(conn)
        for task in (sender, reader):
            task.cancel()
        for task in (sender, reader):
            with contextlib.suppress(BaseException):
                await task
        if conn.client_id is not None:
            proto.ctl.socket_closed(conn.client_id)
            await proto.ctl.client_gone(conn.client_id)
