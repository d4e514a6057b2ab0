"""Request values are strict, finite and bounded; a position the running program uses is not
edited under it; /healthz reports the link (and the Dockerfile's HEALTHCHECK reads it right)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import httpx
import pytest

from app.client import PendantClient
from app.link.pty_sim import start_pty_sim
from tests.support.server import REPO, confirmed_client, wait_for
from tests.support.teach import ready_client


@pytest.fixture
def arm(server):
    client = ready_client(server, "validation-test")
    yield client
    client.close()


def _raw(arm: PendantClient, method: str, path: str, text: str) -> httpx.Response:
    """A body as the wire carries it: JSON with NaN/Infinity is what Python's json parses."""
    return arm._http.request(
        method, "/api/v1" + path, content=text, headers={"Content-Type": "application/json"}
    )


@pytest.mark.parametrize(
    "path,body,field",
    [
        ("/move", {"joints": ["10", 0, 0, 0, 0]}, "joints.0"),
        ("/move", {"joints": [0, 0, 0, 0, 0], "speed_percent": "50"}, "speed_percent"),
        ("/move", {"joints": [0, 0, 0, 0, 0], "gripper": "45"}, "gripper"),
        ("/move", {"joints": [True, 0, 0, 0, 0]}, "joints.0"),
        ("/jog", {"mode": "joint", "axis": "1", "direction": 1, "step": 5}, "axis"),
        ("/jog", {"mode": "joint", "axis": 1, "direction": 1, "step": "5"}, "step"),
        ("/gripper", {"angle": "30"}, "angle"),
        ("/fk", {"joints": [0, "0", 0, 0, 0]}, "joints.1"),
        ("/positions", {"name": "strings", "joints": ["10", 0, 0, 0, 0]}, "joints.0"),
        ("/positions", {"name": "grip-str", "joints": [0] * 5, "gripper": "30"}, "gripper"),
        ("/programs", {"name": "s", "steps": [{"type": "wait", "seconds": "1"}]}, "seconds"),
        ("/programs", {"name": "s", "loops": "2", "steps": []}, "loops"),
    ],
)
def test_strings_are_not_numbers(arm, path, body, field):
    before = arm.state()["joints"]
    r = arm._http.post("/api/v1" + path, json=body)
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "validation" and field in err["message"], err
    assert arm.state()["joints"] == before and arm.state()["mode"] == "idle"


@pytest.mark.parametrize("angle", ["1e308", "NaN", "Infinity", "-Infinity", "91", "-1"])
def test_a_gripper_step_is_finite_and_within_the_gripper_range(arm, angle):
    step = f'{{"type": "gripper", "angle": {angle}}}'
    body = f'{{"name": "bad grip {angle}", "steps": [{{"type": "wait", "seconds": 0}}, {step}]}}'
    r = _raw(arm, "POST", "/programs", body)
    assert r.status_code == 422, r.text
    msg = r.json()["error"]["message"]
    assert "steps.1" in msg, msg
    assert not [p for p in arm.programs() if p["name"].startswith("bad grip")]
    ok = arm.create_program(f"good grip {angle}", [{"type": "gripper", "angle": 90}])
    bad = _raw(arm, "PUT", f"/programs/{ok['id']}", body.replace("bad grip", "still bad"))
    assert bad.status_code == 422
    assert arm.program(ok["id"])["steps"] == [{"type": "gripper", "angle": 90}]
    arm.delete_program(ok["id"])


@pytest.mark.parametrize("value", ["1e308", "NaN", "Infinity"])
def test_positions_and_moves_refuse_non_finite_numbers(arm, value):
    r = _raw(arm, "POST", "/positions", f'{{"name": "nf", "joints": [{value}, 0, 0, 0, 0]}}')
    assert r.status_code == 422, r.text
    body = f'{{"name": "nf", "joints": [0, 0, 0, 0, 0], "gripper": {value}}}'
    r = _raw(arm, "POST", "/positions", body)
    assert r.status_code == 422, r.text
    r = _raw(arm, "POST", "/move", f'{{"joints": [0, 0, 0, 0, 0], "gripper": {value}}}')
    assert r.status_code == 422, r.text
    assert arm.find_position("nf") is None


