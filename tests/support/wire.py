"""Raw protocol transactions over a real serial port (pyserial), for the conformance suite.

Deliberately independent of app.link: its own CRC and line handling, so the suite checks the
wire format itself rather than one implementation against its own helpers.
"""

from __future__ import annotations

import re
import time

import serial

# RST: why the board started (the simulated arm: power-on; the emulated UNO after the port
# opened: reset-pin, as DTR resets a UNO)
BANNER = re.compile(
    r"\[ARMPENDANT 1 firmware [0-9.]+\|RST:(power-on|reset-pin|watchdog|brown-out|unknown)\]"
)
STATUS = re.compile(r"<([A-Za-z]+)\|A:([^|]*)\|T:([^|]*)\|N:([0-9]+)>")


def crc8(data: bytes) -> int:
    c = 0
    for b in data:
        c ^= b
        for _ in range(8):
            c = ((c << 1) ^ 0x07) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c


def framed(body: str) -> bytes:
    """``BODY*HH\\n``."""
    return f"{body}*{crc8(body.encode()):02X}\n".encode()


def check_report(line: str) -> str:
    """The body of an arm report line after checking its ``*HH``; fails the test if wrong."""
    body, star, hh = line.rpartition("*")
    assert star, f"report without checksum: {line!r}"
    assert hh == f"{crc8(body.encode()):02X}", f"bad report checksum: {line!r}"
    return body


class Status:
    def __init__(self, body: str) -> None:
        m = STATUS.fullmatch(body)
        assert m, f"not a status report: {body!r}"
        self.state = m.group(1)
        self.angles = [float(v) for v in m.group(2).split(",")]
        self.targets = [float(v) for v in m.group(3).split(",")]
        self.seq = int(m.group(4))

    def __repr__(self) -> str:
        return f"<{self.state} A={self.angles} T={self.targets} N={self.seq}>"


class ArmPort:
    """One open port to an arm. Lines are read with deadlines, never with fixed sleeps."""

    def __init__(self, path: str, baud: int = 115200) -> None:
        self.ser = serial.Serial(path, baud, timeout=0.05)
        self.statuses: list[Status] = []  # status reports seen while waiting for replies
        self._buf = b""

    def close(self) -> None:
        self.ser.close()

    def readline(self, timeout: float = 3.0) -> str:
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no line within {timeout} s (partial {self._buf!r})")
            self._buf += self.ser.read(max(1, self.ser.in_waiting))
        line, _, self._buf = self._buf.partition(b"\n")
        return line.decode("ascii")

    def sync(self, timeout: float = 5.0) -> str:
        """Session start: Ctrl-X, wait for the banner, then one ``H`` round trip so any second
        banner (the UNO's reset on open plus the Ctrl-X one) is out of the way."""
        self.ser.write(b"\x18")
        deadline = time.monotonic() + timeout
        banner = ""
        while not banner:
            line = self.readline(max(0.1, deadline - time.monotonic()))
            if line.startswith("[ARMPENDANT"):
                banner = check_report(line)
        assert self.send("H", crc=False) == ["ok"]
        return banner

    def send(self, body: str, *, crc: bool = True, timeout: float = 3.0) -> list[str]:
        """One command line; returns its reply lines, the last being ``ok`` or ``error:N``."""
        self.ser.write(framed(body) if crc else (body + "\n").encode())
        return self.replies(timeout)

    def write(self, raw: bytes) -> None:
        self.ser.write(raw)

    def replies(self, timeout: float = 3.0) -> list[str]:
        """Lines up to the next ok/error; status reports and banners are set aside."""
        out: list[str] = []
        while True:
            line = self.readline(timeout)
            if line.startswith("<"):
                self.statuses.append(Status(check_report(line)))
            elif line.startswith("[ARMPENDANT"):
                continue
            else:
                out.append(line)
                if line == "ok" or line.startswith("error:"):
                    return out

    def reply(self, body: str, *, crc: bool = True) -> str:
        lines = self.send(body, crc=crc)
        return lines[-1]

    def status(self, timeout: float = 3.0) -> Status:
        """A fresh status report (realtime ``?``)."""
        self.ser.write(b"?")
        while True:
            line = self.readline(timeout)
            if line.startswith("<"):
                return Status(check_report(line))

    def wait_status(self, pred, timeout: float = 5.0, what: str = "") -> Status:
        """Poll ``?`` until ``pred(status)``; fails with the last status after ``timeout``."""
        deadline = time.monotonic() + timeout
        st = self.status()
        while not pred(st):
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what or 'status'}: last {st}")
            st = self.status()
        return st
