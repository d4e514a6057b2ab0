"""The simulated arm on a real pseudo-terminal, paced at the baud rate like the UNO's UART.

A pty moves bytes instantly, so the two wire threads here pace them: a byte reaches the arm's
receive interrupt 10 bit-times after the previous one (reading from the pty only as fast as the
wire would carry), and the arm's output leaves at the same rate. ``.path`` is the ``/dev/pts/N``
any serial tool can open; ``.link_path`` is a symlink to it that survives ``disconnect()``.
"""

from __future__ import annotations

import contextlib
import os
import select
import tempfile
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path

from app.link.faults import Faults
from app.link.sim import SimArm

_MIN_SLEEP = 0.0002


class _Pacer:
    """Virtual wire timeline: when each byte of a chunk has fully arrived."""

    def __init__(self, baud: int) -> None:
        self.byte_time = 10.0 / baud
        self._free_at = 0.0

    def send(
        self, data: bytes, deliver: Callable[[bytes], None], alive: Callable[[], bool]
    ) -> None:
        start = max(self._free_at, time.monotonic())
        self._free_at = start + len(data) * self.byte_time
        done = 0
        while done < len(data) and alive():
            now = time.monotonic()
            ready = min(len(data), int((now - start) / self.byte_time + 1e-9))
            if ready > done:
                deliver(data[done:ready])
                done = ready
            else:
                time.sleep(max(start + (done + 1) * self.byte_time - now, _MIN_SLEEP))


class PtySim:
    """A running simulated arm behind a pty. Use ``start_pty_sim``; ``stop()`` when done."""

    def __init__(
        self,
        baud: int = 115200,
        *,
        faults: Faults | None = None,
        robot_file: str | os.PathLike[str] | None = None,
        line_time_s: float = 0.0004,
    ) -> None:
        self.baud = baud
        self.arm = SimArm(robot_file, faults=faults, line_time_s=line_time_s)
        self.faults = self.arm.faults
        self.tx_lost = 0
        self._dir = Path(tempfile.mkdtemp(prefix="armsim-"))
        self.link_path = str(self._dir / "tty")
        self._lock = threading.Condition()
        self._master: int | None = None
        self._slave: int | None = None
        self.path = ""
        self._tx_buf = bytearray()
        self._running = True
        self._open()
        self._rx_pacer, self._tx_pacer = _Pacer(baud), _Pacer(baud)
        self._threads = [
            threading.Thread(target=self._rx_loop, name="sim-rx", daemon=True),
            threading.Thread(target=self._tx_loop, name="sim-tx", daemon=True),
        ]
        for t in self._threads:
            t.start()
        self.arm.start(self._queue_tx)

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
        with self._lock:
            fds = (self._master, self._slave)
            self._master = self._slave = None
            self._tx_buf.clear()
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
        self.arm.stop()
        with self._lock:
            self._lock.notify_all()
        self._close_fds()
        for t in self._threads:
            t.join(timeout=2)
        with contextlib.suppress(OSError):
            os.unlink(self.link_path)
            os.rmdir(self._dir)

    def __enter__(self) -> PtySim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ wire threads

    def _alive(self) -> bool:
        return self._running and self._master is not None

    def _rx_loop(self) -> None:
        while self._running:
            fd = self._master
            if fd is None:
                with self._lock:
                    self._lock.wait(0.05)
                continue
            try:
                ready, _, _ = select.select([fd], [], [], 0.05)
                data = os.read(fd, 64) if ready else b""
            except (OSError, ValueError):
                continue
            if data:
                self._rx_pacer.send(data, self.arm.receive, self._alive)

    def _queue_tx(self, data: bytes) -> None:
        with self._lock:
            if self._master is not None:
                self._tx_buf += data
                self._lock.notify_all()

    def _tx_loop(self) -> None:
        while self._running:
            with self._lock:
                while self._running and not self._tx_buf:
                    self._lock.wait(0.1)
                data = bytes(self._tx_buf)
                self._tx_buf.clear()
            if data:
                self._tx_pacer.send(data, self._write, self._alive)

    def _write(self, data: bytes) -> None:
        fd = self._master
        if fd is None:
            return
        try:
            written = os.write(fd, data)
        except BlockingIOError:
            written = 0
        except OSError:
            return
        self.tx_lost += len(data) - written  # host not reading: bytes fall off the wire


def start_pty_sim(baud: int = 115200, faults: Faults | None = None, **kwargs: object) -> PtySim:
    """Start the simulated arm on a new pty; returns the running ``PtySim``."""
    return PtySim(baud, faults=faults, **kwargs)  # type: ignore[arg-type]
