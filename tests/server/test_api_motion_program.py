"""Manual motion while a program plays: refused as busy; stop and E-stop end the program."""

from __future__ import annotations

from tests.support.server import confirmed_client, wait_for


def start_program(srv, c):
    ids = []
    for name, joints in (("a", [30, 0, 0, 0, 0]), ("b", [-30, 0, 0, 0, 0])):
        r = c.post("/positions", json={"name": name, "joints": joints})
        assert r.status_code in (200, 201), r.text
        ids.append(r.json()["id"])
    steps = [{"type": "move", "position_id": i, "kind": "joint", "speed_percent": 30} for i in ids]
    r = c.post("/programs", json={"name": "loop", "loops": 0, "steps": steps})
    assert r.status_code in (200, 201), r.text
    assert c.post(f"/programs/{r.json()['id']}/run", json={}).status_code == 200
    return wait_for(lambda: (s := srv.state())["mode"] == "playing" and s, 10, what="playing")


def test_manual_motion_is_busy_while_a_program_plays_and_stop_ends_it(server_factory):
    srv = server_factory()
    c = confirmed_client(srv)
    s = start_program(srv, c)
    assert s["program"]["name"] == "loop" and s["program"]["state"] == "running"
    for path, body in (
        ("/move", {"joints": [0, 0, 0, 0, 0]}),
        ("/jog", {"mode": "joint", "axis": 1, "direction": 1, "step": 2}),
        ("/gripper", {"action": "open"}),
    ):
        r = c.post(path, json=body)
        assert r.status_code == 409 and r.json()["error"]["code"] == "busy", (path, r.text)
        assert "program" in r.json()["error"]["message"]
    assert c.post("/stop").status_code == 200
    s = wait_for(lambda: (s := srv.state())["program"] is None and s, 10, what="program over")
    assert s["mode"] == "idle"
    assert c.post("/move", json={"joints": [0, 0, 0, 0, 0]}).status_code == 200


def test_estop_aborts_the_program(server_factory):
    srv = server_factory()
    c = confirmed_client(srv)
    start_program(srv, c)
    assert srv.client("someone").post("/estop").status_code == 200
    s = wait_for(lambda: (s := srv.state())["program"] is None and s, 10, what="program over")
    assert s["mode"] == "stopped" and s["estop"]
