"""Teach REST on a real server: positions, programs, errors, control, export/import, script."""

from __future__ import annotations

import itertools
import shutil
import subprocess
from pathlib import Path

import httpx
import pytest

from app.client import PendantClient, PendantError
from tests.support.teach import near, ready_client, wait_joints

_names = itertools.count()


def uniq(prefix: str = "p") -> str:
    return f"{prefix}-{next(_names)}"


@pytest.fixture
def arm(server):
    client = ready_client(server)
    yield client
    client.close()


def _error(exc_info) -> PendantError:
    return exc_info.value


def test_teach_explicit_and_current_pose(arm):
    name = uniq()
    pos = arm.teach(f"  {name}  ", joints=[10, 5, 20, 0, -15], gripper=30)
    assert pos["name"] == name and pos["joints"] == [10, 5, 20, 0, -15] and pos["gripper"] == 30
    assert len(pos["tcp"]["position"]) == 3 and len(pos["tcp"]["ypr"]) == 3
    state = arm.state()
    here = arm.teach(uniq("here"))
    assert near(here["joints"], state["joints"]) and here["gripper"] == pytest.approx(
        state["gripper"], abs=0.6
    )
    assert arm.position(pos["id"]) == pos
    assert [p["id"] for p in arm.positions()][-2:] == [pos["id"], here["id"]]


def test_error_shapes(arm, server):
    name = uniq()
    pos = arm.teach(name, joints=[0, 0, 0, 0, 0])
    with pytest.raises(PendantError) as err:
        arm.teach(name.upper(), joints=[1, 1, 1, 1, 1])
    assert err.value.status == 409 and err.value.code == "conflict" and name in err.value.message
    with pytest.raises(PendantError) as err:
        arm.position(999_999)
    assert (err.value.status, err.value.code) == (404, "not_found")
    with pytest.raises(PendantError) as err:
        arm.teach(uniq(), joints=[0, 95, 0, 0, 0])
    e = err.value
    assert (e.status, e.code) == (422, "joint_limit")
    assert "shoulder" in e.message or "2" in e.message
    assert e.allowed["limits"][1] == [-60.0, 60.0]
    with pytest.raises(PendantError) as err:
        arm.teach("x" * 65, joints=[0, 0, 0, 0, 0])
    assert (err.value.status, err.value.code) == (422, "validation")
    assert err.value.allowed == {"length": [1, 64]}
    with pytest.raises(PendantError) as err:
        arm.update_position(pos["id"], joints=[0, 0, 0, 0])
    assert (err.value.status, err.value.code) == (422, "validation")
    with pytest.raises(PendantError) as err:
        arm.teach(uniq(), joints=[0, 0, 0, 0, 0], gripper=200)
    assert err.value.code == "joint_limit" and "gripper" in err.value.message
    # the raw JSON shape, as the page sees it
    r = httpx.post(
        server.url + "/api/v1/positions",
        json={"name": "", "joints": [0] * 5},
        headers={"X-Client-Id": arm.client_id},
    )
    assert r.status_code == 422
    assert set(r.json()["error"]) == {"code", "message", "allowed"}


def test_edit_rename_reorder_delete(arm):
    a = arm.teach(uniq("a"), joints=[0, 0, 0, 0, 0], gripper=10)
    b = arm.teach(uniq("b"), joints=[1, 1, 1, 1, 1])
    edited = arm.update_position(a["id"], name=" renamed-" + a["name"], joints=[5, 5, 5, 5, 5])
    assert edited["name"] == "renamed-" + a["name"] and edited["joints"] == [5, 5, 5, 5, 5]
    assert edited["gripper"] == 10  # left out: kept
    assert arm.update_position(a["id"], gripper=None)["gripper"] is None
    with pytest.raises(PendantError) as err:
        arm.update_position(a["id"], name=b["name"])
    assert err.value.code == "conflict"
    order = arm.reorder_positions([b["id"], a["id"]])
    assert [p["id"] for p in order][:2] == [b["id"], a["id"]]
    with pytest.raises(PendantError) as err:
        arm.reorder_positions([b["id"], b["id"]])
    assert err.value.status == 422
    assert arm.delete_position(b["id"]) == {"deleted": b["id"]}
    with pytest.raises(PendantError) as err:
        arm.delete_position(b["id"])
    assert err.value.code == "not_found"


