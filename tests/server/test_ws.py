"""The WebSocket against a real server: state stream, hold-to-jog with heartbeat and deadman,
closing the socket, malformed messages, the token."""

from __future__ import annotations

import contextlib
import itertools
import threading

import httpx
import pytest

from tests.support.server import confirmed_client, wait_for

JOG = {"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1}


@contextlib.contextmanager
def heartbeats(ws, period=0.1):
    stop = threading.Event()

    def beat():
        while not stop.wait(period):
            with contextlib.suppress(Exception):
                ws.send({"type": "heartbeat"})

    t = threading.Thread(target=beat, daemon=True)
    t.start()
    try:
        yield
    finally:
        stop.set()
        t.join()


def ready(srv, client_id):
    c = confirmed_client(srv, client_id)
    c.put("/speed", json={"percent": 100}).raise_for_status()
    c.post("/move", json={"joints": [0, 0, 0, 0, 0]}).raise_for_status()  # the eased move
    try:
        wait_for(lambda: srv.state()["mode"] == "idle", 20, what="idle after the eased move")
    except AssertionError as exc:
        s = srv.state()
        raise AssertionError(
            f"{exc}; mode {s['mode']!r}, message {s['message']!r}, link {s['link']}, "
            f"joints {s['joints']}, target {s['target']}\n{srv.output()[-3000:]}"
        ) from None
    return c


def test_state_streams_at_50_hz_after_hello(server, ws_factory):
    ws = ws_factory(server, "watcher")
    first = ws.state()
    last = ws.state(lambda s: s["seq"] >= first["seq"] + 50, timeout=5, what="50 more frames")
    # the server's own timestamps: a client thread starved by a busy machine reads frames in
    # bursts, but the rate they were sent at is what a pendant sees
    took = (last["time"] - first["time"]) * 50 / (last["seq"] - first["seq"])
    frames = ws.states()
    assert 0.8 < took < 2.0, f"50 frames were sent over {took:.2f} s"
    seqs = [s["seq"] for s in frames]
    assert seqs == sorted(seqs)
    assert {"joints", "tcp", "mode", "link", "program", "control"} <= set(frames[-1])


def test_hold_to_jog_with_heartbeats_then_release(server, ws_factory):
    ready(server, "jogger")
    ws = ws_factory(server, "jogger")
    with heartbeats(ws):
        ack = ws.request(JOG)
        assert ack["type"] == "ack"
        s0 = ws.state(lambda s: s["mode"] == "jogging")
        # hold the button 1.2 s by the server's clock: heartbeats keep it alive past the
        # 500 ms deadman
        mid = ws.state(lambda s: s["time"] >= ack["time"] + 1.2, timeout=30, what="1.2 s on")
        assert mid["mode"] == "jogging", mid["message"]
        moved = mid["joints"][0] - s0["joints"][0]
        # a quarter of 90 deg/s after a 0.2 s ramp: about 22 deg in 1.2 s
        assert 10 < moved < 0.25 * 90 * 1.5
        stop = ws.request({"type": "jog_stop"})
        assert stop["type"] == "ack"
        stopped = ws.state(lambda s: s["mode"] == "idle", timeout=10)
        assert stopped["time"] - stop["time"] < 1.0  # at once, by the server's clock
    later = wait_for(lambda: (s := server.state()) and s, what="state")
    assert later["joints"][0] == pytest.approx(stopped["joints"][0], abs=0.5)
    assert mid["joints"][1:] == [0, 0, 0, 0]


def test_no_heartbeat_stops_the_arm_after_the_deadman(server, ws_factory):
    ready(server, "sleepy")
    ws = ws_factory(server, "sleepy")
    since = ws.mark()
    ack = ws.request({**JOG, "direction": -1})
    s = ws.state(lambda s: s["mode"] == "idle", timeout=10, since=since, what="deadman stop")
    assert "deadman" in s["message"]
    event = ws.wait(lambda m: m.get("type") == "event" and m.get("event") == "deadman", 10)
    took = event["time"] - ack["time"]  # the server's clock: jog started to deadman stop
    assert 0.4 < took < 1.2, took
    # 0.3 s later (the server's clock) it has not moved on
    later = ws.state(lambda m: m["time"] >= event["time"] + 0.3, timeout=30, what="0.3 s on")
    assert later["joints"][0] == pytest.approx(s["joints"][0], abs=0.3)
    assert -15 < s["joints"][0] < 0


def test_deadman_time_is_configurable(server_factory, ws_factory):
    srv = server_factory("--deadman-ms", "1200")
    ready(srv, "slow")
    ws = ws_factory(srv, "slow")
    ack = ws.request(JOG)
    event = ws.wait(lambda m: m.get("type") == "event" and m.get("event") == "deadman", 20)
    assert 1.1 < event["time"] - ack["time"] < 2.5


def test_closing_the_socket_stops_a_jog_at_once(server_factory, ws_factory):
    srv = server_factory("--deadman-ms", "3000")
    ready(srv, "leaver")
    ws = ws_factory(srv, "leaver")
    watcher = ws_factory(srv, "watcher")  # its frames carry the server's clock
    ws.request(JOG)
    last = watcher.state(lambda s: s["mode"] == "jogging", timeout=10, what="jogging")
    ws.close()
    s = watcher.state(lambda s: s["mode"] == "idle", timeout=10, what="idle after close")
    assert s["time"] - last["time"] < 1.0  # far less than the 3 s deadman
    assert "disconnected" in s["message"]


BAD_MESSAGES = [
    "not json",
    "[1, 2, 3]",
    "42",
    '"hello"',
    "{}",
    '{"type": "dance"}',
    '{"type": 7}',
    '{"type": "jog_start", "mode": "joint", "axis": 9, "direction": 1}',
    '{"type": "jog_start", "mode": "cartesian", "axis": "q", "direction": 1}',
    '{"type": "jog_start", "mode": "joint", "axis": 1, "direction": 5}',
    '{"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1, "bogus": true}',
    '{"type": "control", "action": "steal"}',
    '{"type": "hello", "client_id": 12}',
    '{"type": "hello", "client_id": "' + "x" * 200 + '"}',
    '{"type": "heartbeat", "id": {"nested": 1}}',
    "{" * 5000,
    "x" * 20000,
    '{"type": "heartbeat", "pad": "' + "y" * 2_000_000 + '"}',
]


def test_malformed_messages_get_an_error_and_the_connection_stays(server, ws_factory):
    ws = ws_factory(server, "fuzzer")
    for bad in BAD_MESSAGES:
        since = ws.mark()
        ws.send(bad)
        err = ws.wait(lambda m: m.get("type") == "error", 3.0, since, what=f"error for {bad[:40]}")
        assert err["code"] and err["message"]
    since = ws.mark()
    ws.send(b"\x00\x01binary")
    ws.wait(lambda m: m.get("type") == "error" and "binary" in m["message"], 3.0, since)
    assert ws.request({"type": "ping"})["type"] == "ack"
    ws.state()  # still streaming
    assert httpx.get(server.url + "/healthz").json()["status"] == "ok"


def test_commands_before_hello_are_refused(server, ws_factory):
    ws = ws_factory(server, "anon", hello=False)
    err = ws.request(JOG)
    assert err["type"] == "error" and "hello" in err["message"]
    ws.send({"type": "hello", "client_id": "anon"})
    ws.state()


def test_ws_commands_need_the_token_but_watching_does_not(server_factory, ws_factory):
    srv = server_factory("--token", "tok")
    ready(srv, "owner")
    watcher = ws_factory(srv, "nosy", token="")
    watcher.state()
    err = watcher.request(JOG)
    assert err["type"] == "error" and err["code"] == "unauthorized"
    assert watcher.request({"type": "control", "action": "takeover"})["code"] == "unauthorized"
    bad = ws_factory(srv, "bad", hello=False)
    reply = bad.request({"type": "hello", "client_id": "bad", "token": "nope"})
    assert reply["type"] == "error" and reply["code"] == "unauthorized"
    # E-stop is accepted without a token
    assert watcher.request({"type": "estop"})["type"] == "ack"
    assert srv.state()["estop"] is True
    owner = ws_factory(srv, "owner")  # sends the token
    srv.client("owner").post("/reset").raise_for_status()
    assert owner.request(JOG)["type"] == "ack"
    assert owner.request({"type": "jog_stop"})["type"] == "ack"


def test_continuous_cartesian_jog_in_the_tool_frame(server, ws_factory):
    import numpy as np

    import kinematics

    robot = kinematics.default_robot()
    c = ready(server, "cart")
    c.post("/move", json={"joints": [10, 20, 30, 0, 20]}).raise_for_status()
    wait_for(lambda: server.state()["mode"] == "idle", 20, what="idle at the start pose")
    ws = ws_factory(server, "cart")
    s0 = ws.state()
    axis = robot.fk(s0["joints"])[:3, 2]  # the tool's z (approach) axis
    with heartbeats(ws):
        ack = ws.request(
            {
                "type": "jog_start",
                "mode": "cartesian",
                "frame": "tool",
                "axis": "z",
                "direction": -1,
            }
        )
        assert ack["type"] == "ack"
        ws.state(lambda s: s["time"] >= ack["time"] + 0.8, timeout=30, what="0.8 s of jog")
        ws.request({"type": "jog_stop"})
    s1 = ws.state(lambda s: s["mode"] == "idle", timeout=2.0)
    moved = np.array(s1["tcp"]["position"]) - np.array(s0["tcp"]["position"])
    along = float(moved @ -axis)
    assert along > 10  # backed away along the tool axis...
    assert np.linalg.norm(moved + along * axis) < 0.1 * along + 1.0  # ...and only along it
    speeds = []
    states = [s for s in ws.states() if s["mode"] == "jogging"]
    for a, b in itertools.pairwise(states):
        dt = b["time"] - a["time"]
        if dt > 0.01:
            dp = np.linalg.norm(np.subtract(b["tcp"]["position"], a["tcp"]["position"]))
            speeds.append(dp / dt)
    assert speeds and np.median(speeds) < 250
