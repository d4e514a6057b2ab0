"""Control is held by a secret (the client id); nothing the server publishes lets another client
act as the holder; control of a client that went away is released after a grace period."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import httpx

from tests.support.server import REPO, confirmed_client, wait_for

SECRET = "owner-7f3a9c2e51d04b8e"
FAR = [40.0, 10.0, 20.0, 0.0, 0.0]


def _strings(value, out: set[str]) -> set[str]:
    """Every string anywhere in a JSON value (keys too)."""
    if isinstance(value, str):
        out.add(value)
    elif isinstance(value, dict):
        for k, v in value.items():
            out.add(str(k))
            _strings(v, out)
    elif isinstance(value, list):
        for v in value:
            _strings(v, out)
    return out


def _event(ws, name: str, since: int, timeout: float = 5.0) -> dict:
    return ws.wait(
        lambda m: m.get("type") == "event" and m.get("event") == name,
        timeout,
        since,
        what=f"{name} event",
    )


def test_an_attacker_with_every_published_value_moves_nothing(server_factory, ws_factory):
    srv = server_factory()
    spy = ws_factory(srv, "spy")
    since = spy.mark()
    owner = confirmed_client(srv, SECRET, name="tablet")
    ws_owner = ws_factory(srv, SECRET, name="tablet")
    # the owner's events: a takeover from nobody, a takeover by someone else and back
    owner.post("/control", json={"action": "release"}).raise_for_status()
    owner.post("/control", json={"action": "takeover"}).raise_for_status()
    _event(spy, "takeover", since)
    assert ws_owner.request({"type": "control", "action": "takeover"})["type"] == "ack"
    frame = spy.state(lambda s: s["control"]["owner"] is not None)
    published: set[str] = set()
    for msg in spy.messages:  # every state frame, event and reply the spy was sent
        _strings(msg, published)
    _strings(srv.state(), published)
    _strings(httpx.get(srv.url + "/api/v1/control").json(), published)
    refused = srv.client("spy").post("/move", json={"joints": FAR})
    assert refused.status_code == 409
    _strings(refused.json(), published)
    assert SECRET not in published and not any(SECRET in s for s in published)
    assert frame["control"]["owner"] == ws_owner.tag and frame["control"]["owner_name"] == "tablet"
    before = srv.state()["joints"]

    tried = 0
    for value in sorted(published):
        if not value or len(value) > 64 or not value.isprintable():
            continue
        tried += 1
        r = httpx.post(
            srv.url + "/api/v1/move", headers={"X-Client-Id": value}, json={"joints": FAR}
        )
        assert r.status_code == 409, (value, r.text)
        assert r.json()["error"]["code"] == "not_in_control", value
    for value in (frame["control"]["owner"], frame["control"]["owner_name"], ws_owner.tag):
        ws = ws_factory(srv, value)
        reply = ws.request({"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1})
        assert reply.get("code") == "not_in_control", (value, reply)
        ws.close()
    assert tried > 20
    state = srv.state()
    assert state["mode"] == "idle" and state["joints"] == before  # nothing moved
    assert state["control"]["owner"] == ws_owner.tag
    # the owner itself still drives the arm
    assert owner.post("/move", json={"joints": FAR}).status_code == 200


def test_a_client_learns_its_tag_only_from_its_own_replies(server_factory, ws_factory):
    srv = server_factory()
    alice, bob = srv.client("alice-secret"), srv.client("bob-secret")
    a = alice.get("/control").json()
    assert a == {"owner": None, "owner_name": None, "you": False, "tag": a["tag"]}
    r = alice.post("/control", json={"action": "acquire"}).json()["control"]
    assert r["you"] is True and r["owner"] == a["tag"] != "alice-secret"
    b = bob.get("/control").json()
    assert b["you"] is False and b["owner"] == a["tag"] and b["tag"] != a["tag"]
    assert ws_factory(srv, "alice-secret").tag == a["tag"]  # hello says it too


def test_no_client_id_watches_and_stops_but_never_holds_control(server_factory):
    srv = server_factory()
    anon = httpx.Client(base_url=srv.url + "/api/v1", timeout=10)
    for path, body in (("/confirm", {}), ("/control", {"action": "takeover"})):
        r = anon.post(path, json=body)
        assert r.status_code == 422, r.text
        assert "X-Client-Id" in r.json()["error"]["message"]
    assert srv.state()["control"]["owner"] is None
    assert anon.post("/stop", json={}).status_code == 200
    assert anon.post("/estop", json={}).status_code == 200
    anon.close()


def test_control_of_a_client_gone_is_released_after_the_grace_period(server_factory, ws_factory):
    grace = 1.0
    srv = server_factory("--control-grace-s", str(grace))
    watcher = ws_factory(srv, "watcher")

    # a REST client that stops sending requests: released, announced to everyone
    since = watcher.mark()
    script = srv.client("script-secret", name="script")
    granted = script.post("/control", json={"action": "acquire"}).json()["state"]["time"]
    ev = _event(watcher, "released", since, timeout=10)
    assert ev["reason"] == "gone" and "script" in ev["message"]
    assert ev["time"] - granted >= grace
    assert srv.state()["control"]["owner"] is None

    # requests keep it: a script polling the state for three grace periods
    t0 = script.post("/control", json={"action": "acquire"}).json()["state"]["time"]
    while True:
        s = script.get("/state").json()
        assert s["control"]["owner_name"] == "script"
        if s["time"] > t0 + 3 * grace:
            break
    script.post("/control", json={"action": "release"}).raise_for_status()

    # an open WebSocket keeps it, however long the client stays silent
    tablet = ws_factory(srv, "tablet-secret", name="tablet")
    assert tablet.request({"type": "control", "action": "acquire"})["type"] == "ack"
    t0 = srv.state()["time"]
    s = watcher.state(lambda s: s["time"] > t0 + 3 * grace, timeout=3 * grace + 10)
    assert s["control"]["owner"] == tablet.tag
    # the tab closes: released one grace period later
    since = watcher.mark()
    tablet.close()
    closed = time.time()
    ev = _event(watcher, "released", since, timeout=10)
    assert ev["time"] - closed >= grace - 0.05 and ev["previous"] == tablet.tag
    wait_for(lambda: srv.state()["control"]["owner"] is None, what="control free")


def test_takeover_and_estop_messages_name_no_client_id(server_factory, ws_factory):
    srv = server_factory()
    watcher = ws_factory(srv, "watcher")
    since = watcher.mark()
    confirmed_client(srv, "first-secret")  # no name: shown by its tag
    srv.client("second-secret").post("/control", json={"action": "takeover"}).raise_for_status()
    srv.client("third-secret").post("/estop").raise_for_status()
    _event(watcher, "estop", since)
    text = json.dumps(watcher.messages[since:])
    for secret in ("first-secret", "second-secret", "third-secret"):
        assert secret not in text


def test_the_3d_views_client_id_is_made_at_start():
    """It was the constant '3d-view': any request carrying it acted as the 3D view."""
    code = "from app.viewer.bridge import CLIENT_ID; print(CLIENT_ID)"
    ids = {
        subprocess.run(
            [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout.strip()
        for _ in range(2)
    }
    assert len(ids) == 2 and "3d-view" not in ids
    assert all(20 <= len(i) <= 64 for i in ids)
