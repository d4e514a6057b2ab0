"""The simulated arm: an Arduino UNO running the armpendant firmware, in Python.

Three parts, like the real board:
- ``receive(data)``: the UART receive interrupt. Realtime bytes act at once; the rest go into a
  63-byte ring; a byte that finds the ring full is lost and counted (``overruns``).
- the main loop (``poll()``, driven by the wire thread): takes bytes from the ring one line at a
  time, spends ``line_time_s`` per line, answers, moves the servos at 50 Hz, sends ``$R`` reports.
- ``execute(line)``: the command interpreter, usable without threads (tests).

Bytes the arm sends go to the ``output`` callable given to ``attach()`` (the paced wire).
"""

from __future__ import annotations

import functools
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from app.link import protocol as p
from app.link.channels import Channel, load_channels
from app.link.crc import split_crc, with_crc
from app.link.faults import Faults

FW_VERSION = "0.1.0"
TICK_S = 0.02  # 50 Hz servo update
DEFAULT_SPEED = 30.0  # deg/s sticky speed after boot
DEFAULT_DEADMAN_MS = 500
TRIM_EASE = 7 / 8  # a trim eases at 7/8 of the speed the channel has free, as the firmware
TRIM_EASE_CAP_DPS = 100.0  # and never faster than 2 deg per 20 ms frame (the gripper's VMAX is 180)


# (min, max) number of values per command, besides a trailing ``Fv`` on M and G
_COUNTS = {
    "$I": (0, 0), "$S": (0, 0), "P": (6, 6), "M": (5, 6), "J": (5, 5), "G": (1, 1),
    "F": (1, 1), "H": (0, 0), "$X": (0, 0), "$D": (1, 1), "$R": (1, 1), "$T": (2, 2),
    "$L": (3, 3), "$E": (0, 0),
}  # fmt: skip


_TOO_LONG = b"\x00too long"


class _Refuse(Exception):
    def __init__(self, code: p.Err, detail: str = "") -> None:
        super().__init__(code, detail)
        self.code, self.detail = code, detail


@dataclass
class SimStats:
    lines: int = 0
    refused: int = 0
    overruns: int = 0
    reports: int = 0


