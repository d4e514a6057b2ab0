"""The simulated arm on a real pty in a process of its own, read from the test like the
in-process ``start_pty_sim`` (``sim.arm.trims``, ``sim.arm.real_angles()``, ``sim.link_path``).

A real arm is its own device: nothing the host does starves its status reports. A pty sim
in the test process shares the GIL with the test's own threads (a browser test's Playwright
client among them); under two CPU burners its reports once stopped for 0.63 s and the
server dropped the link (its watchdog's limit for a real port is 0.6 s at 115200 baud), so
the test saw a link loss the user would never see. Here the sim's thread has its process to
itself. Each read is one request on a pipe: ``{"get": name}`` or ``{"call": name}``, one JSON
reply per line.

Child: ``python -m tests.support.sim_process BAUD MOUNTING_JSON``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
_CALLS = {"real_angles"}


def _plain(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if hasattr(value, "item"):  # a NumPy scalar
        return value.item()
    return value


def _child(baud: int, mounting: list[float] | None) -> None:
    from app.link.pty_sim import start_pty_sim

    sim = start_pty_sim(baud, mounting_error_deg=mounting)
    print(json.dumps({"link_path": sim.link_path}), flush=True)
    try:
        for line in sys.stdin:
            req = json.loads(line)
            name = req.get("get") or req.get("call")
            if name is None:
                break
            value = getattr(sim.arm, name)
            if "call" in req:
                assert name in _CALLS, name
                value = value()
            print(json.dumps({"value": _plain(value)}), flush=True)
    finally:
        sim.stop()


class _ArmReader:
    """``sim.arm``'s attributes, read from the child on each access."""

    def __init__(self, owner: SimProcess) -> None:
        self._owner = owner

    def __getattr__(self, name: str) -> Any:
        if name in _CALLS:
            return lambda: self._owner.ask({"call": name})
        value = self._owner.ask({"get": name})
        if name == "limits":  # (lo, hi) per joint, as the in-process sim has them
            return [tuple(v) for v in value]
        return value


class SimProcess:
    """``start_pty_sim(baud, mounting_error_deg=...)`` in a child process."""

    def __init__(self, baud: int = 115200, mounting_error_deg: list[float] | None = None):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.support.sim_process", str(baud),
             json.dumps(mounting_error_deg)],
            cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        first = self.proc.stdout.readline()
        assert first, "the simulated arm's process did not start"
        self.link_path = json.loads(first)["link_path"]
        self.arm = _ArmReader(self)
        self._lock = threading.Lock()

    def ask(self, request: dict) -> Any:
        with self._lock:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        assert line, "the simulated arm's process ended"
        return json.loads(line)["value"]

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


if __name__ == "__main__":
    _child(int(sys.argv[1]), json.loads(sys.argv[2]))
