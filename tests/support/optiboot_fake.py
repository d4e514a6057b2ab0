"""An UNO as avrdude meets it, on a real pty: Optiboot's STK500v1 subset writing a 32 KB flash
image, then, once avrdude leaves programming mode, the simulated arm as the "sketch" that starts
(only if the image written is the one expected, so a broken upload stays silent).

Written from the STK500 v1 command table (AVR061), not from Optiboot's source.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import tty
from pathlib import Path

from app.link.sim import SimArm

INSYNC, OK, EOP = 0x14, 0x10, 0x20
SIGNATURE = bytes([0x1E, 0x95, 0x0F])  # ATmega328P
FLASH_BYTES = 32 * 1024

# command -> number of argument bytes before CRC_EOP (variable-length ones handled below)
FIXED_ARGS = {
    0x30: 0,  # get sync
    0x41: 1,  # get parameter
    0x40: 2,  # set parameter
    0x42: 20,  # set device
    0x50: 0,  # enter progmode
    0x51: 0,  # leave progmode
    0x55: 2,  # load address (word address, little endian)
    0x56: 4,  # universal (SPI passthrough): answered 0
    0x75: 0,  # read signature
}


def read_hex(path: Path) -> dict[int, int]:
    """Intel HEX -> {byte address: value}."""
    out: dict[int, int] = {}
    base = 0
    for line in path.read_text().split():
        raw = bytes.fromhex(line[1:])
        n, addr, kind, data = raw[0], int.from_bytes(raw[1:3], "big"), raw[3], raw[4 : 4 + raw[0]]
        if kind == 0:
            for i in range(n):
                out[base + addr + i] = data[i]
        elif kind == 2:
            base = int.from_bytes(data, "big") * 16
        elif kind == 4:
            base = int.from_bytes(data, "big") << 16
    return out


class FakeUno:
    def __init__(self, expected: dict[int, int]) -> None:
        self.expected = expected
        self.flash = bytearray(b"\xff" * FLASH_BYTES)
        self.pages_written = 0
        self.booted = threading.Event()  # the sketch started (the image matched)
        self.left_progmode = threading.Event()
        self._master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)
        self._buf = bytearray()
        self._addr = 0
        self._arm: SimArm | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def image_matches(self) -> bool:
        return all(self.flash[a] == v for a, v in self.expected.items())

    # -- the wire

    def _write(self, data: bytes) -> None:
        with contextlib.suppress(OSError):
            os.write(self._master, data)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = os.read(self._master, 4096)
            except OSError:  # nobody has the port open
                if self._stop.wait(0.005):
                    return
                continue
            if self._arm is not None:
                self._arm.receive(data)
                self._arm.poll(time.monotonic())
            else:
                self._buf += data
                while self._bootloader_step():
                    pass
            if self._arm is not None:
                self._arm.poll(time.monotonic())

    def _bootloader_step(self) -> bool:
        """Handle one complete command from the buffer; False when more bytes are needed."""
        buf = self._buf
        if not buf:
            return False
        cmd = buf[0]
        if cmd in FIXED_ARGS:
            need = 1 + FIXED_ARGS[cmd] + 1
        elif cmd == 0x45:  # set device ext: a count byte, count-1 parameters
            if len(buf) < 2:
                return False
            need = 1 + buf[1] + 1
        elif cmd in (0x64, 0x74):  # program / read page: size hi, lo, memtype (+ data)
            if len(buf) < 4:
                return False
            size = buf[1] << 8 | buf[2]
            need = 4 + (size if cmd == 0x64 else 0) + 1
        else:  # not a command: Optiboot ignores bytes until it is in sync again
            del buf[0]
            return True
        if len(buf) < need:
            return False
        frame, self._buf = bytes(buf[:need]), buf[need:]
        if frame[-1] != EOP:
            return True  # out of sync: no reply, avrdude retries get-sync
        self._reply(cmd, frame[1:-1])
        return True

    def _reply(self, cmd: int, args: bytes) -> None:
        body = b""
        if cmd == 0x41:
            body = bytes([{0x81: 8, 0x82: 3}.get(args[0], 3)])  # software major / minor
        elif cmd == 0x56:
            body = b"\x00"
        elif cmd == 0x75:
            body = SIGNATURE
        elif cmd == 0x55:
            self._addr = (args[0] | args[1] << 8) * 2
        elif cmd == 0x64:
            data = args[3:]
            if args[2] == ord("F"):
                self.flash[self._addr : self._addr + len(data)] = data
                self.pages_written += 1
        elif cmd == 0x74:
            size = args[0] << 8 | args[1]
            body = bytes(self.flash[self._addr : self._addr + size])
        self._write(bytes([INSYNC]) + body + bytes([OK]))
        if cmd == 0x51:
            self.left_progmode.set()
            if self.image_matches():
                self._boot()

    def _boot(self) -> None:
        arm = SimArm()
        arm.reset_cause = "reset-pin"
        arm.attach(self._write)
        self._arm = arm
        self.booted.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        os.close(self._master)
