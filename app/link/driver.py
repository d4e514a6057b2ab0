"""``ArmLink``: the asyncio driver for the arm over any pyserial URL, or ``"sim"``.

Blocking pyserial I/O runs on two threads per connection (a reader and a writer); lines reach
the event loop through ``call_soon_threadsafe``, so the loop never blocks. Character-counting
flow control keeps at most ``RX`` unanswered bytes on the wire. A lost link (closed port, no
status for three report periods, no reply, a run of garbage, an unexpected banner) fails every
pending command with ``LinkDown``, drops queued motion (never replayed) and reconnects with
backoff: Ctrl-X, banner, ``$I``, ``$R``. Powering up (``P``) is left to the caller.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import serial

from app.link import probe
from app.link import protocol as p
from app.listeners import Listeners

log = logging.getLogger(__name__)

MAX_GARBAGE_LINE = 256


class LinkDown(Exception):
    """The link is not connected (or went down while the command was pending)."""


class CommandRefused(Exception):
    """The arm answered ``error:N``."""

    def __init__(self, code: int, detail: str = "", line: str = "") -> None:
        super().__init__(f"error:{code}{' ' + detail if detail else ''} ({line})")
        self.code, self.detail, self.line = code, detail, line


@dataclass(frozen=True)
class LinkEvent:
    kind: str  # "connected", "lost", "garbage", "refused", "dropped", "restarted"
    message: str = ""
    at: float = field(default_factory=time.monotonic)


@dataclass
class LinkStats:
    connects: int = 0
    losses: int = 0
    refused: int = 0
    dropped_commands: int = 0
    superseded_jogs: int = 0
    lines_sent: int = 0
    max_inflight_bytes: int = 0


@dataclass
class _Pending:
    body: str
    data: bytes
    future: asyncio.Future[Any]
    motion: bool = False
    jog: bool = False
    lines: list[str] = field(default_factory=list)
    sent_at: float = 0.0


class _Connection:
    """One open port with its reader and writer threads."""

    def __init__(self, port: serial.SerialBase, on_data: Callable[[list[bytes] | str], None]):
        self.port = port
        self._on_data = on_data
        self._stop = threading.Event()
        self._out: queue.Queue[bytes | None] = queue.Queue()
        fd = getattr(port, "fd", None)  # pyserial's posix ports; None for socket:// etc.
        self._fd: int | None = fd if isinstance(fd, int) else None
        self._wlock = threading.Lock()
        self._backlog = 0  # chunks handed to the writer thread and not yet written
        self._threads = [
            threading.Thread(target=self._read_loop, name="armlink-rx", daemon=True),
            threading.Thread(target=self._write_loop, name="armlink-tx", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def write(self, data: bytes) -> None:
        """Queue bytes in order. On a posix port (non-blocking fd underneath pyserial) with
        nothing queued, write at once without blocking; whatever does not fit goes to the
        writer thread, which may block up to the write timeout."""
        with self._wlock:
            if self._fd is not None and not self._backlog:
                try:
                    data = data[os.write(self._fd, data) :]
                except BlockingIOError:
                    pass
                except OSError as exc:
                    self._on_data(f"write failed: {exc}")
                    return
                if not data:
                    return
            self._backlog += 1
        self._out.put(data)

    def write_now(self, data: bytes) -> None:
        """Bypass the queue (the E-stop byte), from any thread, without blocking."""
        if self._fd is not None:
            if os.write(self._fd, data) != len(data):
                raise OSError("port buffer full")
        else:
            self.port.write(data)

    def _read_loop(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            try:
                chunk = self.port.read(self.port.in_waiting or 1)
            except Exception as exc:  # pyserial raises several types for a dead port
                if not self._stop.is_set():
                    self._on_data(f"read failed: {exc}")
                return
            if not chunk:
                continue
            buf += chunk
            if b"\n" not in buf:
                if len(buf) > MAX_GARBAGE_LINE:
                    self._on_data([bytes(buf)])
                    buf.clear()
                continue
            *lines, rest = bytes(buf).split(b"\n")
            buf = bytearray(rest)
            self._on_data([ln[:-1] if ln.endswith(b"\r") else ln for ln in lines])

    def _write_loop(self) -> None:
        while True:
            data = self._out.get()
            if data is None or self._stop.is_set():
                return
            try:
                self.port.write(data)
            except Exception as exc:
                if not self._stop.is_set():
                    self._on_data(f"write failed: {exc}")
                return
            with self._wlock:
                self._backlog -= 1

    def close(self) -> None:
        self._stop.set()
        self._out.put(None)
        with contextlib.suppress(Exception):
            self.port.reset_output_buffer()  # do not leave a stale command on the wire
        with contextlib.suppress(Exception):
            self.port.close()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(timeout=1)


SIM_SILENCE_S = 2.0  # how long the embedded simulated arm may be silent before the link drops


class ArmLink:
    """Driver for one arm. ``url``: a pyserial URL (``/dev/ttyUSB0``, ``socket://h:p``, ...) or
    ``"sim"`` (an in-process simulated arm on a pty, exposed as ``.sim``)."""

    def __init__(
        self,
        url: str = "sim",
        baud: int = 115200,
        *,
        robot_file: str | None = None,
        status_period_ms: int | None = None,
        reply_timeout: float = 1.0,
        command_timeout: float = 2.0,
        handshake_timeout: float = 3.0,
        garbage_limit: int = 5,
        status_margin: float = 0.3,
        backoff: tuple[float, float] = (0.1, 5.0),
    ) -> None:
        self.url, self.baud, self.robot_file = url, baud, robot_file
        self.status_period_ms = status_period_ms or (100 if baud >= 57600 else 500)
        self.reply_timeout = reply_timeout
        self.command_timeout = command_timeout
        self.handshake_timeout = handshake_timeout
        self.garbage_limit = garbage_limit
        self.status_margin = status_margin  # slack on "3 report periods" for a busy host
        if url == "sim":
            # the embedded simulated arm runs in this process: its silence is this host
            # starved (CPU, the GIL), not a cable pulled, and dropping the link for it would
            # make the user confirm the pose again for nothing
            self.status_margin = max(status_margin, SIM_SILENCE_S)
            self.reply_timeout = max(reply_timeout, SIM_SILENCE_S)
        self.backoff = backoff
        self.state = "closed"
        self.info: p.ArmInfo | None = None
        self.status: p.ArmStatus | None = None
        self.stats = LinkStats()
        self.last_error = ""
        # The banner's RST: field: why the arm's board last started (None: an older firmware).
        self.reset_cause: str | None = None
        # Set when the arm restarted under a connected link (its boot banner arrived
        # unasked): the cause, until the caller takes it (take_restart()).
        self.restart_cause: str | None = None
        self._was_powered = False  # a status since the last connect showed the arm powered
        self.sim: Any = None
        self._listeners: Listeners[Any] = Listeners("link")
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._conn: _Connection | None = None
        self._gen = 0
        self._queue: deque[_Pending] = deque()
        self._inflight: deque[_Pending] = deque()
        self._inflight_bytes = 0
        self._rx_window = p.RX_WINDOW
        self._banner: asyncio.Event | None = None
        self._down: asyncio.Future[str] | None = None
        self._handshaking = False
        self._fresh_status: asyncio.Event | None = None
        self._garbage_run = 0
        self._last_status_at = 0.0

    # ------------------------------------------------------------------ public API

    def add_listener(self, cb: Callable[[Any], None]) -> Callable[[], None]:
        return self._listeners.add(cb)

    async def start(self) -> None:
        if self._task:
            return
        self._loop = asyncio.get_running_loop()
        if self.url == "sim" and self.sim is None:
            from app.link.pty_sim import start_pty_sim

            self.sim = await asyncio.to_thread(start_pty_sim, self.baud, robot_file=self.robot_file)
        self.state = "connecting"
        self._task = asyncio.create_task(self._run(), name="armlink")

    async def close(self) -> None:
        task, self._task = self._task, None
        if task:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        await self._teardown("closed")
        self.state = "closed"
        if self.sim is not None:
            await asyncio.to_thread(self.sim.stop)
            self.sim = None

    def take_restart(self) -> str | None:
        """The cause of a restart of the arm seen since the last call (None: none seen)."""
        cause, self.restart_cause = self.restart_cause, None
        return cause

    @property
    def port_url(self) -> str:
        return self.sim.link_path if self.url == "sim" and self.sim else self.url

    async def wait_connected(self, timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while self.state != "connected":
            if time.monotonic() > deadline:
                raise TimeoutError(f"link not connected ({self.last_error})")
            await asyncio.sleep(0.01)

    def estop(self) -> None:
        """Send the realtime ``!`` at once (sync, any thread); queued motion is dropped."""
        conn = self._conn
        if conn is None:
            raise LinkDown("not connected")
        try:
            conn.write_now(p.ESTOP)
        except Exception as exc:
            raise LinkDown(f"estop write failed: {exc}") from exc
        if self._loop:
            self._loop.call_soon_threadsafe(self._drop_queued_motion)

    async def power_up(self, pose6: Sequence[float]) -> None:
        await self._command(p.power_up_body(pose6), motion=True)

    async def move(
        self, q5: Sequence[float], gripper: float | None = None, speed: float | None = None
    ) -> None:
        await self._command(p.move_body(q5, gripper, speed), motion=True)

    async def jog(self, q5: Sequence[float]) -> bool:
        """Send a jog setpoint. If the window is full the newest setpoint replaces the queued
        one (latest wins): the replaced call returns False, an acknowledged one True."""
        return bool(await self._command(p.jog_body(q5), motion=True, jog=True))

    async def gripper(self, g: float, speed: float | None = None) -> None:
        await self._command(p.gripper_body(g, speed), motion=True)

    async def set_speed(self, v: float) -> None:
        await self._command(p.speed_body(v))

    async def halt(self) -> None:
        await self._command("H")

    async def clear(self) -> None:
        await self._command("$X")

    async def query_status(self) -> None:
        """Ask for one status report now (realtime ``?``)."""
        if self._conn is None or self.state != "connected":
            raise LinkDown("not connected")
        self._conn.write(p.STATUS_QUERY)

    async def command(self, body: str, timeout: float | None = None) -> list[str]:
        """Send a raw command (CRC added); returns the ``[...]`` lines before its ``ok``."""
        motion = body.strip()[:1] in ("P", "M", "J", "G")
        return await self._command(body, motion=motion, timeout=timeout)

    # ------------------------------------------------------------------ commands

    async def _command(
        self, body: str, *, motion: bool = False, jog: bool = False, timeout: float | None = None
    ) -> Any:
        if self.state != "connected" or self._loop is None:
            raise LinkDown(f"link {self.state}")
        return await self._submit(body, motion=motion, jog=jog, timeout=timeout)

    async def _submit(
        self, body: str, *, motion: bool = False, jog: bool = False, timeout: float | None = None
    ) -> Any:
        data = p.line(body)
        if len(data) > p.MAX_LINE:
            raise ValueError(f"line over {p.MAX_LINE} bytes: {data!r}")
        assert self._loop is not None
        fut: asyncio.Future[Any] = self._loop.create_future()
        queued_jog = (
            next((q for q in self._queue if q.jog and not q.future.done()), None) if jog else None
        )
        if queued_jog is not None:
            queued_jog.future.set_result(False)
            queued_jog.body, queued_jog.data, queued_jog.future = body, data, fut
            self.stats.superseded_jogs += 1
        else:
            self._queue.append(_Pending(body, data, fut, motion=motion, jog=jog))
        self._pump()
        return await asyncio.wait_for(fut, timeout or self.command_timeout)

    def _pump(self) -> None:
        while self._queue and self._conn is not None:
            item = self._queue[0]
            if item.future.done():
                self._queue.popleft()
                continue
            if self._inflight_bytes + len(item.data) > self._rx_window:
                return
            self._queue.popleft()
            item.sent_at = time.monotonic()
            self._inflight.append(item)
            self._inflight_bytes += len(item.data)
            self.stats.lines_sent += 1
            self.stats.max_inflight_bytes = max(self.stats.max_inflight_bytes, self._inflight_bytes)
            self._conn.write(item.data)

    def _drop_queued_motion(self) -> None:
        keep: deque[_Pending] = deque()
        for item in self._queue:
            if item.motion and not item.future.done():
                item.future.set_exception(CommandRefused(7, "estop", item.body))
            elif not item.future.done():
                keep.append(item)
        self._queue = keep

    # ------------------------------------------------------------------ arm lines

    def _post(self, gen: int) -> Callable[[list[bytes] | str], None]:
        def post(data: list[bytes] | str) -> None:
            loop = self._loop
            if loop is not None and not loop.is_closed():
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(self._on_data, gen, data)

        return post

    def _on_data(self, gen: int, data: list[bytes] | str) -> None:
        if gen != self._gen:
            return
        if isinstance(data, str):
            self._lose(data)
            return
        for raw in data:
            if gen != self._gen:
                return
            self._on_line(raw)

    def _on_line(self, raw: bytes) -> None:
        reply = p.parse_reply(raw.decode("ascii", "replace")) if b"*" not in raw else None
        if reply is not None:
            self._on_reply(reply)
            return
        body = p.verified(raw)
        if body is None:
            if self._banner is None:  # a partial line before the banner is not garbage
                self._on_garbage(raw)
            return
        if body.startswith("<"):
            status = p.parse_status(body, time.monotonic())
            if status is None:
                self._on_garbage(raw)
                return
            self._on_status(status)
        elif p.is_banner(body):
            cause = p.banner_reset_cause(body)
            self.reset_cause = cause
            if self._banner is not None:
                self._banner.set()
            if not self._handshaking and self.state == "connected":
                # the arm restarted by itself: its boot banner came unasked
                self._restarted(cause)
                self._lose(f"arm reset (unexpected banner, {self.restart_cause})")
        elif body.startswith("[") and self._inflight:
            self._inflight[0].lines.append(body)
        else:
            self._on_garbage(raw)
            return
        self._garbage_run = 0

    def _on_reply(self, reply: p.Reply) -> None:
        if not self._inflight:
            self._on_garbage(b"unexpected reply")
            return
        self._garbage_run = 0
        item = self._inflight.popleft()
        self._inflight_bytes -= len(item.data)
        if not item.future.done():
            if reply.ok:
                item.future.set_result(True if item.jog else item.lines)
            else:
                self.stats.refused += 1
                item.future.set_exception(CommandRefused(reply.code, reply.detail, item.body))
                self._emit(LinkEvent("refused", f"error:{reply.code} {reply.detail} ({item.body})"))
        self._pump()

    def _restarted(self, cause: str | None) -> None:
        self._was_powered = False  # reported now, not again on the reconnect
        self.restart_cause = cause or "unknown"
        self._emit(LinkEvent("restarted", self.restart_cause))

    def _on_status(self, status: p.ArmStatus) -> None:
        if status.state != "Limp" and not self._handshaking:
            self._was_powered = True
        self.status = status
        self._last_status_at = time.monotonic()
        if self._fresh_status is not None:
            self._fresh_status.set()
        self._emit(status)

    def _on_garbage(self, raw: bytes) -> None:
        self._garbage_run += 1
        self._emit(LinkEvent("garbage", repr(raw[:60])))
        if self._garbage_run >= self.garbage_limit and self.state == "connected":
            self._lose(f"{self._garbage_run} garbage lines in a row")

    def _emit(self, event: Any) -> None:
        self._listeners.notify(event)

    # ------------------------------------------------------------------ connection

    def _lose(self, message: str) -> None:
        self.last_error = message
        if self._down is not None and not self._down.done():
            self._down.set_result(message)

    async def _run(self) -> None:
        delay = self.backoff[0]
        while True:
            self.state = "connecting"
            message = await self._session()
            self.last_error = message
            was_connected = self.state == "connected"
            self.state = "lost"  # refuse new commands while the port closes
            await self._teardown("lost")
            self.stats.losses += was_connected
            self._emit(LinkEvent("lost", message))
            if was_connected:
                delay = self.backoff[0]
            await asyncio.sleep(delay)
            delay = min(delay * 2, self.backoff[1])

    async def _session(self) -> str:
        """Connect, handshake and serve until the link is lost; returns why it ended."""
        assert self._loop is not None
        self._down = self._loop.create_future()
        self._gen += 1
        try:
            port = await asyncio.to_thread(
                serial.serial_for_url,
                self.port_url,
                baudrate=self.baud,
                timeout=0.05,
                write_timeout=1.0,
                # one pendant per arm: a second process (another pendant, a serial
                # monitor opened with the same lock) cannot open the port beside us
                exclusive=True,
            )
        except Exception as exc:  # in words, with what to do (the dialout group, ...)
            verdict = probe.open_error(self.port_url, self.baud, exc)
            return f"{verdict.message}: {verdict.advice}"
        with contextlib.suppress(Exception):
            port.reset_input_buffer()
            port.reset_output_buffer()
        self._conn = _Connection(port, self._post(self._gen))
        try:
            await self._handshake()
        except (TimeoutError, LinkDown, CommandRefused, ValueError) as exc:
            if self._down.done():
                return self._down.result()
            if isinstance(exc, TimeoutError):
                other = probe.OTHER_BAUD.get(self.baud, 9600)
                return (
                    f"no answer from the arm on {self.port_url} at {self.baud} baud: is the "
                    "armpendant firmware flashed (armpendant flash)? An HC-05 left at its "
                    f"factory rate talks 9600: try --baud {other}"
                )
            return f"handshake failed: {exc}"
        self.state = "connected"
        self.stats.connects += 1
        if self._was_powered and self.status is not None and self.status.state == "Limp":
            # powered before the link was lost, limp now: only a restart of its board does
            # that (a Ctrl-X keeps the power); its banner said why (the boot banner may have
            # come during the handshake, unseen as such)
            self._restarted(self.reset_cause)
        self._was_powered = False
        self._last_status_at = time.monotonic()
        info = self.info
        self._emit(LinkEvent("connected", f"{info.firmware if info else '?'} on {self.url}"))
        watchdog = asyncio.create_task(self._watchdog())
        try:
            return await self._down
        finally:
            watchdog.cancel()

    async def _handshake(self) -> None:
        assert self._conn is not None and self._down is not None
        self._handshaking = True
        self._rx_window = p.RX_WINDOW
        try:
            # One Ctrl-X per attempt: a second one could land after "connected" and halt the
            # arm. A UNO that resets on open may eat it in its bootloader; then its boot banner
            # answers instead. Banners until the $I reply are ignored (the Ctrl-X precedes $I).
            self._banner = asyncio.Event()
            self._conn.write(p.RESET)
            await self._until(self._banner.wait(), self.handshake_timeout)
            self._banner = None
            lines = await self._handshake_command("$I")
            self.info = self._parse_info(lines)
            self._rx_window = self.info.rx_window
            await self._handshake_command(f"$R {self.status_period_ms}")
            # a fresh status before "connected", so listeners never see a stale pose
            self._fresh_status = asyncio.Event()
            self._conn.write(p.STATUS_QUERY)
            await self._until(self._fresh_status.wait(), 1.0 + 200 * 10 / self.baud)
        finally:
            self._fresh_status = None
            self._handshaking = False
            self._banner = None

    async def _handshake_command(self, body: str) -> list[str]:
        return await self._until(self._submit(body), self.handshake_timeout)

    async def _until(self, coro: Any, timeout: float) -> Any:
        """Await ``coro`` unless the link goes down first (LinkDown) or time runs out."""
        assert self._down is not None
        task = asyncio.ensure_future(asyncio.wait_for(coro, timeout))
        done, _ = await asyncio.wait({task, self._down}, return_when=asyncio.FIRST_COMPLETED)
        if task not in done:
            task.cancel()
            raise LinkDown(self._down.result())
        return task.result()

    @staticmethod
    def _parse_info(lines: list[str]) -> p.ArmInfo:
        info = p.parse_info(lines[0]) if lines else None
        if info is None:
            raise ValueError(f"bad $I reply: {lines!r}")
        if info.protocol != p.PROTOCOL_VERSION or info.channel_count != p.CHANNELS:
            raise ValueError(
                f"the arm's firmware {info.firmware} {info.version} speaks protocol "
                f"{info.protocol} with {info.channel_count} channels; this pendant speaks "
                f"protocol {p.PROTOCOL_VERSION} with {p.CHANNELS}: flash the firmware that "
                "comes with this pendant (armpendant flash)"
            )
        channels = tuple(c for c in (p.parse_channel(ln) for ln in lines[1:]) if c)
        return p.ArmInfo(**{**info.__dict__, "channels": channels})

    async def _watchdog(self) -> None:
        period = self.status_period_ms / 1000
        while True:
            await asyncio.sleep(min(period, 0.05))
            now = time.monotonic()
            if now - self._last_status_at > 3 * period + self.status_margin:
                self._lose(f"no status for {now - self._last_status_at:.2f} s")
            if self._inflight:
                wire = self._inflight_bytes * 10 / self.baud
                if now - self._inflight[0].sent_at > self.reply_timeout + 2 * wire:
                    self._lose(f"no reply to {self._inflight[0].body!r}")

    async def _teardown(self, why: str) -> None:
        self._gen += 1
        conn, self._conn = self._conn, None
        if conn is not None:
            await asyncio.to_thread(conn.close)
        dropped = 0
        for item in (*self._inflight, *self._queue):
            if not item.future.done():
                item.future.set_exception(LinkDown(f"link {why}: {item.body!r} dropped"))
                dropped += item.motion
        self._inflight.clear()
        self._queue.clear()
        self._inflight_bytes = 0
        self._garbage_run = 0
        if dropped:
            self.stats.dropped_commands += dropped
            self._emit(LinkEvent("dropped", f"{dropped} motion command(s) dropped, not replayed"))
