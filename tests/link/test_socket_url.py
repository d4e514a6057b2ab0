"""The driver over a ``socket://`` URL: a TCP bridge (127.0.0.1) in front of the sim's pty,
like a serial-over-network adapter. Dropping the TCP connection is a lost link."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading

import serial

from app.link import ArmLink
from app.link.pty_sim import start_pty_sim
from tests.link.conftest import async_wait_for


class TcpBridge:
    """Accepts one TCP client at a time and shuttles bytes to and from a serial port."""

    def __init__(self, port_path: str) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.url = f"socket://127.0.0.1:{self.server.getsockname()[1]}"
        self.serial = serial.Serial(port_path, 115200, timeout=0.02)
        self.client: socket.socket | None = None
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._accept, daemon=True),
            threading.Thread(target=self._to_client, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            self.client = conn
            while not self._stop.is_set():
                try:
                    data = conn.recv(256)
                except OSError:
                    break
                if not data:
                    break
                self.serial.write(data)
            self.client = None

    def _to_client(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.serial.read(256)
            except (serial.SerialException, TypeError, OSError):
                return  # closed by close()
            if data and self.client is not None:
                with contextlib.suppress(OSError):
                    self.client.sendall(data)

    def drop_client(self) -> None:
        if self.client is not None:
            self.client.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        self._stop.set()
        self.drop_client()
        self.server.close()
        self._threads[1].join(timeout=1)
        self.serial.close()


def test_socket_url_moves_and_recovers_from_a_dropped_connection() -> None:
    async def main() -> None:
        sim = start_pty_sim(115200)
        bridge = TcpBridge(sim.path)
        link = ArmLink(bridge.url, 115200, backoff=(0.05, 0.3))
        await link.start()
        try:
            await link.wait_connected()
            await link.power_up([0, 0, 0, 0, 0, 45])
            await link.move([15, 0, 0, 0, 0], speed=90)
            await async_wait_for(lambda: sim.arm.current[0] == 15, what="moved over TCP")
            bridge.drop_client()
            await async_wait_for(lambda: link.stats.connects >= 2, 6, "reconnect over TCP")
            await link.move([0, 0, 0, 0, 0])
            assert sim.arm.targets[0] == 0
        finally:
            await link.close()
            bridge.close()
            sim.stop()

    asyncio.run(asyncio.wait_for(main(), 30))
