"""Switching the arm's port at run time (issue 13 item 1) on a real server: GET /ports lists
what there is, POST /link moves the pendant to another arm (a second simulated arm behind a
real pty) without a restart and remembers it for the next start, a port that is not an arm is
refused with the reason and what to do while the old link stays, and the E-stop latch and the
control rules hold across the switch."""

from __future__ import annotations

import pytest

from app.link.pty_sim import start_pty_sim
from tests.support.server import confirmed_client, start_server, wait_for


@pytest.fixture
def second_arm():
    sim = start_pty_sim(115200)
    yield sim
    sim.stop()


def _link(srv) -> dict:
    return srv.state()["link"]


def test_switch_to_another_arm_and_back_remembered(tmp_path, second_arm):
    data = tmp_path / "data"
    srv = start_server(tmp_path, data=data)
    try:
        arm = confirmed_client(srv, "switcher")
        listed = arm.get("/ports").json()
        assert {"device": "sim", "kind": "sim"}.items() <= listed["ports"][-1].items()
        assert listed["current"] == {"port": "sim", "baud": 115200}
        r = arm.post("/link", json={"port": second_arm.link_path, "baud": 115200})
        assert r.status_code == 200, r.text
        wait_for(lambda: _link(srv)["status"] == "connected", 30, what="the second arm")
        assert _link(srv)["port"] == second_arm.link_path
        # the pendant drives the second arm now: its pulses move
        arm.post("/control", json={"action": "takeover"})
        if not srv.state()["confirmed"]:
            assert arm.post("/confirm", json={}).status_code == 200
        wait_for(lambda: srv.state()["mode"] == "idle", 30, what="idle on the second arm")
        assert arm.post("/move", json={"joints": [20, 0, 0, 0, 0]}).status_code == 200
        wait_for(lambda: abs(second_arm.arm.current[0] - 20) < 0.5, 30, what="the second arm at 20")
        assert second_arm.arm.powered and second_arm.arm.pulses_us()[0] > 0
    finally:
        srv.stop()
    srv.assert_no_tracebacks()
    # remembered: the next start without --serial comes back to this arm
    again = start_server(tmp_path, data=data, serial=None)
    try:
        assert _link(again)["port"] == second_arm.link_path
        assert f"arm on {second_arm.link_path}" in again.output()
    finally:
        again.stop()
    again.assert_no_tracebacks()


def test_a_port_that_is_no_arm_is_refused_and_the_old_link_stays(server_factory):
    srv = server_factory()
    arm = confirmed_client(srv, "switcher")
    r = arm.post("/link", json={"port": "/dev/ttyARMPENDANT-NONE", "baud": 115200})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "not_found" and "plug the arm in" in err["message"], err
    assert _link(srv)["status"] == "connected" and _link(srv)["port"] == "sim"
    bad = arm.post("/link", json={"port": "sim", "baud": 1234})
    assert bad.status_code == 422 and "115200" in bad.text
    for not_a_port in ("/etc/passwd", "/dev/sda", "../../dev/null", "http://example.com"):
        r = arm.post("/link", json={"port": not_a_port, "baud": 115200})
        assert r.status_code == 422 and "is not a serial port" in r.text, (not_a_port, r.text)
    assert _link(srv)["status"] == "connected" and _link(srv)["port"] == "sim"


def test_only_the_client_in_control_switches_and_the_estop_stays_latched(server_factory):
    srv = server_factory()
    arm = confirmed_client(srv, "owner")
    other = srv.client("other")
    r = other.post("/link", json={"port": "sim", "baud": 115200})
    assert r.status_code in (403, 409) and r.json()["error"]["code"] != "validation", r.text
    assert arm.post("/estop", json={}).status_code == 200
    r = arm.post("/link", json={"port": "sim", "baud": 115200})  # reconnect the same port
    assert r.status_code == 200, r.text
    wait_for(lambda: _link(srv)["status"] == "connected", 30, what="reconnected")
    assert srv.state()["estop"]  # only /reset clears the latch
    # let go of the port (to flash the board), then connect again
    r = arm.post("/link/disconnect", json={})
    assert r.status_code == 200 and r.json()["state"]["link"]["status"] == "closed", r.text
    assert arm.post("/move", json={"joints": [0, 0, 0, 0, 0]}).status_code >= 400
    assert arm.post("/link", json={"port": "sim", "baud": 115200}).status_code == 200
    wait_for(lambda: _link(srv)["status"] == "connected", 30, what="connected again")
    assert srv.state()["estop"]
