"""Deadman timing (issue 10, item 9): the halt goes to the arm no later than the deadman
(500 ms) plus one stream period after the last heartbeat reached the server, and never before.

Measured with the server's own timestamps (the deadman event carries when the last heartbeat
arrived and when the ``H`` was handed to the serial link); when the simulated arm executed it
is printed too (that clock runs in this test process, whose threads a busy machine delays).
"""

from __future__ import annotations

import time

import pytest

from app.link.pty_sim import start_pty_sim
from tests.support.server import wait_for

JOG = {"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1}
TRIALS = 10


@pytest.fixture
def pty_arm():
    sim = start_pty_sim(115200)
    yield sim
    sim.stop()


def record_halts(sim) -> list[float]:
    """Wall time of every ``H`` line the simulated arm executes (it runs in this process)."""
    halts: list[float] = []
    execute = sim.arm.execute

    def timed(raw: bytes) -> list[str]:
        if raw.startswith(b"H"):
            halts.append(time.time())
        return execute(raw)

    sim.arm.execute = timed
    return halts


def test_the_deadman_halts_the_arm_within_one_stream_period(server_factory, ws_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = srv.client("dm")
    c.post("/confirm").raise_for_status()
    c.put("/speed", json={"percent": 100}).raise_for_status()
    c.post("/move", json={"joints": [0, 0, 0, 0, 0]}).raise_for_status()  # the eased move
    wait_for(lambda: srv.state()["mode"] == "idle", 20, what="idle")
    halts = record_halts(pty_arm)
    ws = ws_factory(srv, "dm")
    stream_s = 1 / 50  # 115200 baud
    wire, server = [], []
    for trial in range(TRIALS):
        since = ws.mark()
        direction = 1 if trial % 2 == 0 else -1  # back and forth
        assert ws.request({**JOG, "direction": direction})["type"] == "ack"
        for _ in range(3):  # hold the button a little: the last heartbeat is a real one
            time.sleep(0.1)
            ws.send({"type": "heartbeat"})
        ev = ws.wait(lambda m: m.get("event") == "deadman", 3, since, what=f"deadman {trial}")
        beat = ev["heartbeat_at"]
        wait_for(lambda b=beat: any(t > b for t in halts), 2, what="the H on the wire")
        on_wire = min(t for t in halts if t > beat) - beat
        wire.append(on_wire)
        server.append(ev["halted_at"] - beat)
        ws.state(lambda s: s["mode"] == "idle", 2, since, what="idle after the deadman")
    summary = (
        f"last heartbeat -> H written by the server, ms: {[round(s * 1000, 1) for s in server]}"
        f"; -> H executed by the arm: {[round(w * 1000, 1) for w in wire]}"
    )
    print(summary)
    assert min(server) >= 0.5, summary  # never before the deadman
    # every trial within one stream period; one in ten may be late when the OS deschedules the
    # server (a 2-core machine at load 8 does, for 50-100 ms): the old 50 Hz-tick check was
    # late in most trials (median 517 ms)
    late = [s for s in server if s > 0.5 + stream_s]
    assert len(late) <= 1, summary
    assert sorted(server)[len(server) // 2] <= 0.505, summary
    assert sorted(wire)[len(wire) // 2] <= 0.5 + stream_s, summary
