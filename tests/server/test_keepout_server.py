"""Keep-out zones on a real ``armpendant serve --serial sim --keepout FILE``: the zones come
from the settings' file (a table raised to 40 mm and a fixture box), GET /keepout shows them,
and every motion kind keeps out: a jog holds at the table and says so in the state, a move
and a straight line are refused (422, the zone and the part named) without the arm moving, a
program aborts before the step that would enter, /ik says a solution would enter."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.server.zones import Guard
from kinematics import default_robot
from kinematics import keepout as k
from tests.support.server import ServerProcess, confirmed_client, start_server, wait_for
from tests.support.teach import near

pytestmark = pytest.mark.timeout(180)

ROBOT = default_robot()
ZONES_TOML = """\
[keepout]
table_z = 40.0
[[keepout.boxes]]
name = "fixture"
min = [190.0, 100.0, 140.0]
max = [250.0, 160.0, 170.0]
"""
GUARD = Guard(ROBOT, k.Zones(40.0, (k.Box("fixture", (190, 100, 140), (250, 160, 170)),)))
HOME = [0.0, 0.0, 0.0, 0.0, 0.0]
SIDE = [30.0, 0.0, 0.0, 0.0, 0.0]  # turned towards the fixture, above it
DEEP = [0.0, -50.0, -30.0, 0.0, 0.0]  # the wrist below the table
_n = itertools.count()


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    tmp = tmp_path_factory.mktemp("keepout")
    zones = Path(tmp / "zones.toml")
    zones.write_text(ZONES_TOML)
    server = start_server(tmp, "--keepout", str(zones), "--deadman-ms", "5000")  # a busy CI
    yield server
    server.stop()
    server.assert_no_tracebacks()


@pytest.fixture
def arm(srv) -> httpx.Client:
    c = confirmed_client(srv, f"keepout-{next(_n)}")
    st = srv.state()
    if st["program"]:
        c.post("/program/stop", json={})
    goto(srv, c, HOME)
    return c


def goto(srv, c, joints) -> dict:
    r = c.post("/move", json={"joints": joints, "speed_percent": 100})
    assert r.status_code == 200, r.text
    return settled(srv, joints)


def settled(srv, joints) -> dict:
    last: dict = {}

    def there():
        s = last["state"] = srv.state()
        return s if s["mode"] == "idle" and near(s["joints"], joints, 0.3) else None

    try:
        return wait_for(there, timeout=60, what=f"arm idle at {joints}")
    except AssertionError as exc:  # say where it is and why (the state's message)
        s = last.get("state") or {}
        seen = {key: s.get(key) for key in ("mode", "joints", "message")}
        raise AssertionError(f"{exc}; last state {seen}") from None


def test_get_keepout_shows_the_zones_in_force(srv):
    z = httpx.get(srv.url + "/api/v1/keepout", timeout=5).json()
    assert z["table"] == {"z_min": 40.0}
    assert z["boxes"] == [{"name": "fixture", "min": [190, 100, 140], "max": [250, 160, 170]}]
    assert "gripper finger" in z["parts"]


def test_a_joint_jog_holds_at_the_table_and_says_so(srv, arm):
    r = arm.post("/jog", json={"mode": "joint", "axis": 2, "direction": -1})
    assert r.status_code == 200, r.text

    def held():
        arm.post("/jog/heartbeat", json={})  # hold-to-jog: the deadman needs them
        s = srv.state()
        return s if s["mode"] == "idle" and s["message"] else None

    s = wait_for(held, timeout=30, interval=0.05, what="the jog to hold")
    assert s["message"].startswith("jog held: keep-out zone: the "), s["message"]
    assert "below the table (no part below z = 40 mm" in s["message"]
    q = s["joints"]
    assert q[1] < -20  # it went down a good way first
    assert GUARD.hits(q) == []  # and stopped outside (the arm's 0.1 degree report)
    deeper = [q[0], q[1] - 1.0, *q[2:]]
    assert GUARD.hits(deeper)  # a degree further would be in the table: held at the boundary


def test_a_move_into_the_table_is_refused_and_nothing_moves(srv, arm):
    before = srv.state()["joints"]
    r = arm.post("/move", json={"joints": DEEP})
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"]["code"] == "keepout"
    msg, allowed = body["error"]["message"], body["error"]["allowed"]
    assert msg.startswith("the move would enter a keep-out zone on the way")
    assert allowed["zone"] == "table" and f"the {allowed['part']} would go below" in msg
    # by position: every IK solution is in the table
    r = arm.post("/move", json={"position": ROBOT.position(DEEP).tolist()})
    assert r.status_code == 422 and r.json()["error"]["code"] == "keepout", r.text
    assert srv.state()["mode"] == "idle" and srv.state()["joints"] == before


def test_a_straight_line_through_the_fixture_is_refused(srv, arm):
    goto(srv, arm, SIDE)
    p = ROBOT.position(SIDE)
    below = [float(p[0]), float(p[1]), 90.0]  # under the fixture: the end pose is clear
    r = arm.post("/move", json={"position": below, "pitch": 0.0, "kind": "linear"})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["code"] == "keepout" and err["allowed"]["zone"] == "fixture"
    assert err["message"].startswith("the straight line enters a keep-out zone at s=0.")
    assert "would enter the keep-out box 'fixture'" in err["message"]
    assert near(srv.state()["joints"], SIDE, 0.3) and srv.state()["mode"] == "idle"


def test_a_program_aborts_before_the_step_that_would_enter(srv, arm):
    tag = next(_n)
    ids = []
    for name, q in (("side", SIDE), ("deep", DEEP)):  # a position may be stored anywhere
        r = arm.post("/positions", json={"name": f"ko-{tag}-{name}", "joints": q})
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    steps = [{"type": "move", "position_id": i, "speed_percent": 100} for i in ids]
    r = arm.post("/programs", json={"name": f"ko-{tag}", "steps": steps})
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    r = arm.post(f"/programs/{pid}/run", json={})
    assert r.status_code == 200, r.text

    def finished():
        last = arm.get("/program").json().get("last")
        return last if last and last.get("id") == pid and srv.state()["program"] is None else None

    last = wait_for(finished, timeout=60, what="the program to end")
    assert last["result"] == "failed" and last["step"] == 2, last
    assert last["message"].startswith("step 2: keepout: the move would enter a keep-out zone")
    s = settled(srv, SIDE)  # step 1 ran; step 2 never moved the arm
    assert GUARD.hits(s["joints"]) == []


def test_ik_says_the_solution_would_enter(srv):
    below = ROBOT.position(DEEP).tolist()
    r = httpx.post(srv.url + "/api/v1/ik", json={"position": below}, timeout=30)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["solutions"] and body["clear"] is False
    assert all(m is not None and m["zone"] == "table" for m in body["keepout"])
    assert "the solution would enter a keep-out zone (every solution would)" in body["message"]
    fine = httpx.post(
        srv.url + "/api/v1/ik", json={"position": ROBOT.position(SIDE).tolist()}, timeout=30
    ).json()
    assert fine["clear"] is True and fine["keepout"][0] is None


def test_a_bad_keepout_file_stops_serve_with_the_field_named(tmp_path):
    import subprocess
    import sys

    from tests.support.server import REPO

    bad = tmp_path / "zones.toml"
    bad.write_text("[keepout]\ntable_z = 40.0\n[[keepout.boxes]]\nname = 'b'\nmin = [0, 0]\n")
    out = subprocess.run(
        [sys.executable, "-m", "app", "serve", "--keepout", str(bad), "--data", str(tmp_path)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out
    assert "keepout.boxes[0].min: must be [x, y, z] in mm" in out.stderr
    assert "Traceback" not in out.stderr
