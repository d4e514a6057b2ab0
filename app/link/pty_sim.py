"""The simulated arm on a real pseudo-terminal, paced at the baud rate like the UNO's UART.

A pty moves bytes instantly, so one wire thread here paces them: a byte reaches the arm's
receive interrupt 10 bit-times after the previous one (reading from the pty only as fast as the
wire would carry), and the arm's output leaves at the same rate. The same thread runs the
arm's main loop (``SimArm.poll``), so there is no thread hand-off inside the arm.
``.path`` is the ``/dev/pts/N`` any serial tool can open; ``.link_path`` is a symlink to it
that survives ``disconnect()``.
"""

from __future__ import annotations

import contextlib
import os
import select
import tempfile
import threading
import time
import tty
from pathlib import Path

from app.link.faults import Faults
from app.link.sim import SimArm

_MIN_SLEEP = 0.0002


class _Pacer:
    """Virtual wire timeline: a byte is delivered 10 bit-times after the previous one, and never
    before it was handed in (``feed``); ``due`` returns the bytes that have fully arrived by now.
    """

    def __init__(self, baud: int) -> None:
        self.byte_time = 10.0 / baud
        self._free_at = 0.0
        self._pending = bytearray()
        self._start = 0.0  # arrival timeline of _pending[0] - one byte time

    def feed(self, data: bytes, now: float) -> None:
        if not self._pending:
            self._start = max(self._free_at, now)
        self._pending += data
        self._free_at = self._start + len(self._pending) * self.byte_time

    def due(self, now: float) -> bytes:
        ready = min(len(self._pending), int((now - self._start) / self.byte_time + 1e-9))
        if ready <= 0:
            return b""
        out = bytes(self._pending[:ready])
        del self._pending[:ready]
        self._start += ready * self.byte_time
        return out

    @property
    def backlog(self) -> int:
        return len(self._pending)

    def next_due(self) -> float | None:
        """When the next pending byte arrives, or None when the wire is idle."""
        return self._start + self.byte_time if self._pending else None

    def clear(self) -> None:
        self._pending.clear()


class PtySim:
    """A running simulated arm behind a pty. Use ``start_pty_sim``; ``stop()`` when done."""

    def __init__(
        self,
        baud: int = 115200,
        *,
        faults: Faults | None = None,
        robot_file: str | os.PathLike[str] | None = None,
        line_time_s: float = 0.0004,
        mounting_error_deg: tuple[float, ...] | list[float] | None = None,
    ) -> None:
        self.baud = baud
        self.arm = SimArm(
            robot_file,
            faults=faults,
            line_time_s=line_time_s,
            mounting_error_deg=mounting_error_deg,
        )
        self.faults = self.arm.faults
        self._dir = Path(tempfile.mkdtemp(prefix="armsim-"))
        self.link_path = str(self._dir / "tty")
        self._lock = threading.Condition()
        self._master: int | None = None
        self._slave: int | None = None
        self.path = ""
        self._running = True
        self._rx_pacer, self._tx_pacer = _Pacer(baud), _Pacer(baud)
        self._open()
        self.arm.attach(self._queue_tx)
        self._close_request: threading.Event | None = None
        self._thread = threading.Thread(target=self._run, name="sim-wire", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ pty lifecycle

    def _open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo or newline mangling before a host sets its own mode
        os.set_blocking(master, False)
        path = os.ttyname(slave)
        tmp = self._dir / "tty.new"
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        os.symlink(path, tmp)
        os.replace(tmp, self.link_path)
        with self._lock:
            self._master, self._slave, self.path = master, slave, path
            self._lock.notify_all()

    def _close_fds(self) -> None:
        """Close the pty. From another thread this is handed to the wire thread, so it never
        selects on an fd number that was closed and handed out again."""
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            done = threading.Event()
            self._close_request = done
            done.wait(1.0)
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.link_path)  # a host must not open a reused /dev/pts/N
        with self._lock:
            fds = (self._master, self._slave)
            self._master = self._slave = None
            self._tx_pacer.clear()
        for fd in fds:
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)

    def disconnect(self, down_for: float | None = 0.5) -> None:
        """Unplug: close the pty (the host's reads fail); a new pty comes up after ``down_for``
        seconds (``None``: only on ``reconnect()``). The arm keeps its state, like a dropped
        Bluetooth link."""
        self._close_fds()
        if down_for is not None:
            timer = threading.Timer(down_for, self.reconnect)
            timer.daemon = True
            timer.start()

    def reconnect(self) -> None:
        if self._running and self._master is None:
            self._open()

    @property
    def connected(self) -> bool:
        return self._master is not None

    def stop(self) -> None:
        self._running = False
        with self._lock:
            self._lock.notify_all()
        self._thread.join(timeout=2)
        self._close_fds()
        with contextlib.suppress(OSError):
            os.rmdir(self._dir)

    def __enter__(self) -> PtySim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ wire threads

    def _run(self) -> None:
        """The one wire thread: deliver due bytes to the arm, run its main loop, send its due
        output, then sleep in ``select`` until the next of those is due or the host writes."""
        rx, tx = self._rx_pacer, self._tx_pacer
        while self._running:
            request, self._close_request = self._close_request, None
            if request is not None:
                self._close_fds()
                request.set()
            fd = self._master
            if fd is None:
                rx.clear()
                with self._lock:
                    self._lock.wait(0.02)
                self.arm.poll()
                continue
            now = time.monotonic()
            data = rx.due(now)
            if data:
                self.arm.receive(data)
            next_main = self.arm.poll(now)
            with self._lock:  # the arm may also send from a test thread (reboot)
                out = tx.due(time.monotonic())
                tx_next = tx.next_due()
            if out:
                self._write(out)
            wake = min(t for t in (rx.next_due(), tx_next, next_main) if t is not None)
            wait = min(max(wake - time.monotonic(), _MIN_SLEEP), 0.02)
            try:
                # read only while the wire backlog is short: the rest waits in the pty
                readable = [fd] if rx.backlog < 64 else []
                ready, _, _ = select.select(readable, [], [], wait)
                if ready:
                    rx.feed(os.read(fd, 64), time.monotonic())
            except (OSError, ValueError):
                continue

    def _queue_tx(self, data: bytes) -> None:
        with self._lock:
            if self._master is not None:
                self._tx_pacer.feed(data, time.monotonic())

    def _write(self, data: bytes) -> None:
        fd = self._master
        if fd is None:
            return
        # host not reading (BlockingIOError) or gone: the bytes fall off the wire
        with contextlib.suppress(OSError):
            os.write(fd, data)


def start_pty_sim(baud: int = 115200, faults: Faults | None = None, **kwargs: object) -> PtySim:
    """Start the simulated arm on a new pty; returns the running ``PtySim``."""
    return PtySim(baud, faults=faults, **kwargs)  # type: ignore[arg-type]
