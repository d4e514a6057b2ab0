"""The simulated arm: an Arduino UNO running the armpendant firmware, in Python.

Three parts, like the real board:
- ``receive(data)``: the UART receive interrupt. Realtime bytes act at once; the rest go into a
  63-byte ring; a byte that finds the ring full is lost and counted (``overruns``).
- the main loop (a thread, ``start()``): takes bytes from the ring one line at a time, spends
  ``line_time_s`` per line, answers, moves the virtual servos at 50 Hz and sends ``$R`` reports.
- ``execute(line)``: the command interpreter, usable without threads (tests).

Bytes the arm sends go to the ``output`` callable given to ``start()`` (the paced wire).
"""

from __future__ import annotations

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
    ) -> None:
        self.channels: tuple[Channel, ...] = load_channels(robot_file)
        self.builtin = tuple((c.min_deg, c.max_deg) for c in self.channels)
        self.line_time_s = line_time_s
        self.faults = faults or Faults()
        self.stats = SimStats()
        self._clock = clock
        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self._ring: deque[int] = deque()
        self._out: Callable[[bytes], None] = lambda data: None
        self._thread: threading.Thread | None = None
        self._running = False
        self._stall_until = 0.0
        self._reset_pending = False
        self._query_pending = False
        self.trims = [0] * 6
        self.eeprom_valid = False
        self._boot()

    # ------------------------------------------------------------------ state

    def _boot(self) -> None:
        self.limits = list(self.builtin)
        self.current = [c.home for c in self.channels]
        self.targets = list(self.current)
        self.speeds = [0.0] * 6
        self.state = "Limp"
        self.powered = False
        self.sticky = DEFAULT_SPEED
        self.deadman_ms = DEFAULT_DEADMAN_MS
        self.report_ms = 0
        self.seq = 0
        self._line = bytearray()
        self._too_long = False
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
                for c, a, t in zip(self.channels, self.current, self.trims, strict=True)
            ]

    def _halt(self) -> None:
        self.targets = list(self.current)
        self.speeds = [0.0] * 6

    def _settled_state(self) -> str:
        return "Idle" if self.powered else "Limp"

    def banner(self) -> str:
        return with_crc(f"[ARMPENDANT {p.PROTOCOL_VERSION} firmware {FW_VERSION}]")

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
            self._wake.notify()

    def rx_free(self) -> int:
        with self._lock:
            return p.RX_WINDOW - len(self._ring)

    # ------------------------------------------------------------------ main loop

    def start(self, output: Callable[[bytes], None]) -> None:
        """Run the main loop on a thread; ``output`` receives every byte the arm sends."""
        self._out = output
        self._running = True
        self._send_line(self.banner())
        self._thread = threading.Thread(target=self._loop, name="sim-arm", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        with self._lock:
            self._running = False
            self._wake.notify()
        if self._thread:
            self._thread.join(timeout=2)
            self._thread = None

    def stall(self, seconds: float) -> None:
        """Freeze the main loop (no lines, no replies, no motion) for ``seconds``.

        The UART interrupt still runs: bytes fill the ring (and overrun), ``!`` still stops.
        """
        with self._lock:
            self._stall_until = self._clock() + seconds
            self._wake.notify()

    def reboot(self) -> None:
        """Power-cycle: back to Limp with defaults (EEPROM settings kept), banner sent."""
        with self._lock:
            self._ring.clear()
            self._boot()
        self._send_line(self.banner())

    def _send_line(self, text: str) -> None:
        self._out(self.faults.apply((text + "\n").encode("ascii"), "tx"))

    def _loop(self) -> None:
        while True:
            with self._lock:
                if not self._running:
                    return
                now = self._clock()
                if now < self._stall_until:
                    self._wake.wait(self._stall_until - now)
                    self._last_tick = self._clock()
                    continue
                out = self._service(now)
                line = self._take_line() if not out else None
                if not out and line is None:
                    self._wake.wait(self._next_deadline(now) - now)
                    continue
            for text in out:
                self._send_line(text)
            if line is not None:
                if self.line_time_s:
                    time.sleep(self.line_time_s)
                replies = self._line_replies(line)
                for text in replies:
                    self._send_line(text)

    def _next_deadline(self, now: float) -> float:
        deadline = self._last_tick + TICK_S
        if self.report_ms:
            deadline = min(deadline, self._next_report)
        return max(deadline, now + 0.0005)

    def _service(self, now: float) -> list[str]:
        """Reset, status query, servo tick and periodic report; returns lines to send."""
        out: list[str] = []
        if self._reset_pending:
            self._reset_pending = False
            self._line.clear()
            self._too_long = False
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
                return b"\x00TOOLONG" if too_long else line
            if self._too_long:
                continue
            self._line.append(b)
            if len(self._line) > p.MAX_LINE - 1:
                self._too_long = True
                self._line.clear()
        return None

    def _line_replies(self, line: bytes) -> list[str]:
        if line == b"\x00TOOLONG":
            with self._lock:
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
                self._halt()
                self.state = "Idle"
                return
            if not self.powered or self.state in ("Stop", "Fault"):
                return
            for i in range(6):
                err = self.targets[i] - self.current[i]
                step = self.speeds[i] * dt
                if abs(err) <= step + 1e-9:
                    self.current[i] = self.targets[i]
                else:
                    self.current[i] += math.copysign(step, err)
            if self.state == "Move" and self.current == self.targets:
                self.state = "Idle"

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
        if raw.endswith(b"\r"):
            raw = raw[:-1]
        if len(raw) > p.MAX_LINE - 1:
            raise _Refuse(p.Err.TOO_LONG)
        body, crc_ok = split_crc(raw)
        if crc_ok is False:
            raise _Refuse(p.Err.CHECKSUM)
        try:
            text = body.decode("ascii")
        except UnicodeDecodeError:
            raise _Refuse(p.Err.SYNTAX) from None
        tokens = [t for t in text.split(" ") if t]
        if not tokens:
            return []
        cmd, args = tokens[0], tokens[1:]
        handler = self._handlers().get(cmd)
        if handler is None:
            raise _Refuse(p.Err.UNKNOWN)
        if crc_ok is None and cmd not in p.CRC_OPTIONAL:
            raise _Refuse(p.Err.CHECKSUM)
        return handler(args)

    def _handlers(self) -> dict[str, Callable[[list[str]], list[str]]]:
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

    @staticmethod
    def _numbers(args: list[str], counts: tuple[int, ...]) -> list[float]:
        vals = [p.parse_number(a) for a in args]
        if any(v is None for v in vals):
            raise _Refuse(p.Err.SYNTAX)
        if len(vals) not in counts:
            raise _Refuse(p.Err.COUNT)
        return vals  # type: ignore[return-value]

    @staticmethod
    def _integers(args: list[str], count: int) -> list[int]:
        vals = [p.parse_integer(a) for a in args]
        if any(v is None for v in vals):
            raise _Refuse(p.Err.SYNTAX)
        if len(vals) != count:
            raise _Refuse(p.Err.COUNT)
        return vals  # type: ignore[return-value]

    @staticmethod
    def _split_speed(args: list[str]) -> tuple[list[str], float | None]:
        if args and args[-1].startswith("F"):
            v = p.parse_number(args[-1][1:])
            if v is None:
                raise _Refuse(p.Err.SYNTAX)
            return args[:-1], v
        return args, None

    def _check_motion_allowed(self) -> None:
        if self.state in ("Stop", "Fault"):
            raise _Refuse(p.Err.STOPPED)
        if not self.powered:
            raise _Refuse(p.Err.NOT_POWERED)

    def _check_limits(self, values: list[float], first: int = 0) -> None:
        for i, v in enumerate(values, start=first):
            lo, hi = self.limits[i]
            if not lo <= v <= hi:
                raise _Refuse(p.Err.LIMIT, f"ch{i + 1}")

    def _check_speed(self, v: float | None) -> None:
        if v is not None and not 1 <= v <= self.vmax:
            raise _Refuse(p.Err.SPEED)

    @staticmethod
    def _no_args(args: list[str]) -> None:
        if args:
            raise _Refuse(p.Err.COUNT)

    # -- commands

    def _cmd_info(self, args: list[str]) -> list[str]:
        self._no_args(args)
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

    def _cmd_settings(self, args: list[str]) -> list[str]:
        self._no_args(args)
        lines = [with_crc(f"[SET|DM:{self.deadman_ms}|RP:{self.report_ms}|F:{p.fmt(self.sticky)}]")]
        for c, (lo, hi), trim in zip(self.channels, self.limits, self.trims, strict=True):
            lines.append(with_crc(f"[CH:{c.index}|MIN:{p.fmt(lo)}|MAX:{p.fmt(hi)}|TRIM:{trim}]"))
        return lines

    def _cmd_power(self, args: list[str]) -> list[str]:
        vals = self._numbers(args, (6,))
        if self.state in ("Stop", "Fault"):
            raise _Refuse(p.Err.STOPPED)
        self._check_limits(vals)
        self.current = list(vals)
        self._halt()
        self.powered = True
        self.state = "Idle"
        return []

    def _cmd_move(self, args: list[str]) -> list[str]:
        args, v = self._split_speed(args)
        vals = self._numbers(args, (5, 6))
        self._check_motion_allowed()
        self._check_limits(vals)
        self._check_speed(v)
        self._start_move(vals, v if v is not None else self.sticky)
        if self.current == self.targets:
            self.state = "Idle"
        else:
            self.state = "Move"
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

    def _cmd_jog(self, args: list[str]) -> list[str]:
        vals = self._numbers(args, (5,))
        self._check_motion_allowed()
        self._check_limits(vals)
        for i, t in enumerate(vals):
            self.targets[i] = t
            self.speeds[i] = min(self.sticky, self.channels[i].max_speed_dps)
        self.state = "Jog"
        self._last_jog = self._clock()
        return []

    def _cmd_gripper(self, args: list[str]) -> list[str]:
        args, v = self._split_speed(args)
        (g,) = self._numbers(args, (1,))
        self._check_motion_allowed()
        self._check_limits([g], first=5)
        self._check_speed(v)
        self.targets[5] = g
        self.speeds[5] = min(v if v is not None else self.sticky, self.channels[5].max_speed_dps)
        if self.state == "Idle" and self.current[5] != g:
            self.state = "Move"
        return []

    def _cmd_speed(self, args: list[str]) -> list[str]:
        (v,) = self._numbers(args, (1,))
        self._check_speed(v)
        self.sticky = v
        if self.state == "Jog":
            for i in range(5):
                self.speeds[i] = min(v, self.channels[i].max_speed_dps)
        return []

    def _cmd_halt(self, args: list[str]) -> list[str]:
        self._no_args(args)
        self._halt()
        if self.state in ("Move", "Jog"):
            self.state = "Idle"
        return []

    def _cmd_clear(self, args: list[str]) -> list[str]:
        self._no_args(args)
        if self.state in ("Stop", "Fault"):
            self._halt()
            self.state = self._settled_state()
        return []

    def _cmd_deadman(self, args: list[str]) -> list[str]:
        (ms,) = self._integers(args, 1)
        if not 100 <= ms <= 5000:
            raise _Refuse(p.Err.SETTING)
        self.deadman_ms = ms
        return []

    def _cmd_report(self, args: list[str]) -> list[str]:
        (ms,) = self._integers(args, 1)
        if ms != 0 and not 20 <= ms <= 5000:
            raise _Refuse(p.Err.SETTING)
        self.report_ms = ms
        self._next_report = self._clock() + ms / 1000
        return []

    def _channel(self, ch: float) -> int:
        if ch != int(ch) or not 1 <= ch <= 6:
            raise _Refuse(p.Err.SETTING)
        return int(ch) - 1

    def _cmd_trim(self, args: list[str]) -> list[str]:
        ch, us = self._integers(args, 2)
        i = self._channel(ch)
        if not -200 <= us <= 200:
            raise _Refuse(p.Err.SETTING)
        self.trims[i] = us
        self.eeprom_valid = True
        return []

    def _cmd_limits(self, args: list[str]) -> list[str]:
        vals = self._numbers(args, (3,))
        i = self._channel(vals[0])
        lo, hi = vals[1], vals[2]
        blo, bhi = self.builtin[i]
        if not blo <= lo < hi <= bhi:
            raise _Refuse(p.Err.SETTING)
        self.limits[i] = (lo, hi)
        self.eeprom_valid = True
        return []

    def _cmd_eeprom_reset(self, args: list[str]) -> list[str]:
        self._no_args(args)
        self.trims = [0] * 6
        self.limits = list(self.builtin)
        self.eeprom_valid = True
        return []