class SimArm:
    """Protocol state machine + virtual servos. Thread-safe: ``receive`` may run on any thread."""

    def __init__(
        self,
        robot_file: str | os.PathLike[str] | None = None,
        *,
        line_time_s: float = 0.0004,
        faults: Faults | None = None,
        clock: Callable[[], float] = time.monotonic,
        mounting_error_deg: tuple[float, ...] | list[float] | None = None,
    ) -> None:
        self.channels: tuple[Channel, ...] = load_channels(robot_file)
        self.builtin = tuple((c.min_deg, c.max_deg) for c in self.channels)
        self.line_time_s = line_time_s
        self.faults = faults or Faults()
        self.stats = SimStats()
        self._clock = clock
        self._lock = threading.RLock()
        self._ring: deque[int] = deque()
        self._out: Callable[[bytes], None] = lambda data: None
        self._stall_until = 0.0
        self._reset_pending = False
        self._query_pending = False
        self.trims = [0] * 6
        self.trim_now = [0.0] * 6  # the trim in the pulses now: eases toward ``trims``
        self.limits = list(self.builtin)  # in EEPROM ($L): kept across a reboot
        self.eeprom_valid = False
        # how far each servo horn sits off its centre (degrees of q): the physical joint is at
        # the angle its pulse means plus this, until a trim takes it out (bring-up wizard)
        self.mounting_error_deg = list(mounting_error_deg or [0.0] * 6)
        if len(self.mounting_error_deg) != 6:
            raise ValueError("mounting_error_deg: one value per channel (6)")
        self.reset_cause = "power-on"  # why the board last started: the banner's RST field
        self._boot()

    # ------------------------------------------------------------------ state

    def _boot(self) -> None:
        self.current = [c.home for c in self.channels]
        self.targets = list(self.current)
        self.speeds = [0.0] * 6
        self.trim_now = [float(t) for t in self.trims]
        self.state = "Limp"
        self.powered = False
        self.sticky = DEFAULT_SPEED
        self.deadman_ms = DEFAULT_DEADMAN_MS
        self.report_ms = 0
        self.seq = 0
        self._line = bytearray()
        self._too_long = False
        self._busy: tuple[bytes, float] | None = None  # line being parsed, done at
        self._last_jog = 0.0
        self._last_tick = self._clock()
        self._next_report = 0.0

    @property
    def vmax(self) -> float:
        return max(c.max_speed_dps for c in self.channels)

    def pulses_us(self) -> list[int]:
        """Servo pulses now (0 while limp), as the firmware would write them."""
        with self._lock:
            if not self.powered:
                return [0] * 6
            return [
                c.servo.pulse_us(a, t)
                for c, a, t in zip(self.channels, self.current, self.trim_now, strict=True)
            ]

    def real_angles(self) -> list[float] | None:
        """Where the joints physically are (None while limp): the angle each pulse means to
        the model, plus the horn's mounting error. Equal to ``current`` once trimmed."""
        pulses = self.pulses_us()
        if not self.powered:
            return None
        out = []
        for c, us, err in zip(self.channels, pulses, self.mounting_error_deg, strict=True):
            s = c.servo
            out.append(s.center_deg + (us - 1500.0) / (s.sense * s.us_per_deg) + err)
        return out

    def _halt(self, channels: range = range(6)) -> None:
        """Targets = current for ``channels`` (0-based), as the firmware's ``halt(mask)``."""
        for i in channels:
            self.targets[i] = self.current[i]
            self.speeds[i] = 0.0

    def _settled_state(self) -> str:
        return "Idle" if self.powered else "Limp"

    def banner(self) -> str:
        return with_crc(
            f"[ARMPENDANT {p.PROTOCOL_VERSION} firmware {FW_VERSION}|RST:{self.reset_cause}]"
        )

    def status(self) -> str:
        with self._lock:
            line = p.status_line(self.state, self.current, self.targets, self.seq)
            self.seq = (self.seq + 1) & 0xFFFF
            self.stats.reports += 1
            return line

    # ------------------------------------------------------------------ UART interrupt

    def receive(self, data: bytes) -> None:
        """Bytes fully arrived on the UART (the wire has already paced them)."""
        data = self.faults.apply(data, "rx")
        with self._lock:
            for b in data:
                if b == 0x21:  # '!' acts in the interrupt, even during a stall
                    self._halt()
                    self._cut_trims()
                    self.state = "Stop"
                elif b == 0x3F:
                    self._query_pending = True
                elif b == 0x18:
                    self._ring.clear()
                    self._reset_pending = True
                elif len(self._ring) >= p.RX_WINDOW:
                    self.stats.overruns += 1
                else:
                    self._ring.append(b)

    def rx_free(self) -> int:
        with self._lock:
            return p.RX_WINDOW - len(self._ring)

    # ------------------------------------------------------------------ main loop

    def attach(self, output: Callable[[bytes], None]) -> None:
        """Connect the wire: ``output`` receives every byte the arm sends; sends the banner."""
        self._out = output
        self._send_line(self.banner())

    def stall(self, seconds: float) -> None:
        """Freeze the main loop (no lines, no replies, no motion) for ``seconds``.

        The UART interrupt still runs: bytes fill the ring (and overrun), ``!`` still stops.
        """
        with self._lock:
            self._stall_until = self._clock() + seconds

    def reboot(self, cause: str = "power-on") -> None:
        """Restart the board: back to Limp with defaults (EEPROM settings kept), banner sent.

        ``cause`` is what the banner reports, as the firmware reads it from MCUSR:
        ``power-on``, ``reset-pin``, ``watchdog`` (a hung loop) or ``brown-out``.
        """
        if cause not in p.RESET_CAUSES:
            raise ValueError(f"reset cause {cause!r}: one of {', '.join(p.RESET_CAUSES)}")
        with self._lock:
            self._ring.clear()
            self.reset_cause = cause
            self._boot()
        self._send_line(self.banner())

    def _send_line(self, text: str) -> None:
        self._out(self.faults.apply((text + "\n").encode("ascii"), "tx"))

    def poll(self, now: float | None = None) -> float:
        """One pass of the main loop; returns when it next has work (absent new input).

        A line is executed ``line_time_s`` after its newline arrived (the UNO parsing it); the
        next line waits for that, so the ring fills while the arm is busy.
        """
        out: list[str] = []
        with self._lock:
            now = self._clock() if now is None else now
            if now < self._stall_until:
                self._last_tick = now
                return self._stall_until
            out += self._service(now)
            while True:
                if self._busy is None:
                    line = self._take_line()
                    if line is None:
                        break
                    self._busy = (line, now + self.line_time_s)
                line, due = self._busy
                if now < due:
                    break
                self._busy = None
                out += self._line_replies(line)
            deadline = self._last_tick + TICK_S
            if self.report_ms:
                deadline = min(deadline, self._next_report)
            if self._busy is not None:
                deadline = min(deadline, self._busy[1])
        for text in out:
            self._send_line(text)
        return deadline

    def _service(self, now: float) -> list[str]:
        """Reset, status query, servo tick and periodic report; returns lines to send."""
        out: list[str] = []
        if self._reset_pending:
            self._reset_pending = False
            self._line.clear()
            self._too_long = False
            self._busy = None
            self._halt()
            if self.state in ("Move", "Jog"):
                self.state = self._settled_state()
            out.append(self.banner())
        if self._query_pending:
            self._query_pending = False
            out.append(self.status())
        if now - self._last_tick >= TICK_S:
            self.tick(min(now - self._last_tick, 0.1))
            self._last_tick = now
        if self.report_ms and now >= self._next_report:
            out.append(self.status())
            self._next_report = max(self._next_report + self.report_ms / 1000, now)
        return out

    def _take_line(self) -> bytes | None:
        """Move bytes ring -> line buffer; a complete line (or an over-long one) is returned."""
        while self._ring:
            b = self._ring.popleft()
            if b == 0x0A:
                line = bytes(self._line)
                too_long = self._too_long
                self._line.clear()
                self._too_long = False
                return _TOO_LONG if too_long else line
            if self._too_long:
                continue
            self._line.append(b)
            if len(self._line) > p.MAX_LINE - 1:
                self._too_long = True
                self._line.clear()
        return None

    def _line_replies(self, line: bytes) -> list[str]:
        if line is _TOO_LONG:
            self.stats.lines += 1
            self.stats.refused += 1
            return [f"error:{int(p.Err.TOO_LONG)}"]
        return self.execute(line)

    # ------------------------------------------------------------------ motion

    def tick(self, dt: float) -> None:
        """Advance the virtual servos by ``dt`` seconds (50 Hz in the main loop)."""
        with self._lock:
            now = self._clock()
            if self.state == "Jog" and now - self._last_jog > self.deadman_ms / 1000:
                self._halt(range(5))  # the joints J drives; a gripper G move under way finishes
                self.state = "Move" if self.targets[5] != self.current[5] else "Idle"
                return
            if not self.powered:
                self.trim_now = [float(t) for t in self.trims]
                return
            if self.state == "Stop":
                return  # held (an E-stop ended any trim easing: _cut_trims)
            if not self._moving():
                self._ease_trims(dt)  # only at rest: a trim never adds to a motion
            for i in range(6):
                err = self.targets[i] - self.current[i]
                step = self.speeds[i] * dt
                if abs(err) <= step + 1e-9:
                    self.current[i] = self.targets[i]
                else:
                    self.current[i] += math.copysign(step, err)
            if self.state == "Move" and self.current == self.targets:
                self.state = "Idle"

    def _moving(self) -> bool:
        """A servo under way (a move, a jog, the gripper); a jog holding still moves nothing."""
        return self.current != self.targets

    def _trims_easing(self) -> bool:
        return any(now != t for now, t in zip(self.trim_now, self.trims, strict=True))

    def _cut_trims(self) -> None:
        """An E-stop ends a trim easing where it is: the trim reached (whole us, as the
        firmware keeps it) becomes the trim, so nothing eases in after ``$X``."""
        if not self.powered or not self._trims_easing():
            return
        self.trims = [round(t) for t in self.trim_now]
        self.trim_now = [float(t) for t in self.trims]
        self.eeprom_valid = True

    def _ease_trims(self, dt: float) -> None:
        """A trim change moves the pulse no faster than the channel's speed limit: at 7/8 of
        its VMAX, never over 100 deg/s (in us/s through the servo's us/deg); at rest only."""
        for i, c in enumerate(self.channels):
            err = self.trims[i] - self.trim_now[i]
            if err == 0:
                continue
            free = min(c.max_speed_dps, TRIM_EASE_CAP_DPS)
            step = TRIM_EASE * free * abs(c.servo.us_per_deg) * dt
            if abs(err) <= step + 1e-9:
                self.trim_now[i] = float(self.trims[i])
            else:
                self.trim_now[i] += math.copysign(step, err)

    # ------------------------------------------------------------------ interpreter

    def execute(self, raw: bytes) -> list[str]:
        """Interpret one line (without ``\\n``); returns the reply lines, the last ok/error."""
        with self._lock:
            self.stats.lines += 1
            try:
                out = self._execute(raw)
            except _Refuse as r:
                self.stats.refused += 1
                return [f"error:{int(r.code)} {r.detail}" if r.detail else f"error:{int(r.code)}"]
            return [*out, "ok"]

    def _execute(self, raw: bytes) -> list[str]:
        """Checks in the firmware's order: length, checksum, command word, syntax, missing
        checksum, value count, state, limits, speed / setting range."""
        if raw.endswith(b"\r"):
            raw = raw[:-1]
        if len(raw) > p.MAX_LINE - 1:
            raise _Refuse(p.Err.TOO_LONG)
        body, crc_ok = split_crc(raw)
        if crc_ok is False:
            raise _Refuse(p.Err.CHECKSUM)
        tokens = [t for t in body.split(b" ") if t]
        if not tokens:
            return []
        cmd = tokens[0].decode("ascii", "replace")
        handler = self._handlers.get(cmd)
        if handler is None:
            raise _Refuse(p.Err.UNKNOWN)
        values, speed = self._parse_values(cmd, tokens[1:])
        if crc_ok is None and cmd not in p.CRC_OPTIONAL:
            raise _Refuse(p.Err.CHECKSUM)
        lo, hi = _COUNTS[cmd]
        if not lo <= len(values) <= hi:
            raise _Refuse(p.Err.COUNT)
        return handler(values, speed)

    @staticmethod
    def _parse_values(cmd: str, tokens: list[bytes]) -> tuple[list[float], float | None]:
        values: list[float] = []
        speed: float | None = None
        for raw in tokens:
            tok = raw.decode("ascii", "replace")
            if speed is not None:
                raise _Refuse(p.Err.SYNTAX)  # the speed token comes last
            if cmd in ("M", "G") and tok.startswith("F"):
                speed = p.parse_number(tok[1:])
                if speed is None:
                    raise _Refuse(p.Err.SYNTAX)
                continue
            v = p.parse_number(tok)
            if v is None:
                raise _Refuse(p.Err.SYNTAX)
            values.append(v)
        return values, speed

    @functools.cached_property
    def _handlers(self) -> dict[str, Callable[[list[float], float | None], list[str]]]:
        return {
            "$I": self._cmd_info,
            "$S": self._cmd_settings,
            "P": self._cmd_power,
            "M": self._cmd_move,
            "J": self._cmd_jog,
            "G": self._cmd_gripper,
            "F": self._cmd_speed,
            "H": self._cmd_halt,
            "$X": self._cmd_clear,
            "$D": self._cmd_deadman,
            "$R": self._cmd_report,
            "$T": self._cmd_trim,
            "$L": self._cmd_limits,
            "$E": self._cmd_eeprom_reset,
        }

    # -- value helpers

    def _check_motion_allowed(self, power_up: bool = False) -> None:
        if self.state == "Stop":
            raise _Refuse(p.Err.STOPPED)
        if not self.powered and not power_up:
            raise _Refuse(p.Err.NOT_POWERED)

    def _check_limits(self, values: list[float], first: int = 0) -> None:
        for i, v in enumerate(values, start=first):
            lo, hi = self.limits[i]
            if not lo <= v <= hi:
                raise _Refuse(p.Err.LIMIT, f"ch{i + 1}")

    def _check_speed(self, v: float | None, vmax: float | None = None) -> None:
        if v is not None and not 1 <= v <= (vmax or self.vmax):
            raise _Refuse(p.Err.SPEED)

    @staticmethod
    def _whole(values: list[float]) -> list[int]:
        """Channels, ms and us are whole numbers (``100.0`` is fine, ``100.5`` is not)."""
        if any(v != int(v) for v in values):
            raise _Refuse(p.Err.SYNTAX)
        return [int(v) for v in values]

    # -- commands

    def _cmd_info(self, values: list[float], speed: float | None) -> list[str]:
        head = (
            f"[INFO|FW:armpendant-sim|V:{FW_VERSION}|P:{p.PROTOCOL_VERSION}|CH:6|"
            f"RX:{p.RX_WINDOW}|DM:{self.deadman_ms}|EE:{int(self.eeprom_valid)}]"
        )
        lines = [with_crc(head)]
        for c, (lo, hi) in zip(self.channels, self.limits, strict=True):
            lines.append(
                with_crc(
                    f"[CH:{c.index}|MIN:{p.fmt(lo)}|MAX:{p.fmt(hi)}|"
                    f"VMAX:{p.fmt(c.max_speed_dps)}|HOME:{p.fmt(c.home)}]"
                )
            )
        return lines

    def _cmd_settings(self, values: list[float], speed: float | None) -> list[str]:
        head = (
            f"[SET|DM:{self.deadman_ms}|RP:{self.report_ms}|F:{p.fmt(self.sticky)}|"
            f"EE:{int(self.eeprom_valid)}]"
        )
        lines = [with_crc(head)]
        for c, (lo, hi), trim in zip(self.channels, self.limits, self.trims, strict=True):
            lines.append(
                with_crc(f"[SET|CH:{c.index}|MIN:{p.fmt(lo)}|MAX:{p.fmt(hi)}|TRIM:{trim}]")
            )
        return lines

    def _cmd_power(self, values: list[float], speed: float | None) -> list[str]:
        self._check_motion_allowed(power_up=True)
        self._check_limits(values)
        if self.powered:  # already pulsing: never a jump, a move there at the sticky speed
            self._start_move(values, self.sticky)
            self.state = "Idle" if self.current == self.targets else "Move"
            return []
        self.trim_now = [float(t) for t in self.trims]
        self.current = list(values)
        self._halt()
        self.powered = True
        self.state = "Idle"
        return []

    def _cmd_move(self, values: list[float], speed: float | None) -> list[str]:
        self._check_motion_allowed()
        self._check_limits(values)
        self._check_speed(speed)
        self._start_move(values, speed if speed is not None else self.sticky)
        self.state = "Idle" if self.current == self.targets else "Move"
        return []

    def _start_move(self, vals: list[float], v: float) -> None:
        """Synchronised move: every commanded channel arrives at the same time."""
        travel = [abs(t - self.current[i]) for i, t in enumerate(vals)]
        duration = max(travel) / v
        for i, dist in enumerate(travel):
            duration = max(duration, dist / self.channels[i].max_speed_dps)
        for i, t in enumerate(vals):
            self.targets[i] = t
            self.speeds[i] = travel[i] / duration if duration > 0 else 0.0

    def _cmd_jog(self, values: list[float], speed: float | None) -> list[str]:
        self._check_motion_allowed()
        self._check_limits(values)
        for i, t in enumerate(values):
            self.targets[i] = t
            self.speeds[i] = min(self.sticky, self.channels[i].max_speed_dps)
        self.state = "Jog"
        self._last_jog = self._clock()
        return []

    def _cmd_gripper(self, values: list[float], speed: float | None) -> list[str]:
        (g,) = values
        self._check_motion_allowed()
        self._check_limits([g], first=5)
        vmax = self.channels[5].max_speed_dps
        self._check_speed(speed, vmax)
        self.targets[5] = g
        self.speeds[5] = min(speed if speed is not None else self.sticky, vmax)
        if self.state == "Idle" and self.current[5] != g:
            self.state = "Move"
        return []

    def _cmd_speed(self, values: list[float], speed: float | None) -> list[str]:
        (v,) = values
        self._check_speed(v)
        self.sticky = v
        if self.state == "Jog":
            for i in range(5):
                self.speeds[i] = min(v, self.channels[i].max_speed_dps)
        return []

    def _cmd_halt(self, values: list[float], speed: float | None) -> list[str]:
        self._halt()
        if self.state in ("Move", "Jog"):
            self.state = "Idle"
        return []

    def _cmd_clear(self, values: list[float], speed: float | None) -> list[str]:
        if self.state == "Stop":
            self._halt()
            self.state = self._settled_state()
        return []

    def _cmd_deadman(self, values: list[float], speed: float | None) -> list[str]:
        (ms,) = self._whole(values)
        if not 100 <= ms <= 5000:
            raise _Refuse(p.Err.SETTING)
        self.deadman_ms = ms
        return []

    def _cmd_report(self, values: list[float], speed: float | None) -> list[str]:
        (ms,) = self._whole(values)
        if ms != 0 and not 20 <= ms <= 5000:
            raise _Refuse(p.Err.SETTING)
        self.report_ms = ms
        self._next_report = self._clock() + ms / 1000
        return []

    def _check_servo_setting(self) -> None:
        """Settings that move a servo (``$T``, ``$L``, ``$E``) are motion: refused while
        latched or while anything moves, a trim still easing included; limp is fine."""
        if self.state == "Stop":
            raise _Refuse(p.Err.STOPPED)
        if self.powered and (self._moving() or self._trims_easing()):
            raise _Refuse(p.Err.BUSY)

    def _channel(self, ch: int) -> int:
        if not 1 <= ch <= 6:
            raise _Refuse(p.Err.SETTING)
        return int(ch) - 1

    def _cmd_trim(self, values: list[float], speed: float | None) -> list[str]:
        ch, us = self._whole(values)
        self._check_servo_setting()
        i = self._channel(ch)
        if not -200 <= us <= 200:
            raise _Refuse(p.Err.SETTING)
        self.trims[i] = us
        self.eeprom_valid = True
        return []

    def _cmd_limits(self, values: list[float], speed: float | None) -> list[str]:
        (ch,) = self._whole(values[:1])
        self._check_servo_setting()
        i = self._channel(ch)
        lo, hi = values[1], values[2]
        blo, bhi = self.builtin[i]
        if not blo <= lo <= hi <= bhi:
            raise _Refuse(p.Err.SETTING)
        self.limits[i] = (lo, hi)
        self.eeprom_valid = True
        return []

    def _cmd_eeprom_reset(self, values: list[float], speed: float | None) -> list[str]:
        self._check_servo_setting()
        self.trims = [0] * 6
        self.limits = list(self.builtin)
        self.eeprom_valid = True
        return []
