"""The bring-up wizard's API (issue 13 item 2) on the simulated arm behind a real pty, with
servo horns mounted off centre: trimming removes the mounting error (the arm's real joint
matches the model), the trims and captured limits are in the arm's EEPROM and in the overlay
beside the data, survive a restart and go to a fresh board at connect; bad values, a client
without control and a latched E-stop are refused with what is allowed."""

from __future__ import annotations

import json

import pytest

from app.link.pty_sim import start_pty_sim
from kinematics import default_robot
from tests.support.bringup import real_error, settled, trim_until_it_matches
from tests.support.server import confirmed_client, wait_for

MOUNTING = [4.0, -2.5, 0.0, 0.0, 0.0, 3.0]  # degrees each horn sits off its centre


def _idle(srv) -> None:
    wait_for(lambda: srv.state()["mode"] == "idle", 20, what="the arm at rest")


def test_trim_wizard_removes_the_mounting_error_and_a_new_board_gets_it_back(
    server_factory, tmp_path
):
    data = tmp_path / "data"
    sim = start_pty_sim(115200, mounting_error_deg=MOUNTING)
    try:
        srv = server_factory(serial=sim.link_path, data=data)
        c = confirmed_client(srv)
        for ch in (1, 2, 6):
            r = c.post("/bringup/begin", json={"channel": ch})
            assert r.status_code == 200, r.text
            assert r.json()["state"]["bringup"]["channel"] == ch  # the 3D view's ghost
            _idle(srv)
            assert abs(real_error(sim, ch)) > 2  # the horn is off: visibly wrong

            def nudge(step: int, ch: int = ch) -> None:
                r = c.post("/bringup/trim", json={"channel": ch, "step": step})
                assert r.status_code == 200, r.text

            trim_until_it_matches(sim, ch, nudge)
            assert abs(real_error(sim, ch)) <= 0.1  # one microsecond is 0.09 deg
        c.post("/bringup/finish", json={}).raise_for_status()
        assert srv.state()["bringup"] is None
        trims = c.get("/bringup").json()["trims_us"]
        assert trims == sim.arm.trims  # the arm's EEPROM has them
        assert trims[0] == pytest.approx(-44, abs=1) and trims[5] == pytest.approx(-33, abs=1)
        real = sim.arm.real_angles()
        assert real == pytest.approx(sim.arm.current, abs=0.1)

        # travel limits: move to the stop, step back, capture; the server enforces it
        c.post("/move", json={"joints": [40, 0, 0, 0, 0]}).raise_for_status()
        _idle(srv)
        r = c.post("/bringup/limit", json={"joint": 1, "end": "max"})
        assert r.status_code == 200, r.text
        assert r.json()["limits"] == [-90, 40]
        assert sim.arm.limits[0] == (-90, 40)  # and the arm's own copy ($L)
        r = c.post("/move", json={"joints": [50, 0, 0, 0, 0]})
        assert r.status_code == 422 and "-90..40 deg" in r.json()["error"]["message"], r.text
        robot = c.get("/robot").json()  # the robot the server enforces shows it
        assert [robot["joints"][0]["min_deg"], robot["joints"][0]["max_deg"]] == [-90, 40]
        # the IK (in the pool's processes) knows the captured limit too: from the robot file
        # the nearest solution is [50, 0, 0, 0, 0], narrowed only ones with J1 at most 40
        beyond = {"position": default_robot().position([50, 0, 0, 0, 0]).tolist(), "pitch": 0}
        ik = c.post("/ik", json=beyond, timeout=60).json()  # the pool's first use: slow
        assert ik["solutions"] and all(q[0] <= 40 + 1e-6 for q in ik["solutions"]), ik
        r = c.post("/jog", json={"mode": "joint", "axis": 1, "direction": 1, "step": 5})
        assert r.status_code == 422
        assert srv.state()["joints"][0] == pytest.approx(40, abs=0.05)
        # the gripper's open and closed angles
        c.post("/gripper", json={"angle": 80}).raise_for_status()
        wait_for(lambda: srv.state()["gripper"] == 80, 10, what="gripper at 80")
        assert c.post("/bringup/gripper", json={"which": "open"}).status_code == 200
        c.post("/gripper", json={"angle": 12}).raise_for_status()
        r = c.post("/bringup/gripper", json={"which": "closed"})  # still on its way
        assert r.status_code == 409 and "still moving" in r.json()["error"]["message"]
        wait_for(lambda: srv.state()["gripper"] == 12, 10, what="gripper at 12")
        assert c.post("/bringup/gripper", json={"which": "closed"}).status_code == 200
        c.post("/gripper", json={"action": "open"}).raise_for_status()
        wait_for(lambda: sim.arm.targets[5] == 80, 10, what="open = the captured 80")
        # a program's gripper step closes to the captured angle too, as its script would
        r = c.post(
            "/programs", json={"name": "grip", "steps": [{"type": "gripper", "action": "close"}]}
        )
        r.raise_for_status()
        c.post(f"/programs/{r.json()['id']}/run", json={}).raise_for_status()
        wait_for(lambda: sim.arm.targets[5] == 12, 10, what="close = the captured 12")
        wait_for(lambda: srv.state()["program"] is None, 20, what="the program done")
        overlay = json.loads((data / "robot_overlay.json").read_text())
        assert overlay["trims_us"] == trims
        assert overlay["limits"][0] == [-90, 40]
        assert overlay["gripper"] == {"open": 80, "closed": 12}
        srv.stop()
    finally:
        sim.stop()

    # a new board (EEPROM blank), the same horns: the restarted server gives it the trims
    fresh = start_pty_sim(115200, mounting_error_deg=MOUNTING)
    try:
        assert fresh.arm.trims == [0] * 6
        srv = server_factory(serial=fresh.link_path, data=data)
        wait_for(lambda: fresh.arm.trims == trims, 20, what="the trims on the new board")
        wait_for(lambda: fresh.arm.limits[0] == (-90, 40), 20, what="the limits on it")
        c = confirmed_client(srv)
        state = c.get("/bringup").json()
        assert state["limits"][0] == [-90, 40] and state["gripper"]["open"] == 80
        c.post("/move", json={"joints": [0, 0, 0, 0, 0], "gripper": 45}).raise_for_status()
        _idle(srv)
        wait_for(lambda: fresh.arm.current == [0, 0, 0, 0, 0, 45], 10, what="home")
        assert fresh.arm.real_angles() == pytest.approx(fresh.arm.current, abs=0.1)
        assert c.post("/move", json={"joints": [45, 0, 0, 0, 0]}).status_code == 422
    finally:
        fresh.stop()


