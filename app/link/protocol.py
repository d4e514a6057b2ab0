"""Protocol v1 vocabulary shared by the driver and the simulated arm (see docs/protocol.md).

Pure functions: number formatting and parsing, command lines, and parsing of the lines the arm
sends (banner, info, status, replies). No I/O.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum

from app.link.crc import split_crc, with_crc

PROTOCOL_VERSION = 1
MAX_LINE = 48  # bytes including the newline
RX_WINDOW = 63  # bytes of the UNO's UART ring
CHANNELS = 6
ESTOP = b"!"
STATUS_QUERY = b"?"
RESET = b"\x18"
STATES = ("Limp", "Idle", "Move", "Jog", "Stop")
BANNER_PREFIX = "[ARMPENDANT "
# Why the arm's board last started, the banner's ``RST:`` field (an older firmware has none).
RESET_CAUSES = ("power-on", "reset-pin", "watchdog", "brown-out", "unknown")


class Err(IntEnum):
    UNKNOWN = 1
    SYNTAX = 2
    CHECKSUM = 3
    LIMIT = 4
    COUNT = 5
    TOO_LONG = 6
    STOPPED = 7
    NOT_POWERED = 8
    SPEED = 9
    SETTING = 10
    EEPROM = 11
    BUSY = 12  # a setting that moves a servo ($T $L $E) while something moves


# Commands that may be sent without ``*HH`` (they cannot move anything).
CRC_OPTIONAL = frozenset({"$I", "$S", "H"})

_NUMBER = re.compile(r"[+-]?[0-9]{1,7}(\.[0-9])?")


def fmt(value: float) -> str:
    """One decimal at most, trailing ``.0`` omitted, half away from zero, never ``-0``."""
    tenths = int(abs(value) * 10 + 0.5 + 1e-9)
    sign = "-" if value < 0 and tenths else ""
    whole, frac = divmod(tenths, 10)
    return f"{sign}{whole}" if frac == 0 else f"{sign}{whole}.{frac}"


def parse_number(token: str) -> float | None:
    """A protocol number (``-12.5``, ``90``), or None if it is not one."""
    return float(token) if _NUMBER.fullmatch(token) else None


# ---------------------------------------------------------------- host -> arm lines


def line(body: str) -> bytes:
    """The wire bytes of a command: ``BODY*HH\\n``."""
    return (with_crc(body) + "\n").encode("ascii")


def _values(values: Sequence[float]) -> str:
    return " ".join(fmt(v) for v in values)


def _exact(values: Sequence[float], n: int, what: str) -> Sequence[float]:
    if len(values) != n:
        raise ValueError(f"{what} takes {n} values, got {len(values)}")
    return values


def power_up_body(pose6: Sequence[float]) -> str:
    return f"P {_values(_exact(pose6, 6, 'P'))}"


def move_body(q5: Sequence[float], gripper: float | None = None, speed: float | None = None) -> str:
    parts = [f"M {_values(_exact(q5, 5, 'M'))}"]
    if gripper is not None:
        parts.append(fmt(gripper))
    if speed is not None:
        parts.append(f"F{fmt(speed)}")
    return " ".join(parts)


def jog_body(q5: Sequence[float]) -> str:
    return f"J {_values(_exact(q5, 5, 'J'))}"


def gripper_body(g: float, speed: float | None = None) -> str:
    return f"G {fmt(g)}" if speed is None else f"G {fmt(g)} F{fmt(speed)}"


def speed_body(v: float) -> str:
    return f"F {fmt(v)}"


# ---------------------------------------------------------------- arm -> host lines


@dataclass(frozen=True)
class ArmStatus:
    state: str
    angles: tuple[float, ...]
    targets: tuple[float, ...]
    seq: int
    received_at: float = 0.0


@dataclass(frozen=True)
class ChannelInfo:
    channel: int
    min_deg: float
    max_deg: float
    vmax: float
    home: float


@dataclass(frozen=True)
class ArmInfo:
    firmware: str
    version: str
    protocol: int
    channel_count: int
    rx_window: int
    deadman_ms: int
    eeprom_valid: bool
    channels: tuple[ChannelInfo, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class Reply:
    """``ok`` (code 0) or ``error:N detail``."""

    code: int
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.code == 0


def status_line(state: str, angles: Sequence[float], targets: Sequence[float], seq: int) -> str:
    body = f"<{state}|A:{','.join(map(fmt, angles))}|T:{','.join(map(fmt, targets))}|N:{seq}>"
    return with_crc(body)


def parse_reply(text: str) -> Reply | None:
    if text == "ok":
        return Reply(0)
    m = re.fullmatch(r"error:([0-9]{1,3})(?: (\S.*))?", text)
    return Reply(int(m.group(1)), m.group(2) or "") if m else None


def verified(raw: bytes) -> str | None:
    """The body of an arm ``...*HH`` line if its CRC is right and it is ASCII, else None."""
    body, good = split_crc(raw)
    if not good:
        return None
    try:
        return body.decode("ascii")
    except UnicodeDecodeError:
        return None


def _floats(text: str, n: int) -> tuple[float, ...] | None:
    parts = text.split(",")
    vals = tuple(parse_number(p) for p in parts)
    if len(vals) != n or any(v is None for v in vals):
        return None
    return vals  # type: ignore[return-value]


def parse_status(body: str, received_at: float = 0.0) -> ArmStatus | None:
    m = re.fullmatch(r"<([A-Za-z]+)\|A:([^|]*)\|T:([^|]*)\|N:([0-9]{1,5})>", body)
    if not m or m.group(1) not in STATES:
        return None
    angles = _floats(m.group(2), CHANNELS)
    targets = _floats(m.group(3), CHANNELS)
    if angles is None or targets is None:
        return None
    return ArmStatus(m.group(1), angles, targets, int(m.group(4)), received_at)


def bracket_fields(body: str) -> list[str] | None:
    """``[A|B:1|C:2]`` -> ``["A", "B:1", "C:2"]``."""
    if len(body) < 2 or body[0] != "[" or body[-1] != "]":
        return None
    return body[1:-1].split("|")


def _kv(fields: list[str]) -> dict[str, str]:
    return dict(f.split(":", 1) for f in fields if ":" in f)


def parse_info(body: str) -> ArmInfo | None:
    fields = bracket_fields(body)
    if not fields or fields[0] != "INFO":
        return None
    kv = _kv(fields[1:])
    try:
        return ArmInfo(
            firmware=kv["FW"],
            version=kv["V"],
            protocol=int(kv["P"]),
            channel_count=int(kv["CH"]),
            rx_window=int(kv["RX"]),
            deadman_ms=int(kv.get("DM", "500")),
            eeprom_valid=kv.get("EE", "0") == "1",
        )
    except (KeyError, ValueError):
        return None


def parse_channel(body: str) -> ChannelInfo | None:
    fields = bracket_fields(body)
    if not fields or not fields[0].startswith("CH:"):
        return None
    kv = _kv(fields)
    try:
        return ChannelInfo(
            int(kv["CH"]),
            float(kv["MIN"]),
            float(kv["MAX"]),
            float(kv["VMAX"]),
            float(kv.get("HOME", "0")),
        )
    except (KeyError, ValueError):
        return None


def is_banner(body: str) -> bool:
    return body.startswith(BANNER_PREFIX) and body.endswith("]")


def banner_reset_cause(body: str) -> str | None:
    """The ``RST:`` cause of a banner (``[ARMPENDANT 1 firmware 0.1.0|RST:watchdog]``), or None
    when the banner has no such field (older firmware) or an unknown word."""
    fields = bracket_fields(body) if is_banner(body) else None
    kv = _kv(fields[1:]) if fields else {}
    cause = kv.get("RST")
    return cause if cause in RESET_CAUSES else None


def restart_words(cause: str | None) -> str:
    """A restart of the arm's controller, in words for the user."""
    if cause in ("watchdog", "brown-out"):
        return f"the arm's controller restarted itself: {cause}"
    if cause == "reset-pin":
        return "the arm's controller was reset (reset pin)"
    if cause == "power-on":
        return "the arm's controller was powered off and on"
    return "the arm's controller restarted (cause unknown)"
