"""Two clients contend for control of one real server (REST and WebSocket)."""

from __future__ import annotations

from tests.support.server import wait_for


def takeover_event(ws, since):
    return ws.wait(
        lambda m: m.get("type") == "event" and m.get("event") == "takeover",
        3.0,
        since,
        what="takeover event",
    )


def test_one_client_controls_the_others_watch_and_takeover_is_announced(server_factory, ws_factory):
    srv = server_factory()
    alice, bob = srv.client("alice", name="tablet"), srv.client("bob", name="phone")
    ws_a, ws_b = ws_factory(srv, "alice", name="tablet"), ws_factory(srv, "bob", name="phone")
    a_tag, b_tag = alice.get("/control").json()["tag"], bob.get("/control").json()["tag"]
    assert ws_a.tag == a_tag and ws_b.tag == b_tag and a_tag != b_tag  # hello tells the tag
    # the first state change grants control
    assert alice.post("/confirm").status_code == 200
    s = ws_b.state(lambda s: s["control"]["owner"] == a_tag)
    assert s["control"]["owner_name"] == "tablet"
    # bob watches: every state change is refused and says who holds control and what to do
    for method, path, body in [
        ("post", "/move", {"joints": [5, 0, 0, 0, 0]}),
        ("put", "/speed", {"percent": 10}),
        ("post", "/reset", {}),
        ("post", "/jog", {"mode": "joint", "axis": 1, "direction": 1}),
        ("post", "/control", {"action": "acquire"}),
    ]:
        r = getattr(bob, method)(path, json=body)
        assert r.status_code == 409, (path, r.text)
        err = r.json()["error"]
        assert err["code"] == "not_in_control" and "takeover" in err["message"]
        assert err["allowed"]["owner"] == a_tag
    assert (
        ws_b.request({"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1})["code"]
        == "not_in_control"
    )
    assert srv.state()["mode"] == "idle"  # nothing moved
    # bob takes over, explicitly: both clients are told
    since_a, since_b = ws_a.mark(), ws_b.mark()
    r = bob.post("/control", json={"action": "takeover"})
    assert r.status_code == 200 and r.json()["control"]["owner"] == b_tag
    assert r.json()["control"]["you"] is True
    ev = takeover_event(ws_a, since_a)
    assert "phone" in ev["message"] and ev["previous"] == a_tag and ev["owner"] == b_tag
    takeover_event(ws_b, since_b)
    # now alice is the watcher
    r = alice.post("/move", json={"joints": [5, 0, 0, 0, 0]})
    assert r.status_code == 409 and r.json()["error"]["allowed"]["owner"] == b_tag
    assert bob.post("/move", json={"joints": [5, 0, 0, 0, 0]}).status_code == 200
    # release hands control back to whoever asks first
    assert alice.post("/control", json={"action": "release"}).json()["control"]["owner"] == b_tag
    assert bob.post("/control", json={"action": "release"}).json()["control"]["owner"] is None
    assert ws_a.request({"type": "control", "action": "acquire"})["type"] == "ack"
    assert srv.state()["control"]["owner"] == a_tag


def test_takeover_stops_the_previous_owners_jog(server_factory, ws_factory):
    srv = server_factory("--deadman-ms", "3000")
    alice = srv.client("alice")
    alice.post("/confirm").raise_for_status()
    alice.post("/move", json={"joints": [0, 0, 0, 0, 0]}).raise_for_status()
    wait_for(lambda: srv.state()["mode"] == "idle", 10)
    ws_a = ws_factory(srv, "alice")
    ws_b = ws_factory(srv, "bob")
    reply = ws_a.request({"type": "jog_start", "mode": "joint", "axis": 2, "direction": -1})
    assert reply["type"] == "ack", reply
    ws_a.state(lambda s: s["mode"] == "jogging")
    ack = ws_b.request({"type": "control", "action": "takeover"})
    assert ack["type"] == "ack"
    s = ws_b.state(lambda s: s["mode"] == "idle", timeout=10)
    assert s["time"] - ack["time"] < 1.0  # not the 3 s deadman, by the server's clock
    assert "taken over" in s["message"]
    ws_a.send({"type": "heartbeat"})
    err = ws_a.request({"type": "jog_start", "mode": "joint", "axis": 2, "direction": -1})
    assert err["code"] == "not_in_control"
    # E-stop stays open to the watcher
    assert ws_a.request({"type": "estop"})["type"] == "ack"
    ws_b.wait(lambda m: m.get("type") == "event" and m.get("event") == "estop", 3.0)
    assert srv.state()["estop"] is True
