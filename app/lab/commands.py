"""Commands that arrive on ``armpendant/<arm>/cmd/<verb>``: each one enters the pendant as the
same controller calls a REST request makes, with the same checks, and gets an answer in the
REST API's shape.

An MQTT sender is a client like any other: its ``client_id`` (in the payload, a secret of its
own, as the ``X-Client-Id`` header) is who it is to the control lock. Without one it is
anonymous: it may stop and E-stop (as on REST), never reset or run a program. Only the pendant
may read its ``cmd`` topics (the broker's ACL), so the id stays between sender and pendant.
"""

from __future__ import annotations

import inspect
import json
import time
from typing import Any

from app.server.errors import Refusal, error_body
from app.server.security import ANONYMOUS, check_client_id
from app.server.store import StoreError

from .topics import VERBS

MAX_PAYLOAD = 4096
MAX_REF = 64


class Command:
    """One parsed command: verb, the sender's ``ref`` and ``sent`` echoed in the answer."""

    def __init__(self, verb: str, body: dict[str, Any]) -> None:
        self.verb = verb
        self.body = body
        ref = body.get("ref")
        self.ref = str(ref)[:MAX_REF] if ref is not None else None
        sent = body.get("sent")
        self.sent = float(sent) if isinstance(sent, int | float) else None


def parse(verb: str, payload: bytes) -> Command:
    """A JSON object (or nothing); Refusal says what is wrong."""
    if len(payload) > MAX_PAYLOAD:
        raise Refusal("validation", f"command over {MAX_PAYLOAD} bytes", status=413)
    if not payload.strip():
        return Command(verb, {})
    try:
        body = json.loads(payload)
    except (ValueError, UnicodeDecodeError):
        raise Refusal(
            "validation",
            "the command payload must be a JSON object (or empty)",
            allowed={"example": {"ref": "r1", "client_id": "your secret id"}},
            status=422,
        ) from None
    if not isinstance(body, dict):
        raise Refusal("validation", "the command payload must be a JSON object", status=422)
    return Command(verb, body)


def _check_verb(verb: str) -> None:
    if verb not in VERBS:
        raise Refusal(
            "validation", f"unknown command {verb!r}", allowed={"verbs": list(VERBS)}, status=422
        )


def _client(cmd: Command, ctl) -> str:
    client_id = cmd.body.get("client_id")
    if client_id is not None and not isinstance(client_id, str):
        raise Refusal("validation", "client_id must be a string", status=422)
    cid = check_client_id(client_id)
    name = cmd.body.get("name")
    if cid != ANONYMOUS:
        if isinstance(name, str):
            ctl.remember_name(cid, name[:64])
        ctl.client_seen(cid)
    return cid


async def _in_control(ctl, cid: str) -> None:
    result = ctl.check_control(cid)
    if inspect.isawaitable(result):
        await result


def _program_args(body: dict) -> tuple[int, int | None]:
    pid, loops = body.get("program_id"), body.get("loops")
    if isinstance(pid, bool) or not isinstance(pid, int) or pid < 1:
        raise Refusal(
            "validation",
            "run needs program_id, the id of a saved program (GET /api/v1/programs)",
            allowed={"program_id": "integer >= 1", "loops": "integer >= 0 or null"},
            status=422,
        )
    if loops is not None and (isinstance(loops, bool) or not isinstance(loops, int) or loops < 0):
        raise Refusal("validation", "loops must be an integer >= 0 (0: forever)", status=422)
    return pid, loops


async def _carry_out(cmd: Command, ctl, runner) -> dict:
    if cmd.verb == "estop":  # never refused: any sender the broker let through
        try:
            cid = _client(cmd, ctl)
        except Refusal:
            cid = ANONYMOUS
        await ctl.estop(None if cid == ANONYMOUS else cid)
        return {}
    cid = _client(cmd, ctl)
    if cmd.verb == "stop":  # as POST /stop: anyone may stop
        if runner is not None and runner.active:
            await runner.stop(cid)
        await ctl.stop(cid)
        return {}
    if cmd.verb == "reset":  # as POST /reset: the holder of control (or the first to ask)
        await ctl.reset(cid)
        return {}
    # run: as POST /programs/{id}/run
    pid, loops = _program_args(cmd.body)
    await _in_control(ctl, cid)
    if runner is None:
        raise Refusal("unavailable", "this pendant runs no programs", status=503)
    try:
        return {"program": await runner.run(pid, loops=loops, client_id=cid)}
    except StoreError as exc:  # no such program: as the REST handler says it
        raise Refusal(exc.code, exc.message, exc.allowed, status=exc.status) from None


async def execute(verb: str, payload: bytes, ctl, runner) -> dict:
    """The answer to one command: ``{"ok": true, ..., "state"}`` or the REST refusal shape
    ``{"ok": false, "error": {"code", "message", "allowed"}}``, with ``verb``, ``ref``,
    ``sent`` (echoed), ``received`` and ``time`` (the pendant's clock, s since the epoch)."""
    received = time.time()
    head: dict[str, Any] = {"verb": verb, "ref": None, "sent": None, "received": received}
    try:
        cmd = parse(verb, payload)
        head.update(ref=cmd.ref, sent=cmd.sent)  # the sender matches even a refusal
        _check_verb(verb)
        result = await _carry_out(cmd, ctl, runner)
    except Refusal as exc:
        return {**head, "ok": False, **exc.body(), "status": exc.status, "time": time.time()}
    except Exception as exc:  # a bug must not kill the bridge; the sender is told
        body = error_body("internal", f"{verb} failed: {exc!r}")
        return {**head, "ok": False, **body, "status": 500, "time": time.time()}
    return {**head, "ok": True, **result, "time": time.time(), "state": ctl.snapshot()}
