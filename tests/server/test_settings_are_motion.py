"""Settings are motion (issue 22): a trim or a limit shifts a servo's pulse, so the safety core
decides it like a move. Through the real server and the simulated arm behind a real pty, a
trim, a limit capture or a limit reset while not in control, unconfirmed, moving, latched or
with the link down is refused in the project's refusal shape, saying which state allows it,
and no settings line reaches the arm (a tap on the arm's interpreter sees every line). The
reconnect that gives a board its saved EEPROM values goes through the core too: a board
that comes up latched gets nothing until it is reset and confirmed."""

from __future__ import annotations

import json

from app.link.pty_sim import start_pty_sim
from tests.support.server import confirmed_client, wait_for
from tests.support.wire_tap import LineTap

CHANGES = [
    ("/bringup/trim", {"channel": 2, "us": 150}),
    ("/bringup/limit", {"joint": 1, "end": "max"}),
    ("/bringup/limit/reset", {"joint": 1}),
]


def _refused_with_nothing_sent(tap: LineTap, client, code: str, status: int = 409) -> None:
    for path, body in CHANGES:
        mark = tap.mark()
        r = client.post(path, json=body)
        assert r.status_code == status, (path, r.text)
        err = r.json()["error"]
        assert err["code"] == code and err["message"], (path, err)
        assert isinstance(err["allowed"], dict) and err["allowed"], (path, err)
        if code == "not_in_control":  # what allows it: taking control
            assert "takeover" in err["allowed"]["actions"], (path, err)
        elif code != "link_down":  # which state allows it (the link's refusal names the link)
            assert err["allowed"].get("state") == "idle", (path, err)
        assert tap.settings_since(mark) == [], (path, tap.since(mark))


def _connect_query_seen(tap: LineTap) -> None:
    """The connect's own ``$S`` (the reconnect's settings check) is on the wire first."""
    wait_for(lambda: any(ln.startswith("$S") for ln in tap.since(0)), 20, what="connect's $S")


def test_settings_are_refused_unless_in_control_confirmed_and_at_rest(server_factory):
    sim = start_pty_sim(115200)
    tap = LineTap(sim.arm)
    try:
        srv = server_factory(serial=sim.link_path)
        _connect_query_seen(tap)
        c = srv.client("owner")
        c.post("/control", json={"action": "takeover"}).raise_for_status()
        wait_for(lambda: srv.state()["link"]["status"] == "connected", 20, what="connected")
        _refused_with_nothing_sent(tap, c, "not_confirmed")  # servos at an unconfirmed pose

        c = confirmed_client(srv, "owner")
        other = srv.client("someone-else")
        _refused_with_nothing_sent(tap, other, "not_in_control")

        c.put("/speed", json={"percent": 5}).raise_for_status()
        c.post("/move", json={"joints": [60, 0, 0, 0, 0]}).raise_for_status()
        wait_for(lambda: srv.state()["mode"] == "moving", 10, what="the arm moving")
        trims_before = list(sim.arm.trims)
        _refused_with_nothing_sent(tap, c, "busy")  # while the base moves: no shoulder trim
        assert sim.arm.trims == trims_before

        assert other.post("/estop", json={}).status_code == 200
        wait_for(lambda: sim.arm.state == "Stop", 5, what="the arm latched")
        _refused_with_nothing_sent(tap, c, "estop_latched")
        assert sim.arm.trims == trims_before and sim.arm.trim_now[1] == trims_before[1]

        c.post("/reset", json={}).raise_for_status()
        c.post("/confirm", json={}).raise_for_status()
        wait_for(lambda: srv.state()["mode"] == "idle", 15, what="idle after the confirm")
        mark = tap.mark()
        r = c.post("/bringup/trim", json={"channel": 2, "us": 150})  # now it is allowed
        assert r.status_code == 200, r.text
        assert tap.settings_since(mark) == ["$T 2 150"] and sim.arm.trims[1] == 150

        sim.disconnect(down_for=None)
        wait_for(lambda: srv.state()["link"]["status"] != "connected", 10, what="link down")
        _refused_with_nothing_sent(tap, c, "link_down", status=503)
    finally:
        sim.stop()


def test_the_reconnect_gives_a_latched_board_its_values_only_after_reset_and_confirm(
    server_factory, tmp_path
):
    data = tmp_path / "data"
    data.mkdir()
    trims = [0, 40, 0, 0, 0, 0]
    overlay = {"version": 1, "trims_us": trims, "limits": [None] * 5, "gripper": {}}
    (data / "robot_overlay.json").write_text(json.dumps(overlay))
    sim = start_pty_sim(115200)
    sim.arm.receive(b"!")  # the board is E-stopped before the pendant connects
    tap = LineTap(sim.arm)
    try:
        srv = server_factory(serial=sim.link_path, data=data)
        wait_for(lambda: srv.state()["estop"], 20, what="the server sees the latch")
        wait_for(lambda: srv.state()["link"]["status"] == "connected", 20, what="connected")
        c = srv.client("owner")
        c.post("/control", json={"action": "takeover"}).raise_for_status()
        assert tap.settings_since(0) == []  # latched: not even the query went out
        assert sim.arm.trims == [0] * 6
        c.post("/reset", json={}).raise_for_status()
        assert tap.settings_since(0) == []  # reset: the saved values wait for the confirm
        c.post("/confirm", json={}).raise_for_status()
        wait_for(lambda: sim.arm.trims == trims, 20, what="the saved trim on the board")
        sent = tap.settings_since(0)
        assert sent[0] == "$S" and "$T 2 40" in sent, sent
    finally:
        sim.stop()