def test_a_position_the_running_program_uses_cannot_be_edited(arm):
    used = arm.teach("used-by-run", joints=[0, 0, 0, 0, 0])
    free = arm.teach("not-in-run", joints=[5, 0, 0, 0, 0])
    prog = arm.create_program(
        "busy-run", [{"type": "wait", "seconds": 0}, {"type": "move", "position_id": used["id"]}]
    )
    arm.run_program(prog["id"], paused=True)
    try:
        for method, body in (("PATCH", {"joints": [30, 0, 0, 0, 0]}), ("DELETE", None)):
            r = arm._http.request(method, f"/api/v1/positions/{used['id']}", json=body)
            assert r.status_code == 409, r.text
            err = r.json()["error"]
            assert err["code"] == "busy" and "'busy-run'" in err["message"]
            assert "step 2" in err["message"] and err["allowed"]["steps"] == [2]
        r = arm._http.patch(f"/api/v1/positions/{used['id']}", json={"gripper": 10})
        assert r.status_code == 409
        assert arm.position(used["id"])["joints"] == [0, 0, 0, 0, 0]
        # a rename changes no motion; a position the program does not use is free
        assert arm.update_position(used["id"], name="used-renamed")["name"] == "used-renamed"
        assert arm.update_position(free["id"], joints=[6, 0, 0, 0, 0])["joints"][0] == 6
    finally:
        arm.stop_program()
    assert arm.update_position(used["id"], joints=[30, 0, 0, 0, 0])["joints"][0] == 30
    arm.delete_program(prog["id"])
    arm.delete_position(used["id"])
    arm.delete_position(free["id"])


def _docker_healthcheck(port: int) -> int:
    """Run the Dockerfile's HEALTHCHECK command against ``port``: its exit code."""
    text = (REPO / "Dockerfile").read_text()
    cmd = json.loads(re.search(r"HEALTHCHECK[^\n]*\\\n\s*CMD (\[.*\])", text).group(1))
    assert cmd[0] == "python", cmd
    argv = [sys.executable, *[a.replace("127.0.0.1:8000", f"127.0.0.1:{port}") for a in cmd[1:]]]
    return subprocess.run(argv, capture_output=True, timeout=30).returncode


def test_healthz_reports_the_link_and_estop(server_factory):
    sim = start_pty_sim(115200)
    try:
        srv = server_factory(serial=sim.link_path)
        r = httpx.get(srv.url + "/healthz")
        assert r.status_code == 200
        assert r.json()["status"] == "ok" and r.json()["link"] == "connected"
        assert r.json()["estop"] is False
        assert _docker_healthcheck(srv.port) == 0
        # E-stop latched: reported, still healthy (the link is up; it is a safe state)
        c = confirmed_client(srv, "health")
        c.post("/estop").raise_for_status()
        h = httpx.get(srv.url + "/healthz")
        assert h.status_code == 200 and h.json()["estop"] is True and h.json()["status"] == "ok"
        # the arm unplugged: degraded, 503, and the image's health check fails
        sim.disconnect(down_for=None)
        wait_for(lambda: httpx.get(srv.url + "/healthz").status_code == 503, 10, what="503")
        h = httpx.get(srv.url + "/healthz").json()
        assert h["status"] == "degraded" and h["link"] != "connected"
        assert _docker_healthcheck(srv.port) != 0
        # plugged in again: ok
        sim.reconnect()
        wait_for(lambda: httpx.get(srv.url + "/healthz").status_code == 200, 15, what="200")
        assert _docker_healthcheck(srv.port) == 0
    finally:
        sim.stop()
