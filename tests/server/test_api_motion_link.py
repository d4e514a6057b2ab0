"""Link loss and reconnect, the jog stream rate and straight-line moves, with the simulated
arm on a real pty (in this process, so the test can unplug it and read the arm's own state)."""

from __future__ import annotations

import concurrent.futures
import itertools
import threading
import time

import numpy as np
import pytest

from app.link.pty_sim import start_pty_sim
from tests.support.server import later_state, wait_for


@pytest.fixture
def pty_arm():
    sim = start_pty_sim(115200)
    yield sim
    sim.stop()


def confirm(srv, client_id="t"):
    c = srv.client(client_id)
    c.post("/confirm").raise_for_status()
    c.put("/speed", json={"percent": 100}).raise_for_status()
    c.post("/move", json={"joints": [0, 0, 0, 0, 0]}).raise_for_status()
    wait_for(lambda: srv.state()["mode"] == "idle", 10, what="idle")
    return c


def test_link_lost_faults_drops_motion_and_never_replays_it(server_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = confirm(srv)
    c.put("/speed", json={"percent": 20}).raise_for_status()
    c.post("/move", json={"joints": [80, 0, 0, 0, 0]}).raise_for_status()
    wait_for(lambda: srv.state()["joints"][0] > 3, what="moving")
    pty_arm.disconnect(down_for=None)  # unplugged mid-move
    s = wait_for(lambda: (s := srv.state())["mode"] == "fault" and s, 5, what="fault")
    assert s["link"]["status"] != "connected" and "motion dropped" in s["message"]
    r = c.post("/move", json={"joints": [0, 0, 0, 0, 0]})
    assert r.status_code in (409, 503) and r.json()["error"]["code"] in (
        "link_down",
        "not_confirmed",
    )
    # the arm halts by its own deadman (no more J lines); note where it stopped
    wait_for(lambda: pty_arm.arm.state == "Idle", 3, what="arm deadman halt")
    stopped = list(pty_arm.arm.current)
    pty_arm.reconnect()
    s = wait_for(
        lambda: (s := srv.state())["link"]["status"] == "connected" and s, 10, what="reconnected"
    )
    assert s["mode"] == "unconfirmed" and not s["confirmed"]
    # it starts from the pose the (still powered) arm reports, and sends no motion
    assert s["joints"] == pytest.approx(stopped[:5], abs=0.11)
    later_state(srv, 0.5, s["time"])
    assert pty_arm.arm.targets == pytest.approx(stopped, abs=0.01)
    assert pty_arm.arm.state == "Idle"
    assert c.post("/confirm").status_code == 200
    assert srv.state()["mode"] == "idle"


def test_straight_line_move_and_cartesian_jog_through_the_api(server_factory, ws_factory):
    import kinematics

    robot = kinematics.default_robot()
    srv = server_factory()
    c = confirm(srv)
    start = [10.0, 20.0, 30.0, 0.0, 20.0]
    c.post("/move", json={"joints": start}).raise_for_status()
    s0 = wait_for(lambda: (s := srv.state())["mode"] == "idle" and s, 10)
    p0 = np.array(s0["tcp"]["position"])
    p1 = p0 + np.array([0.0, 60.0, -40.0])
    ws = ws_factory(srv, "t")
    since = ws.mark()
    r = c.post("/move", json={"position": p1.tolist(), "kind": "linear", "speed_percent": 50})
    assert r.status_code == 200, r.text
    s1 = wait_for(lambda: (s := srv.state())["mode"] == "idle" and s, 10)
    assert np.array(s1["tcp"]["position"]) == pytest.approx(p1, abs=0.8)
    u = (p1 - p0) / np.linalg.norm(p1 - p0)
    path = [np.array(robot.position(st["joints"])) for st in ws.states(since)]
    assert len(path) > 10
    off = [np.linalg.norm((p - p0) - ((p - p0) @ u) * u) for p in path]
    assert max(off) < 1.0  # every streamed state lies on the straight line
    # unreachable: refused with the nearest reachable point
    r = c.post("/move", json={"position": [900, 0, 100], "kind": "linear"})
    assert r.status_code == 422 and r.json()["error"]["code"] == "unreachable"
    assert len(r.json()["error"]["allowed"]["nearest_position"]) == 3
    # a cartesian step jog in the base frame: 10 mm along -z
    r = c.post(
        "/jog",
        json={"mode": "cartesian", "frame": "base", "axis": "z", "direction": -1, "step": 10},
    )
    assert r.status_code == 200, r.text
    s2 = wait_for(lambda: (s := srv.state())["mode"] == "idle" and s, 10)
    moved = np.array(s2["tcp"]["position"]) - np.array(s1["tcp"]["position"])
    # angles go to the arm with one decimal: 0.1 deg at ~400 mm reach is up to 0.7 mm
    assert moved == pytest.approx([0, 0, -10], abs=0.8)


def test_9600_baud_streams_setpoints_at_20_hz(server_factory, ws_factory):
    sim = start_pty_sim(9600)
    try:
        srv = server_factory("--baud", "9600", serial=sim.link_path)
        confirm(srv)
        ws = ws_factory(srv, "t")
        lines = sim.arm.stats.lines
        start = ws.request({"type": "jog_start", "mode": "joint", "axis": 1, "direction": 1})
        frame = start
        while frame["time"] < start["time"] + 1.5:  # 1.5 s of jog by the server's clock
            ws.send({"type": "heartbeat"})
            frame = ws.state(timeout=10)  # the next frame: a heartbeat per frame (50 Hz)
        stop = ws.request({"type": "jog_stop"})
        lines = sim.arm.stats.lines - lines  # the J lines of the jog (and its stop)
        rate = lines / (stop["time"] - start["time"])
        # about 20 new setpoints per second reach the arm (not 50)
        assert 13 <= rate <= 27, (lines, rate)
    finally:
        sim.stop()


def test_link_lost_ends_a_running_program_and_says_why(server_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = confirm(srv)
    ids = [
        c.post("/positions", json={"name": n, "joints": j}).json()["id"]
        for n, j in (("l1", [40, 0, 0, 0, 0]), ("l2", [-40, 0, 0, 0, 0]))
    ]
    steps = [{"type": "move", "position_id": i, "kind": "joint", "speed_percent": 20} for i in ids]
    prog = c.post("/programs", json={"name": "lossy", "loops": 0, "steps": steps}).json()
    assert c.post(f"/programs/{prog['id']}/run", json={}).status_code == 200
    wait_for(lambda: srv.state()["mode"] == "playing", 10, what="playing")
    pty_arm.disconnect(down_for=None)
    wait_for(lambda: srv.state()["program"] is None, 10, what="program ended by the loss")
    last = c.get("/program").json()["last"]
    assert last["result"] == "stopped" and "link lost" in last["message"], last
    pty_arm.reconnect()
    wait_for(lambda: srv.state()["link"]["status"] == "connected", 10, what="reconnected")
    # nothing resumes by itself: the program stays ended and the arm is not driven
    later = later_state(srv, 0.5)
    assert later["program"] is None and later["mode"] == "unconfirmed"


@pytest.mark.parametrize("halt", ["/estop", "/stop"])
def test_a_stop_during_straight_line_planning_wins(server_factory, halt):
    """A straight line is planned in a worker (an IK per 2 mm: about 2 ms for this one with the
    compiled IK); an E-stop or stop that arrives meanwhile must win: the planned move never
    starts afterwards. The halt follows the move by delays spread over the plan's time, tried
    until one lands while the plan is solved; whatever the order, nothing moves once the halt
    has been answered."""
    srv = server_factory()
    c = confirm(srv)
    c.post("/move", json={"joints": [-40.0, 10.0, 40.0, 0.0, 20.0]}).raise_for_status()
    s0 = wait_for(lambda: (s := srv.state())["mode"] == "idle" and s, 10)
    far = (np.array(s0["tcp"]["position"]) + np.array([0.0, 200.0, 0.0])).tolist()
    other = srv.client("t")  # same holder, second connection

    def race(delay: float):
        """The move, and the halt ``delay`` s after it, from two threads released together."""
        both = threading.Barrier(2)

        def move():
            both.wait()
            return c.post("/move", json={"position": far, "kind": "linear"})

        def halted():
            both.wait()
            time.sleep(delay)
            return other.post(halt, json={})

        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            r, h = pool.submit(move), pool.submit(halted)
            return r.result(), h.result()

    def back_to_start():
        if halt == "/estop" and srv.state()["estop"]:
            c.post("/reset", json={}).raise_for_status()
        c.post("/move", json={"joints": s0["joints"]}).raise_for_status()
        wait_for(lambda: srv.state()["mode"] == "idle", 10, what="back at the start")

    outcomes: list[object] = []
    delays = itertools.cycle((0.0, 0.0005, 0.001, 0.002, 0.003, 0.03))
    while len(outcomes) < 60 and "stopped" not in outcomes:
        delay = next(delays)
        r, h = race(delay)
        assert h.status_code == 200, h.text
        moved_after = r.status_code == 200 and (
            r.json()["state"]["time"] > h.json()["state"]["time"]
            # a stop drops the motion at once, then waits for the arm to say it halted; a
            # motion in the stop's answer began after the stop, while the arm's H was out
            or h.json()["state"]["mode"] == "moving"
        )
        if moved_after:
            # the host served the halt before the move had arrived: the move then runs, as it
            # should; stop it and try again
            outcomes.append("halt first")
            other.post("/stop", json={}).raise_for_status()
            wait_for(lambda: srv.state()["mode"] == "idle", 10, what="stopped")
            back_to_start()
            continue
        outcomes.append(r.status_code if r.status_code == 200 else r.json()["error"]["code"])
        # whatever the order, nothing moves once the halt has been answered
        s1 = srv.state()
        s2 = later_state(srv, 0.4, s1["time"])
        assert s2["mode"] in ("stopped", "idle"), (delay, r.text, s2["mode"])
        assert s2["joints"] == pytest.approx(s1["joints"], abs=0.3), (delay, r.text)
        if halt == "/estop":
            assert s2["estop"] and s2["mode"] == "stopped"
        back_to_start()
    print(f"{halt}: {len(outcomes)} races: {outcomes}")
    # a halt landed while the plan was being solved (the case this test is about): the move's
    # answer says it was stopped while planned ("estop_latched" is a halt served before it)
    assert "stopped" in outcomes, outcomes
