"""The driver's port I/O on a real pty: writes stay in order when the kernel buffer fills
(direct non-blocking write, then the writer thread), and reads are split into lines."""

from __future__ import annotations

import os
import threading
import tty

import serial

from app.link.driver import _Connection
from tests.link.conftest import wait_for


def test_writes_keep_order_through_a_full_buffer_and_lines_are_split() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    port = serial.Serial(os.ttyname(slave), 115200, timeout=0.05, write_timeout=5)
    got: list = []
    conn = _Connection(port, got.append)
    try:
        chunks = [bytes([65 + i % 26]) * 1000 for i in range(40)]  # 40 kB, far over the buffer
        for c in chunks:
            conn.write(c)  # never blocks the caller
        assert conn._backlog > 0  # the buffer filled: the rest went to the writer thread
        received = bytearray()

        def drain() -> None:
            while len(received) < 40000:
                received.extend(os.read(master, 4096))

        t = threading.Thread(target=drain)
        t.start()
        t.join(10)
        assert bytes(received) == b"".join(chunks)
        os.write(master, b"ok\r\n<Idle|A:0|T:0|N:1>*00\npart")
        wait_for(lambda: got, what="lines")
        assert got[0] == [b"ok", b"<Idle|A:0|T:0|N:1>*00"]
    finally:
        conn.close()
        os.close(master)
        os.close(slave)