def test_bad_values_other_clients_and_estop_are_refused_saying_what_is_allowed(server_factory):
    sim = start_pty_sim(115200)
    try:
        srv = server_factory(serial=sim.link_path)
        c = confirmed_client(srv)
        cases = [
            ({"channel": 1, "us": 250}, "-200..200"),
            ({"channel": 7, "step": 1}, "1..5 are the joints"),
            ({"channel": 1, "step": 80}, "-50..50"),
            ({"channel": 1, "us": 10, "step": 1}, "not both"),
            ({"channel": 1}, "not both"),
        ]
        for body, words in cases:
            r = c.post("/bringup/trim", json=body)
            assert r.status_code == 422, (body, r.text)
            err = r.json()["error"]
            assert words in err["message"] and err["allowed"], (body, err)
        c.post("/bringup/trim", json={"channel": 1, "us": 190}).raise_for_status()
        # eased in before the moves below: an E-stop during an easing keeps the trim reached
        wait_for(lambda: settled(sim, 1), 10, what="the trim eased in")
        r = c.post("/bringup/trim", json={"channel": 1, "step": 20})
        assert r.status_code == 422 and r.json()["error"]["allowed"]["now"] == 190
        assert sim.arm.trims[0] == 190
        r = c.post("/bringup/limit", json={"joint": 6, "end": "min"})
        assert r.status_code == 422 and "1..5" in r.json()["error"]["message"]
        r = c.post("/bringup/gripper", json={"which": "open"})  # at 45, closed is 0: fine
        assert r.status_code == 200
        r = c.post("/bringup/gripper", json={"which": "closed"})  # at 45 too: no travel
        assert r.status_code == 422 and "within 5 deg" in r.json()["error"]["message"]
        other = srv.client("someone-else")
        r = other.post("/bringup/trim", json={"channel": 1, "us": 0})
        assert r.status_code == 409 and r.json()["error"]["code"] == "not_in_control"
        # while the arm moves: refused; E-stop always works and latches the wizard too
        c.put("/speed", json={"percent": 10}).raise_for_status()
        c.post("/move", json={"joints": [60, 0, 0, 0, 0]}).raise_for_status()
        r = c.post("/bringup/trim", json={"channel": 1, "us": 0})
        assert r.status_code == 409 and r.json()["error"]["code"] == "busy"
        assert other.post("/estop", json={}).status_code == 200
        wait_for(lambda: sim.arm.state == "Stop", 5, what="the arm latched")
        r = c.post("/bringup/trim", json={"channel": 1, "us": 0})
        assert r.status_code == 409 and r.json()["error"]["code"] == "estop_latched"
        assert sim.arm.trims[0] == 190  # nothing changed
    finally:
        sim.stop()


def test_an_overlay_file_never_widens_a_limit_or_brings_a_bad_trim(tmp_path):
    """A hand-edited or damaged overlay: values out of range are left out, never applied."""
    from app.server import bringup
    from kinematics import default_robot

    robot = default_robot()
    (tmp_path / bringup.FILE).write_text("{not json")
    assert bringup.load(tmp_path, robot) == bringup.Overlay()
    (tmp_path / bringup.FILE).write_text(
        json.dumps(
            {
                "trims_us": [0, 0, 999, 0, 0, 0],  # one out of range: all trims left out
                "limits": [[-120, 40], [-10, 30], [5, 7], None, "x"],
                "gripper": {"open": 200, "closed": 10},
            }
        )
    )
    ov = bringup.load(tmp_path, robot)
    assert ov.trims_us == [0] * 6
    assert ov.limits == [None, [-10, 30], None, None, None]  # wider than the file / too short
    assert (ov.gripper_open, ov.gripper_closed) == (None, 10)
    ov.trims_us[0] = -12
    bringup.save(tmp_path, ov)
    assert bringup.load(tmp_path, robot).trims_us[0] == -12
