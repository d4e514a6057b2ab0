"""app.client against a real server: motion calls, error mapping, the example script."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from app.client import PendantClient, PendantError
from tests.support.server import REPO
from tests.support.teach import near, ready_client, wait_joints


@pytest.fixture
def arm(server):
    client = ready_client(server, "client-test")
    yield client
    client.close()


def test_motion_calls(arm):
    assert arm.health()["status"] == "ok"
    assert len(arm.robot()["joints"]) == 5
    arm.set_speed(100)
    target = [20.0, -10.0, 15.0, 5.0, 0.0]
    arm.move_joints(target, gripper=60)
    settled = arm.wait_idle(timeout=20)
    assert near(settled["joints"], target) and settled["gripper"] == pytest.approx(60, abs=1)
    arm.jog_step(1, 1, 5.0)
    wait_joints(arm, [25.0, -10.0, 15.0, 5.0, 0.0])
    fk = arm.fk(target)
    assert len(fk["position"]) == 3
    arm.gripper(action="close")
    arm.stop()
    arm.estop()
    assert arm.state()["estop"] is True
    with pytest.raises(PendantError) as err:
        arm.move_joints([0, 0, 0, 0, 0])
    assert err.value.code == "estop_latched" and err.value.status == 409
    with pytest.raises(PendantError) as err:
        arm.wait_idle(timeout=1)
    assert err.value.code == "estop_latched"
    arm.reset()
    assert arm.state()["estop"] is False


def test_errors_carry_code_message_allowed(arm, server):
    with pytest.raises(PendantError) as err:
        arm.move_joints([0, 99, 0, 0, 0])
    e = err.value
    assert e.status == 422 and e.code == "joint_limit" and e.message and e.allowed
    assert str(e).startswith("422 joint_limit: ")
    with pytest.raises(PendantError) as err:
        arm.request("GET", "/no/such/thing")
    assert err.value.status == 404 and err.value.code == "not_found"
    with pytest.raises(PendantError) as err:
        arm.set_speed(0)
    assert err.value.status == 422
    other = PendantClient(server.url, client_id="intruder", token=server.token)
    with pytest.raises(PendantError) as err:
        other.move_joints([0, 0, 0, 0, 0])
    assert err.value.code == "not_in_control" and err.value.allowed["owner"] == arm.tag
    other.close()


def test_find_helpers_ignore_case(arm):
    pos = arm.teach("Client Find Me", joints=[0, 0, 0, 0, 0])
    assert arm.find_position("  client find me ")["id"] == pos["id"]
    assert arm.find_position("nobody") is None
    prog = arm.create_program("Client Prog", [{"type": "wait", "seconds": 0}])
    assert arm.find_program("client prog")["id"] == prog["id"]
    assert arm.find_program("nothing") is None


@pytest.mark.parametrize("approach", ["joint", "linear"])
def test_example_teach_and_replay(server, approach):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    args = [
        sys.executable,
        str(REPO / "examples" / "teach_and_replay.py"),
        "--url",
        server.url,
        "--approach",
        approach,
        "--print-script",
    ]
    if server.token:
        args += ["--token", server.token]
    for _ in range(2 if approach == "joint" else 1):  # re-running replaces what it taught
        out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "result: done" in out.stdout
        # the printed script replays through the REST API with the standard library only
        assert "import urllib.request" in out.stdout and "app.client" not in out.stdout
    with PendantClient(server.url, client_id="check") as arm:
        state = arm.state()
        place = arm.find_position("example place")
        assert near(state["joints"], place["joints"])
        assert state["gripper"] == pytest.approx(90, abs=1)  # opened at the end
