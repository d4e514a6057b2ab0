"""Issue 27 item 8: on the jog/state WebSocket, any frame from the client in control that is not
a valid command stops the arm (the E-stop latches, as REST's E-stop does for any body); the
same frames from a watcher get an error and move nothing; the bare word ESTOP latches from
anyone; a handshake from a foreign Origin is refused with 403, a foreign Host with 421
(docs/security.md). Tried as an attacker (or a broken page) would: a real server, a real
``websockets`` client, a hold jog running when the frame lands."""

from __future__ import annotations

import socket

import pytest
import websockets.sync.client as wsc
from websockets.exceptions import InvalidStatus

from tests.server.test_ws import JOG, heartbeats, ready
from tests.support.server import wait_for

GARBAGE = [
    b"\x00\x01binary",
    b"",
    "ESTOP",
    "estop",
    "not json",
    '{"type": "jog_start", "mode": "joint", "axis": 1,',
    "[1, 2, 3]",
    "42",
    "{}",
    '{"type": "dance"}',
    '{"type": 7}',
    '{"type": "heartbeat", "id": {"nested": 1}}',
    '{"type": "jog_start", "mode": "joint", "axis": 9, "direction": 1}',
    '{"type": "heartbeat", "scale": "fast"}',
    '{"type": "control", "action": "steal"}',
    "{" * 5000,
    "x" * 20000,
]


def _label(frame) -> str:
    return repr(frame[:40])


@pytest.mark.parametrize("frame", GARBAGE, ids=_label)
def test_garbage_from_the_client_in_control_latches_the_estop_mid_jog(server, ws_factory, frame):
    c = ready(server, "owner")
    ws = ws_factory(server, "owner")
    with heartbeats(ws):
        assert ws.request(JOG)["type"] == "ack"
        wait_for(lambda: server.state()["mode"] == "jogging", 3, what="jogging")
        since = ws.mark()
        ws.send(frame)
        s = wait_for(lambda: (s := server.state())["estop"] and s, 3, what="latched")
    assert s["mode"] == "stopped", s
    reply = ws.wait(lambda m: m.get("type") in ("error", "ack"), 3, since, what="a reply")
    if reply["type"] == "error":  # a frame that is not an E-stop says what was wrong
        assert reply["code"] == "validation" and "latched" in reply["message"], reply
    else:
        assert reply["for"] == "estop", reply
    c.post("/reset").raise_for_status()


@pytest.mark.parametrize("frame", [f for f in GARBAGE if f not in ("ESTOP", "estop")], ids=_label)
def test_garbage_from_a_watcher_moves_nothing_and_stops_nothing(server, ws_factory, frame):
    c = ready(server, "owner")
    owner = ws_factory(server, "owner")
    watcher = ws_factory(server, "watcher")
    with heartbeats(owner):
        assert owner.request(JOG)["type"] == "ack"
        wait_for(lambda: server.state()["mode"] == "jogging", 3, what="jogging")
        since = watcher.mark()
        watcher.send(frame)
        err = watcher.wait(lambda m: m.get("type") == "error", 3, since, what="error")
        assert "latched" not in err["message"], err
        assert server.state()["mode"] == "jogging" and not server.state()["estop"]
        owner.request({"type": "jog_stop"})
    assert server.state()["control"]["owner"] == owner.tag
    c.post("/reset")


def test_the_word_estop_latches_from_anyone(server, ws_factory):
    c = ready(server, "owner")
    for word in ("ESTOP", " eStop\n", '"ESTOP"', '{"type": "ESTOP"}'):
        anon = ws_factory(server, "anon", hello=False)
        anon.send(word)
        wait_for(lambda: server.state()["estop"], 3, what=f"latched by {word!r}")
        anon.close()
        c.post("/reset").raise_for_status()


def _handshake(port: int, host: str, origin: str | None) -> int:
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    try:
        with wsc.connect(f"ws://{host}/api/v1/ws", sock=sock, origin=origin, open_timeout=5):
            return 101
    except InvalidStatus as exc:
        return exc.response.status_code


def test_handshakes_from_a_foreign_origin_or_host_are_refused(server):
    port = server.port
    own = f"127.0.0.1:{port}"
    assert _handshake(port, own, f"http://{own}") == 101
    assert _handshake(port, own, None) == 101  # a script: judged by token and control
    assert _handshake(port, own, "http://evil.example") == 403
    assert _handshake(port, f"evil.example:{port}", f"http://evil.example:{port}") == 421
