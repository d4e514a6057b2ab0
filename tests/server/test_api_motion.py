"""The motion REST API against a real ``armpendant serve`` with the simulated arm."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from tests.support.server import confirmed_client, later_state, wait_for


def error_of(r: httpx.Response) -> dict:
    body = r.json()
    assert set(body) == {"error"}, body
    assert set(body["error"]) == {"code", "message", "allowed"}, body
    assert body["error"]["message"]
    return body["error"]


def wait_mode(srv, mode, timeout=10.0):
    return wait_for(lambda: (s := srv.state())["mode"] == mode and s, timeout, what=f"mode {mode}")


def test_health_state_robot_and_docs(server):
    h = httpx.get(server.url + "/healthz").json()
    assert h["status"] == "ok" and h["link"] == "connected" and h["estop"] is False
    s = server.state()
    for key in (
        "seq",
        "time",
        "mode",
        "joints",
        "gripper",
        "target",
        "target_gripper",
        "tcp",
        "speed_percent",
        "estop",
        "confirmed",
        "link",
        "control",
        "program",
        "message",
    ):
        assert key in s
    assert len(s["joints"]) == 5 and len(s["tcp"]["position"]) == 3
    robot = httpx.get(server.url + "/api/v1/robot").json()
    assert [j["name"] for j in robot["joints"]][:2] == ["base", "shoulder"]
    assert robot["joints"][2]["min_deg"] == -60.0 and robot["jog"]["tcp_max_mm_s"] == 250.0
    assert httpx.get(server.url + "/openapi.json").json()["paths"]["/api/v1/move"]
    assert httpx.get(server.url + "/docs").status_code == 200


def test_power_up_needs_a_confirm_and_the_first_move_is_eased(server_factory):
    srv = server_factory()
    c = srv.client("a")
    s = srv.state()
    assert s["mode"] == "unconfirmed" and not s["confirmed"]
    assert s["link"]["arm_state"] == "Limp"
    err = error_of(r := c.post("/move", json={"joints": [10, 0, 0, 0, 0]}))
    assert r.status_code == 409 and err["code"] == "not_confirmed" and "/confirm" in err["message"]
    r = c.post("/confirm", json={})
    assert r.status_code == 200 and r.json()["pose"] == [0, 0, 0, 0, 0, 45]
    wait_for(lambda: srv.state()["link"]["arm_state"] == "Idle", what="arm powered (Idle)")
    # first move after confirm: at most 20 % whatever was asked
    first = c.post("/move", json={"joints": [45, 0, 0, 0, 0], "speed_percent": 100}).json()
    wait_mode(srv, "idle")
    second = c.post("/move", json={"joints": [0, 0, 0, 0, 0], "speed_percent": 100}).json()
    assert first["duration"] > 3 * second["duration"]


def test_move_reaches_the_target_within_the_profile_time(server, ws_factory):
    c = confirmed_client(server)
    c.post("/move", json={"joints": [1, 0, 0, 0, 0]})  # the eased first move
    wait_mode(server, "idle")
    target = [40.0, -20.0, 30.0, 15.0, -25.0]
    ws = ws_factory(server, "watcher")  # the state frames carry the server's clock
    r = c.post("/move", json={"joints": target, "speed_percent": 80})
    assert r.status_code == 200, r.text
    planned = r.json()["duration"]
    assert r.json()["state"]["mode"] == "moving"
    s = ws.state(lambda s: s["mode"] == "idle", timeout=planned + 30, what="idle")
    took = s["time"] - r.json()["state"]["time"]
    assert took >= planned * 0.95
    assert took < planned + 1.0
    assert s["joints"] == pytest.approx(target, abs=0.11)
    assert s["target"] == pytest.approx(target, abs=0.11)


def test_refusals_say_what_is_allowed(server):
    c = confirmed_client(server)
    r = c.post("/move", json={"joints": [0, 0, 95, 0, 0]})
    err = error_of(r)
    assert r.status_code == 422 and err["code"] == "joint_limit"
    assert "joint 3" in err["message"] and "-60..90 deg" in err["message"]
    assert err["allowed"]["joints"][2]["max"] == 90.0
    r = c.post("/move", json={"joints": [0, 0, 0]})
    assert r.status_code == 422 and error_of(r)["code"] == "validation"
    r = c.post("/move", json={"joints": [0, 0, 0, 0, 0], "position": [1, 2, 3]})
    assert r.status_code == 422 and "exactly one" in error_of(r)["message"]
    r = c.put("/speed", json={"percent": 150})
    assert r.status_code == 422 and error_of(r)["code"] == "validation"
    r = c.post("/gripper", json={"angle": 120})
    assert r.status_code == 422 and error_of(r)["code"] == "joint_limit"
    assert error_of(r)["allowed"] == {"min": 0.0, "max": 90.0}
    r = c.post("/move", content=b"not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and error_of(r)["code"] == "validation"
    r = httpx.get(server.url + "/api/v1/nothing-here")
    assert r.status_code == 404 and error_of(r)["code"] == "not_found"


def test_estop_latches_until_reset_and_anyone_may_press_it(server):
    owner = confirmed_client(server, "owner")
    r = owner.post("/move", json={"joints": [60, 0, 0, 0, 0], "speed_percent": 10})
    assert r.status_code == 200
    wait_for(lambda: server.state()["joints"][0] > 1.0, what="arm moving")
    watcher = server.client("watcher")
    r = watcher.post("/estop")
    assert r.status_code == 200 and r.json()["state"]["estop"] is True
    s = server.state()
    assert s["mode"] == "stopped"
    wait_for(lambda: server.state()["link"]["arm_state"] == "Stop", what="arm in Stop")
    held = server.state()["joints"]
    r = owner.post("/move", json={"joints": [0, 0, 0, 0, 0]})
    assert r.status_code == 409 and error_of(r)["code"] == "estop_latched"
    assert "reset" in error_of(r)["message"]
    assert server.state()["joints"] == held  # nothing moved while latched
    r = watcher.post("/reset")
    assert r.status_code == 409 and error_of(r)["code"] == "not_in_control"
    assert owner.post("/reset").status_code == 200
    s = wait_mode(server, "idle")
    assert not s["estop"] and s["joints"][0] == pytest.approx(held[0], abs=0.2)
    wait_for(lambda: server.state()["link"]["arm_state"] in ("Idle", "Jog"), what="arm cleared")


def test_stop_halts_a_move_where_it_is(server):
    c = confirmed_client(server)
    start = server.state()["joints"][0]  # where the last test's E-stop left it
    r = c.post("/move", json={"joints": [-60, 0, 0, 0, 0], "speed_percent": 10})
    assert r.status_code == 200, r.text
    wait_for(lambda: server.state()["joints"][0] < start - 2, what="moving")
    assert c.post("/stop").status_code == 200
    s = wait_mode(server, "idle")
    later = later_state(server, 0.3, s["time"])  # a wrong controller betrays itself by moving on
    assert later["joints"] == pytest.approx(s["joints"], abs=0.3)
    assert later["joints"][0] > -50


def test_speed_override_and_gripper(server):
    c = confirmed_client(server)
    assert c.put("/speed", json={"percent": 30}).json()["percent"] == 30
    assert server.state()["speed_percent"] == 30
    assert c.post("/gripper", json={"action": "close"}).status_code == 200
    wait_for(lambda: server.state()["gripper"] == 0.0, what="gripper closed")
    assert c.post("/gripper", json={"angle": 60}).status_code == 200
    wait_for(lambda: server.state()["gripper"] == 60.0, what="gripper at 60")


def test_step_jog_moves_exactly_one_step(server):
    c = confirmed_client(server)
    c.post("/move", json={"joints": [0, 0, 0, 0, 0], "speed_percent": 100})
    wait_mode(server, "idle")
    r = c.post("/jog", json={"mode": "joint", "axis": 4, "direction": -1, "step": 5})
    assert r.status_code == 200, r.text
    s = wait_mode(server, "idle")
    assert s["joints"] == pytest.approx([0, 0, 0, -5, 0], abs=0.11)
    r = c.post("/jog", json={"mode": "joint", "axis": 9, "direction": 1, "step": 5})
    assert r.status_code == 422 and error_of(r)["code"] == "validation"


def test_fk_matches_the_state_tcp(server):
    s = server.state()
    r = httpx.post(server.url + "/api/v1/fk", json={"joints": s["joints"]})
    assert r.status_code == 200
    assert r.json()["position"] == pytest.approx(s["tcp"]["position"], abs=0.06)
    assert np.asarray(r.json()["matrix"]).shape == (4, 4)
    r = httpx.post(server.url + "/api/v1/fk", json={"joints": [0, 0, 200, 0, 0]})
    assert r.status_code == 422 and error_of(r)["code"] == "joint_limit"


def test_last_pose_survives_a_restart_and_is_the_power_up_pose(server_factory, tmp_path):
    data = tmp_path / "keep"
    srv = server_factory(data=data)
    c = confirmed_client(srv)
    target = [20.0, 10.0, -10.0, 5.0, 0.0]
    c.post("/move", json={"joints": target, "gripper": 30, "speed_percent": 100})
    wait_mode(srv, "idle")
    wait_for(lambda: srv.state()["gripper"] == 30.0, what="gripper")
    srv.stop()
    again = server_factory(data=data)
    s = again.state()
    assert s["mode"] == "unconfirmed"
    assert s["joints"] == pytest.approx(target, abs=0.11) and s["gripper"] == 30.0
    r = again.client("b").post("/confirm")
    assert r.json()["pose"] == pytest.approx([*target, 30.0], abs=0.11)


def test_a_token_guards_every_state_change_but_not_reads_or_estop(server_factory):
    srv = server_factory("--token", "s3cret")
    anon = srv.client("x", token="")
    r = anon.post("/confirm")
    assert r.status_code == 401 and error_of(r)["code"] == "unauthorized"
    assert anon.put("/speed", json={"percent": 10}).status_code == 401
    assert anon.post("/positions", json={"name": "p"}).status_code == 401  # the teach API too
    assert anon.get("/state").status_code == 200
    assert anon.post("/estop").status_code == 200
    bad = srv.client("y", token="wrong")
    assert bad.post("/reset").status_code == 401
    good = srv.client("z")
    assert good.post("/reset").status_code == 200
    assert good.post("/confirm").status_code == 200


def test_lowering_the_override_slows_a_running_move(server):
    c = confirmed_client(server)
    c.put("/speed", json={"percent": 100}).raise_for_status()
    c.post("/move", json={"joints": [-85, 0, 0, 0, 0]})
    wait_mode(server, "idle")
    started = c.post("/move", json={"joints": [85, 0, 0, 0, 0]}).json()
    planned = started["duration"]
    wait_for(lambda: server.state()["joints"][0] > -75, what="under way")
    slowed = c.put("/speed", json={"percent": 10}).json()
    # the override's filter settles: half a second by the server's clock
    a = wait_for(lambda: (s := server.state())["time"] > slowed["state"]["time"] + 0.5 and s)
    wait_for(lambda: server.state()["time"] > a["time"] + 0.5, what="half a second more")
    b = server.state()
    # the rate by the server's own clock (a busy host sleeps longer than asked)
    rate = (b["joints"][0] - a["joints"][0]) / (b["time"] - a["time"])
    # full speed would be 90 deg/s; at a tenth of it about 9 deg/s
    assert b["joints"][0] < 84 and 2 < rate < 20, (a["joints"][0], b["joints"][0], rate)
    c.put("/speed", json={"percent": 100}).raise_for_status()  # raising it: back to the plan
    end = wait_mode(server, "idle", timeout=30)
    assert end["time"] - started["state"]["time"] > planned + 0.5
