"""Is the armpendant firmware on this port, at this baud? One blocking check with a verdict a
hobbyist can act on: no such port, no permission (the dialout group), port busy, no answer,
bytes that make no sense (another baud), another program on the board, another protocol version.

Used by ``armpendant doctor`` and ``armpendant flash``; blocking, so a server calls it in a
worker thread.
"""

from __future__ import annotations

import errno
import os
import time
from dataclasses import asdict, dataclass

import serial

from app.link import protocol as p

# A UNO resets when the port opens (DTR) and Optiboot waits about a second before the sketch
# starts, so the banner can take 1.5 s; an HC-05 link does not reset the board (Ctrl-X asks).
DEFAULT_TIMEOUT_S = 3.0
OTHER_BAUD = {115200: 9600, 9600: 115200}


@dataclass(frozen=True)
class ProbeResult:
    port: str
    baud: int
    ok: bool
    # None when ok; else a short code: not_found, permission_denied, busy, no_answer,
    # wrong_baud, other_firmware, protocol_mismatch, open_failed
    problem: str | None
    message: str  # what was found, in words
    advice: str = ""  # what to do about it
    firmware: str = ""  # the banner's firmware version, when one came
    protocol: int | None = None
    reset_cause: str | None = None

    def to_json(self) -> dict:
        return asdict(self)


def _fail(port: str, baud: int, problem: str, message: str, advice: str, **kw) -> ProbeResult:
    return ProbeResult(port, baud, False, problem, message, advice, **kw)


def open_error(port: str, baud: int, exc: BaseException) -> ProbeResult:
    """The verdict for a port that would not open."""
    err = getattr(exc, "errno", None)
    text = str(exc)
    if err == errno.ENOENT or "No such file" in text:
        return _fail(
            port,
            baud,
            "not_found",
            f"there is no port {port}",
            "plug the arm in (or bind the HC-05 with rfcomm), then pick its port from the "
            "pendant's port list or `armpendant ports`",
        )
    if err == errno.EACCES or isinstance(exc, PermissionError) or "Permission denied" in text:
        return _fail(
            port,
            baud,
            "permission_denied",
            f"no permission to open {port}",
            "add your user to the dialout group (sudo usermod -aG dialout $USER), "
            "then log out and in again",
        )
    if err in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK) or "lock" in text.lower():
        return _fail(
            port,
            baud,
            "busy",
            f"{port} is in use by another program",
            "close the other program using it (another pendant, the Arduino IDE's serial "
            "monitor, screen, ModemManager) and try again",
        )
    return _fail(port, baud, "open_failed", f"{port} would not open: {text}", "check the cable")


def _banner_fields(body: str) -> tuple[int | None, str]:
    """``[ARMPENDANT 1 firmware 0.1.0|RST:x]`` -> (1, "0.1.0")."""
    head = (p.bracket_fields(body) or [""])[0].split()
    proto = int(head[1]) if len(head) > 1 and head[1].isdigit() else None
    firmware = head[3] if len(head) > 3 else ""
    return proto, firmware


def read_verdict(port: str, baud: int, received: bytes) -> ProbeResult:
    """The verdict from what came back after the port opened and Ctrl-X was sent."""
    other = OTHER_BAUD.get(baud, 9600)
    if not received.strip(b"\r\n\x00"):
        return _fail(
            port,
            baud,
            "no_answer",
            f"no answer from {port} at {baud} baud",
            f"is the armpendant firmware flashed (armpendant flash)? An HC-05 left at its "
            f"factory rate talks 9600: try {other} baud",
        )
    words = []
    for raw in received.split(b"\n"):
        raw = raw.rstrip(b"\r")
        body = p.verified(raw) if raw else None
        if body is not None and p.is_banner(body):
            proto, firmware = _banner_fields(body)
            cause = p.banner_reset_cause(body)
            if proto != p.PROTOCOL_VERSION:
                return _fail(
                    port,
                    baud,
                    "protocol_mismatch",
                    f"the arm's firmware {firmware} speaks protocol {proto}, "
                    f"this pendant speaks {p.PROTOCOL_VERSION}",
                    "flash the firmware that comes with this pendant (armpendant flash)",
                    firmware=firmware,
                    protocol=proto,
                    reset_cause=cause,
                )
            return ProbeResult(
                port,
                baud,
                True,
                None,
                f"armpendant firmware {firmware} (protocol {proto}) answers on {port}",
                firmware=firmware,
                protocol=proto,
                reset_cause=cause,
            )
        try:
            text = raw.decode("ascii")
        except UnicodeDecodeError:
            continue
        if text.strip() and text.isprintable():
            words.append(text.strip())
    if words:
        said = words[0][:40]
        return _fail(
            port,
            baud,
            "other_firmware",
            f"something answers on {port}, but not the armpendant firmware (it said {said!r})",
            "flash the armpendant firmware (armpendant flash)",
        )
    return _fail(
        port,
        baud,
        "wrong_baud",
        f"{port} sends bytes that make no sense at {baud} baud",
        f"the board talks another baud: try {other} (an HC-05 at its factory rate is 9600)",
    )


def probe(port: str, baud: int = 115200, timeout: float = DEFAULT_TIMEOUT_S) -> ProbeResult:
    """Open ``port`` exclusively, ask for the banner (Ctrl-X, again each second) and judge."""
    if "://" not in port and not os.path.exists(port):
        return open_error(port, baud, FileNotFoundError(errno.ENOENT, "No such file", port))
    try:
        ser = serial.serial_for_url(port, baud, timeout=0.05, exclusive=True)
    except (OSError, serial.SerialException) as exc:
        return open_error(port, baud, exc)
    received = b""
    try:
        deadline = time.monotonic() + timeout
        next_ask = time.monotonic() + 0.1
        while time.monotonic() < deadline:
            if time.monotonic() >= next_ask:
                ser.write(p.RESET)
                next_ask = time.monotonic() + 1.0
            received += ser.read(max(1, ser.in_waiting))
            verdict = read_verdict(port, baud, received)
            if verdict.ok or verdict.problem == "protocol_mismatch":
                return verdict
        return read_verdict(port, baud, received)
    except (OSError, serial.SerialException) as exc:
        return _fail(port, baud, "open_failed", f"{port} failed while reading: {exc}", "")
    finally:
        ser.close()