def test_delete_position_used_by_program_lists_programs(arm):
    pos = arm.teach(uniq(), joints=[0, 0, 0, 0, 0])
    progs = [
        arm.create_program(uniq("prog"), [{"type": "move", "position_id": pos["id"]}])
        for _ in range(2)
    ]
    with pytest.raises(PendantError) as err:
        arm.delete_position(pos["id"])
    e = err.value
    assert (e.status, e.code) == (409, "conflict")
    assert sorted(e.allowed["programs"]) == sorted(p["name"] for p in progs)
    assert all(p["name"] in e.message for p in progs)
    for p in progs:
        arm.delete_program(p["id"])
    arm.delete_position(pos["id"])


def test_goto_moves_the_arm(arm):
    target = [12.0, 8.0, 15.0, 5.0, -10.0]
    pos = arm.teach(uniq(), joints=target, gripper=40)
    arm.goto(pos["id"], speed_percent=100)
    arm.wait_idle(timeout=20)
    state = wait_joints(arm, target)
    assert state["gripper"] == pytest.approx(40, abs=1)


def test_program_crud_and_validation(arm):
    a = arm.teach(uniq(), joints=[0, 0, 0, 0, 0])
    steps = [
        {"type": "move", "position_id": a["id"], "kind": "joint", "speed_percent": 80},
        {"type": "gripper", "action": "open"},
        {"type": "wait", "seconds": 0.1},
        {"type": "gripper", "angle": 20.0},
    ]
    prog = arm.create_program(uniq("prog"), steps, loops=2)
    assert prog["steps"] == steps and prog["loops"] == 2
    assert arm.program(prog["id"]) == prog
    assert prog["id"] in [p["id"] for p in arm.programs()]
    new = arm.replace_program(prog["id"], prog["name"] + "x", steps[:1], loops=0)
    assert new["name"] == prog["name"] + "x" and len(new["steps"]) == 1 and new["loops"] == 0
    bad_steps = [
        [{"type": "move", "position_id": 999_999}],
        [{"type": "fly"}],
        [{"type": "wait", "seconds": -1}],
        [{"type": "move", "position_id": a["id"], "speed_percent": 150}],
        [{"type": "gripper"}],
    ]
    for bad in bad_steps:
        with pytest.raises(PendantError) as err:
            arm.create_program(uniq("bad"), bad)
        assert err.value.status == 422, bad
    with pytest.raises(PendantError) as err:
        arm.create_program(new["name"], [])
    assert err.value.code == "conflict"
    arm.delete_program(prog["id"])
    with pytest.raises(PendantError) as err:
        arm.program(prog["id"])
    assert err.value.code == "not_found"


def test_changes_need_control(arm, server):
    other = PendantClient(server.url, client_id="someone-else", token=server.token)
    try:
        with pytest.raises(PendantError) as err:
            other.teach(uniq(), joints=[0, 0, 0, 0, 0])
        assert err.value.code == "not_in_control"
        assert other.positions() == arm.positions()  # reading needs no control
        with pytest.raises(PendantError):
            other.import_data({"positions": [{"name": uniq(), "joints": [0] * 5}]})
    finally:
        other.close()


