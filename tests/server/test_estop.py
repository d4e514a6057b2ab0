"""E-stop against a real server: it latches whatever the request looks like, and the latch is
the server's: no reconnect, power cycle of the arm or restart of the link clears it, only
``/reset`` does (issue 10, items 5 and 6)."""

from __future__ import annotations

import signal

import httpx
import pytest

from app.link.faults import Faults
from app.link.pty_sim import start_pty_sim
from app.server.pose_memory import ESTOP_KEY
from app.server.store import Store
from tests.support.server import wait_for

# (what, extra headers, body): every one must latch and answer 200 with the state
REST_VARIANTS = [
    ("no body", {}, None),
    ("text/plain body", {"Content-Type": "text/plain"}, b"STOP!"),
    ("invalid JSON", {"Content-Type": "application/json"}, b"{not json"),
    ("unknown field", {"Content-Type": "application/json"}, b'{"x": 1}'),
    ("a JSON list", {"Content-Type": "application/json"}, b"[1, 2]"),
    ("binary", {"Content-Type": "application/octet-stream"}, bytes(range(256))),
    ("form", {"Content-Type": "application/x-www-form-urlencoded"}, b"a=1&b=2"),
    ("client id with a tab", {"X-Client-Id": "bad\tid"}, None),
    ("65-character client id", {"X-Client-Id": "c" * 65}, None),
    ("empty client id", {"X-Client-Id": ""}, None),
    ("long client name", {"X-Client-Id": "ok", "X-Client-Name": "n" * 500}, None),
    ("foreign origin", {"Origin": "http://evil.example"}, b"{}"),
    ("wrong token", {"Authorization": "Bearer nope"}, None),
    ("bad authorization", {"Authorization": "garbage"}, None),
]


@pytest.fixture
def pty_arm():
    sim = start_pty_sim(115200, faults=Faults())
    yield sim
    sim.stop()


def owner(srv):
    return srv.client("owner", token="tok")


def test_rest_estop_latches_whatever_the_request_looks_like(server_factory):
    srv = server_factory("--token", "tok")
    c = owner(srv)
    failed = []
    for what, headers, body in REST_VARIANTS:
        assert not srv.state()["estop"], what
        r = httpx.post(srv.url + "/api/v1/estop", headers=headers, content=body, timeout=5)
        state = srv.state()
        if r.status_code != 200 or not state["estop"] or state["mode"] != "stopped":
            failed.append((what, r.status_code, state["estop"]))
        else:
            assert r.json()["state"]["estop"] is True, what
        c.post("/reset").raise_for_status()
    assert not failed, f"{len(failed)} of {len(REST_VARIANTS)} did not latch: {failed}"


def test_ws_estop_latches_before_hello_and_with_a_bad_id(server_factory, ws_factory):
    srv = server_factory("--token", "tok")
    c = owner(srv)
    cases = [
        {"type": "estop", "id": {"nested": 1}},
        {"type": "estop", "id": [1, 2]},
        {"type": "estop", "id": True, "junk": "x" * 100},
        '{"type": "estop", "id": 1,}',  # not valid JSON, but plainly an E-stop
        '{"type": "estop", "pad": "' + "p" * 20000 + '"}',  # longer than a message may be
    ]
    for msg in cases:
        ws = ws_factory(srv, "anon", hello=False)
        ws.send(msg)
        wait_for(lambda: srv.state()["estop"], 3, what=f"latched by {str(msg)[:50]}")
        assert srv.state()["mode"] == "stopped"
        reply = ws.wait(lambda m: m.get("type") in ("ack", "error"), 3, what="a reply")
        assert reply["type"] == "ack" and reply["for"] == "estop", reply
        ws.close()
        c.post("/reset").raise_for_status()


def confirm(srv, client_id="t"):
    c = srv.client(client_id)
    c.post("/reset")
    c.post("/confirm").raise_for_status()
    wait_for(lambda: srv.state()["mode"] == "idle", 10, what="idle")
    return c


def reconnected(srv):
    return wait_for(
        lambda: (s := srv.state())["link"]["status"] == "connected" and s, 10, what="reconnected"
    )


def assert_latched_and_refusing(srv, pty_arm, c):
    s = srv.state()
    assert s["estop"] is True and s["mode"] == "stopped", (s["mode"], s["message"])
    # the server made sure the arm is latched too (the '!' went out once the link was back)
    wait_for(lambda: pty_arm.arm.state == "Stop", 3, what="the arm latched (Stop)")
    for path, body in (("/confirm", {}), ("/move", {"joints": [20, 0, 0, 0, 0]})):
        r = c.post(path, json=body)
        assert r.status_code == 409 and r.json()["error"]["code"] == "estop_latched", r.text


