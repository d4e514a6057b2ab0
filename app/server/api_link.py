"""REST for the arm's serial link (issue 13 item 1): the ports this machine has, and a switch
of port or baud at run time (remembered for the next start)."""

from __future__ import annotations

import os
import re
from typing import Literal

from fastapi import APIRouter, Depends
from pydantic import Field
from starlette.concurrency import run_in_threadpool

from app.link.ports import list_serial_ports

from .api_common import Ctl, Empty, StrictBody, Who, client_seen, ok_with_state
from .errors import Refusal

router = APIRouter(prefix="/api/v1", tags=["link"], dependencies=[Depends(client_seen)])

BAUDS = (9600, 19200, 38400, 57600, 115200)


class LinkIn(StrictBody):
    port: str = Field(
        min_length=1,
        max_length=256,
        pattern=r"^[^\x00-\x1f]+$",
        description="'sim', a device such as /dev/ttyUSB0 or /dev/rfcomm0, or a pyserial URL",
    )
    baud: Literal[9600, 19200, 38400, 57600, 115200] = 115200


SERIAL_DIRS = ("/dev/tty", "/dev/pts/", "/dev/rfcomm", "/dev/serial/", "/dev/cu.")
NETWORK = re.compile(r"^(socket|rfc2217)://[A-Za-z0-9.\-]+:\d{1,5}$")


def check_port(port: str) -> None:
    """Only what can be an arm: ``sim``, a serial device (followed through symlinks such as
    /dev/serial/by-id/...) or a serial-over-network URL; never any other file or device."""
    if port == "sim" or NETWORK.match(port):
        return
    if port.startswith("/") and os.path.realpath(port).startswith(SERIAL_DIRS):
        return
    raise Refusal(
        "validation",
        f"port {port!r} is not a serial port: give sim, a serial device such as /dev/ttyUSB0, "
        "/dev/ttyACM0 or /dev/rfcomm0, or socket://host:port",
        {"port": ["sim", "/dev/tty*", "/dev/rfcomm*", "/dev/serial/by-id/*", "socket://host:port"]},
        status=422,
    )


def _ports() -> dict:
    found = [
        {"device": p.device, "kind": p.kind, "description": p.description, "vid": p.vid,
         "pid": p.pid, "manufacturer": p.manufacturer}
        for p in list_serial_ports()
    ]  # fmt: skip
    sim = {"device": "sim", "kind": "sim", "description": "the built-in simulated arm"}
    return {"ports": [*found, sim], "bauds": list(BAUDS)}


@router.get("/ports")
async def ports(ctl: Ctl) -> dict:
    """Serial ports found (USB with vendor and product, Bluetooth rfcomm), then ``sim``; and
    the link in use."""
    found = await run_in_threadpool(_ports)
    return {**found, "current": {"port": ctl.link.url, "baud": ctl.link.baud}}


@router.post("/link/disconnect")
async def disconnect_link(ctl: Ctl, who: Who, body: Empty | None = None) -> dict:
    """Let go of the arm's port (to flash the board, or use it from another program);
    ``POST /link`` connects again. Refused (409) while the arm moves or a program runs."""
    return ok_with_state(ctl, link=await ctl.disconnect_link(who.id))


@router.post("/link")
async def switch_link(ctl: Ctl, who: Who, body: LinkIn) -> dict:
    """Drive the arm on another port or baud now. The port is checked first (the armpendant
    firmware must answer): no such port, no permission (the dialout group), busy, no answer
    (try 9600 for an HC-05), other firmware or protocol get a 422 saying which and what to
    do, and the old link stays. Refused (409) while the arm moves or a program runs."""
    check_port(body.port)
    return ok_with_state(ctl, link=await ctl.switch_link(body.port, body.baud, who.id))