def test_export_import_all_or_nothing(arm):
    a = arm.teach(uniq(), joints=[1, 2, 3, 4, 5], gripper=12)
    arm.create_program(uniq("prog"), [{"type": "move", "position_id": a["id"]}])
    data = arm.export()
    assert data["format"] == "armpendant/1"
    before = arm.export()
    bad = dict(
        data,
        positions=[*data["positions"], {"name": uniq(), "joints": [0, 99, 0, 0, 0]}],
        on_conflict="skip",
    )
    with pytest.raises(PendantError) as err:
        arm.import_data(bad, on_conflict="skip")
    assert err.value.code == "joint_limit" and "positions[" in err.value.message
    assert arm.export() == before
    with pytest.raises(PendantError) as err:
        arm.import_data(data)  # every name exists
    assert err.value.code == "conflict"
    assert arm.export() == before
    report = arm.import_data(data, on_conflict="skip")["imported"]
    assert report["positions"]["added"] == 0 and report["positions"]["skipped"] > 0
    fresh = {
        "positions": [{"name": uniq("imp"), "joints": [0, 1, 0, 1, 0]}],
        "programs": [
            {
                "name": uniq("imp-prog"),
                "loops": 1,
                "steps": [{"type": "move", "position": a["name"]}],
            }
        ],
    }
    report = arm.import_data(fresh)["imported"]
    assert report["positions"]["added"] == 1 and report["programs"]["added"] == 1
    assert arm.find_program(fresh["programs"][0]["name"])["steps"][0]["position_id"] == a["id"]


def test_exported_script_replays_the_program(arm, server, tmp_path):
    p1 = arm.teach(uniq("s1"), joints=[5, 5, 10, 0, 0])
    p2 = arm.teach(uniq("s2"), joints=[-10, 12, 18, 5, 8])
    prog = arm.create_program(
        uniq("script"),
        [
            {"type": "move", "position_id": p1["id"], "speed_percent": 100},
            {"type": "gripper", "angle": 25},
            {"type": "wait", "seconds": 0.05},
            {"type": "set_speed", "percent": 35},
            {"type": "move", "position_id": p2["id"], "speed_percent": 100},
        ],
    )
    text = arm.script(prog["id"])
    assert "arm.set_speed(35)" in text
    arm.set_speed(100)
    path = tmp_path / "clean" / "replay.py"
    path.parent.mkdir()
    path.write_text(text)
    before = arm.state()
    assert not near(before["joints"], p2["joints"])
    arm.control("release")
    out = run_bare_python(path, "--url", server.url, "--loops", "1", *_token(server))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "done" in out.stdout
    state = arm.state()
    assert near(state["joints"], p2["joints"]) and state["gripper"] == pytest.approx(25, abs=1)
    assert state["speed_percent"] == 35  # the script's set-speed step
    arm.control("takeover")
    arm.set_speed(100)


def _token(server) -> list[str]:
    return ["--token", server.token] if server.token else []


BARE_ENV = {"PATH": "/usr/bin:/bin", "LANG": "C.UTF-8"}


def run_bare_python(script, *args: str) -> subprocess.CompletedProcess:
    """``script`` under the system's bare ``python3`` (issue 12 item 11): an ``env -i``-like
    environment (no venv, no PYTHONPATH), in a directory without the repository, with no
    site-packages (``-S``) and isolated (``-I``): only the standard library can be imported."""
    python = shutil.which("python3", path=BARE_ENV["PATH"])
    assert python is not None, "no python3 in /usr/bin or /bin"
    cwd = Path(script).parent
    for module in ("app", "httpx"):  # the environment really is clean
        probe = subprocess.run(
            [python, "-I", "-S", "-c", f"import {module}"], env=BARE_ENV, cwd=cwd,
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        assert probe.returncode != 0 and "No module named" in probe.stderr, module
    return subprocess.run(
        [python, "-I", "-S", str(script), *args],
        env=BARE_ENV, cwd=cwd, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_script_download_for_a_unicode_name(arm):
    prog = arm.create_program(uniq("𝕿𝖍𝖊 ünï ☃"), [{"type": "wait", "seconds": 0}])
    resp = arm._http.get(f"/api/v1/programs/{prog['id']}/script")
    assert resp.status_code == 200
    assert resp.headers["content-disposition"].isascii()
    assert "time.sleep(0)" in resp.text


def test_teaching_grants_control_with_the_client_name(arm, server):
    arm.control("release")
    with PendantClient(server.url, client_id="named", name="phone", token=server.token) as phone:
        phone.teach(uniq("named"), joints=[0, 0, 0, 0, 0])
        assert phone.state()["control"] == {"owner": phone.tag, "owner_name": "phone"}
        phone.control("release")
