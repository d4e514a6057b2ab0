"""Fixtures for the link tests: a simulated arm on a real pty, and an ``ArmLink`` on it."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from app.link.pty_sim import PtySim, start_pty_sim
from tests.support.aio import async_wait_for  # noqa: F401 - this area's tests import it here


@pytest.fixture
def pty_sim() -> Iterator[PtySim]:
    sim = start_pty_sim(115200)
    try:
        yield sim
    finally:
        sim.stop()


def wait_for(cond: Callable[[], object], timeout: float = 3.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


class Wire:
    """A raw pyserial client on the sim's pty: bytes in, lines out (no driver involved)."""

    def __init__(self, path: str, baud: int = 115200) -> None:
        import serial

        self.port = serial.Serial(path, baud, timeout=0.05)
        self._buf = b""

    def send(self, data: bytes) -> None:
        self.port.write(data)

    def readline(self, timeout: float = 2.0) -> str:
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buf:
            if time.monotonic() > deadline:
                raise AssertionError(f"no line within {timeout} s (have {self._buf!r})")
            self._buf += self.port.read(self.port.in_waiting or 1)
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode("ascii", "replace")

    def reply(self, timeout: float = 2.0) -> tuple[list[str], str]:
        """Lines up to the next ok/error (status reports skipped): (bracket lines, reply)."""
        lines: list[str] = []
        while True:
            line = self.readline(timeout)
            if line == "ok" or line.startswith("error:"):
                return lines, line
            if not line.startswith("<"):
                lines.append(line)

    def request(self, body: str, crc: bool = True) -> str:
        from app.link.crc import with_crc

        self.send(((with_crc(body) if crc else body) + "\n").encode())
        return self.reply()[1]

    def reset(self) -> str:
        """Ctrl-X and the banner that answers it; then an empty line's ``ok`` proves that
        nothing older (the boot banner) is still on its way."""
        self.send(b"\x18")
        banner = ""
        while not banner.startswith("[ARMPENDANT"):
            banner = self.readline()
        self.send(b"\n")
        while self.readline() != "ok":
            pass
        return banner

    def close(self) -> None:
        self.port.close()


@pytest.fixture
def wire(pty_sim: PtySim) -> Iterator[Wire]:
    w = Wire(pty_sim.path)
    w.reset()
    try:
        yield w
    finally:
        w.close()