def test_estop_while_the_link_is_down_survives_the_reconnect(server_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = confirm(srv)
    pty_arm.disconnect(down_for=None)
    wait_for(lambda: srv.state()["link"]["status"] != "connected", 5, what="link down")
    r = httpx.post(srv.url + "/api/v1/estop", timeout=5)
    assert r.status_code == 200 and r.json()["state"]["estop"] is True
    assert pty_arm.arm.state != "Stop"  # the arm could not hear it
    pty_arm.reconnect()
    reconnected(srv)
    assert_latched_and_refusing(srv, pty_arm, c)
    held = list(pty_arm.arm.current)
    # only /reset clears it; then the pose must be confirmed again before anything moves
    c.post("/reset").raise_for_status()
    s = srv.state()
    assert not s["estop"] and s["mode"] == "unconfirmed"
    wait_for(lambda: pty_arm.arm.state != "Stop", 3, what="the arm cleared")
    c.post("/confirm").raise_for_status()
    assert pty_arm.arm.current == pytest.approx(held, abs=0.01)


def test_a_power_cycled_arm_or_a_restarted_link_does_not_clear_the_latch(
    server_factory, pty_arm, ws_factory
):
    srv = server_factory(serial=pty_arm.link_path)
    c = confirm(srv)
    ws = ws_factory(srv, "watcher")
    c.post("/estop").raise_for_status()
    wait_for(lambda: pty_arm.arm.state == "Stop", 3, what="the arm latched")
    # power cycle: the arm boots Limp and unlatched, says its banner; the link restarts
    since = ws.mark()
    pty_arm.arm.reboot()
    ws.wait(lambda m: m.get("event") == "connected", 10, since, what="reconnected after reboot")
    assert_latched_and_refusing(srv, pty_arm, c)
    # the link dropped and came back: still latched
    since = ws.mark()
    pty_arm.disconnect(down_for=0.3)
    ws.wait(lambda m: m.get("event") == "connected", 10, since, what="reconnected after unplug")
    assert_latched_and_refusing(srv, pty_arm, c)
    c.post("/reset").raise_for_status()
    assert not srv.state()["estop"]


def test_a_lost_estop_byte_is_sent_again_while_the_server_is_latched(server_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = confirm(srv)
    pty_arm.faults.drop_next(1)  # the '!' never reaches the arm
    c.post("/estop").raise_for_status()
    wait_for(lambda: pty_arm.arm.state == "Stop", 3, what="the arm latched by a repeated '!'")
    assert pty_arm.faults._dirs["rx"].dropped == 1
    c.post("/reset").raise_for_status()
    # the reset is not undone by a repeat of the '!'
    wait_for(lambda: srv.state()["link"]["arm_state"] == "Idle", 3, what="arm idle after reset")
    assert pty_arm.arm.state == "Idle" and not srv.state()["estop"]


def _kept(data) -> bool | None:
    """The E-stop latch as the server keeps it in its real SQLite file (None: nothing kept)."""
    store = Store(data)
    try:
        value = store.get_setting(ESTOP_KEY)
    finally:
        store.close()
    return None if value is None else bool(value["latched"])


def test_the_latch_survives_a_restart_of_the_server_even_a_kill(server_factory, tmp_path):
    """A pendant restarted after an E-stop (a crash, a SIGKILL, a reboot of the PC; the
    simulated arm restarts with it, as a power-cycled board) is still latched: only a reset
    clears it."""
    data = tmp_path / "latch"
    srv = server_factory(data=data)
    c = confirm(srv)
    c.post("/estop").raise_for_status()
    wait_for(lambda: _kept(data), 5, what="the latch in the store")  # the writer's own time
    srv.proc.send_signal(signal.SIGKILL)
    srv.proc.wait(timeout=10)

    srv = server_factory(data=data)
    s = reconnected(srv)
    assert s["estop"] is True and s["mode"] == "stopped", (s["mode"], s["message"])
    c = srv.client("t")
    for path, body in (("/confirm", {}), ("/move", {"joints": [20, 0, 0, 0, 0]})):
        r = c.post(path, json=body)
        assert r.status_code == 409 and r.json()["error"]["code"] == "estop_latched", r.text
    c.post("/reset").raise_for_status()
    assert srv.state()["estop"] is False
    wait_for(lambda: _kept(data) is False, 5, what="the reset in the store")
    srv.stop()

    srv = server_factory(data=data)  # reset before the restart: not latched after it
    assert reconnected(srv)["estop"] is False
