"""An E-stop button in its own process: ``python tests/support/estop_button.py HOST PORT``.

The pendant that presses E-stop is another device than the one loading the server. Timing it
from a test process whose threads post imports and IK would time those threads' hold on the
GIL, not the server's answer. This process has one thread and one connection, opened before
the first press. Each ``go`` line on stdin posts ``/api/v1/estop``; it answers
``<wall time sent> <round trip s> <status>``. Run by path: nothing from ``tests`` is imported.
"""

from __future__ import annotations

import http.client
import subprocess
import sys
import time
from pathlib import Path


def main(host: str, port: int) -> None:
    conn = http.client.HTTPConnection(host, port, timeout=30)
    conn.connect()
    print("ready", flush=True)
    for line in sys.stdin:
        if line.strip() != "go":
            break
        sent = time.time()
        t0 = time.monotonic()
        conn.request("POST", "/api/v1/estop", body=b"{}", headers={"X-Client-Id": "button"})
        resp = conn.getresponse()
        resp.read()
        print(f"{sent:.6f} {time.monotonic() - t0:.6f} {resp.status}", flush=True)
    conn.close()


class EstopButton:
    """The test's side: start the button's process, press it, read what it timed."""

    def __init__(self, host: str, port: int) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__)), host, str(port)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        ready = self.proc.stdout.readline().strip()
        assert ready == "ready", f"the E-stop button did not connect: {ready!r}"

    def press(self) -> tuple[float, float, int]:
        """``(wall time sent, round trip s, HTTP status)``."""
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "the E-stop button's process ended"
        sent, rtt, status = line.split()
        return float(sent), float(rtt), int(status)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            self.proc.wait(10)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
