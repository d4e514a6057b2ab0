"""The stop wins (issue 22): a move that arrives while a stop's ``H`` is unacknowledged is
never started before the ack; it waits behind it (or is refused). Through the real server and
the simulated arm behind a real pty: the arm is stalled (it takes no line for a second, as a
busy UNO would), a stop is sent, and a move is asked for while the stop's ``H`` waits in the
arm. On the wire, after the ``H`` the server asks for the arm's status (``?``) only once the
``H`` is acknowledged, and no setpoint of the new move comes before that ``?``."""

from __future__ import annotations

import threading

from app.link.pty_sim import start_pty_sim
from tests.support.server import confirmed_client, wait_for
from tests.support.wire_tap import LineTap


def test_a_move_asked_while_the_stops_halt_is_unacknowledged_waits_behind_it(server_factory):
    sim = start_pty_sim(115200)
    tap = LineTap(sim.arm)
    try:
        srv = server_factory(serial=sim.link_path)
        c = confirmed_client(srv)
        c.put("/speed", json={"percent": 10}).raise_for_status()
        c.post("/move", json={"joints": [60, 0, 0, 0, 0]}).raise_for_status()
        wait_for(lambda: srv.state()["mode"] == "moving", 10, what="the first move")
        start = len(tap.arrived())
        sim.arm.stall(0.35)  # the H below waits in the arm (the link drops after 0.6 s silent)
        answers: dict[str, int] = {}
        stopper = threading.Thread(
            target=lambda: answers.__setitem__("stop", c.post("/stop", json={}).status_code)
        )
        stopper.start()
        wait_for(lambda: "H" in tap.arrived()[start:], 5, what="the stop's H on the wire")
        r = srv.client("test").post("/move", json={"joints": [-30, 0, 0, 0, 0]}, timeout=30)
        stopper.join(30)
        assert answers == {"stop": 200}
        wire = tap.arrived()[start:]
        h = wire.index("H")
        # the stop's status query: sent once the H was acknowledged
        assert "?" in wire[h:], (wire, sim.arm.stats, srv.output()[-3000:])
        ask = h + wire[h:].index("?")
        assert not [t for t in wire[h:ask] if t.startswith("J")], wire[h : ask + 1]
        if r.status_code == 200:  # queued behind the ack, then run: its setpoints come after
            wait_for(lambda: [t for t in tap.arrived()[start + ask :] if t.startswith("J")], 10)
        else:  # or refused, saying a stop is under way
            assert r.status_code == 409 and r.json()["error"]["code"] == "busy", r.text
    finally:
        sim.stop()
