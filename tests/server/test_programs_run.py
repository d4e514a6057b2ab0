"""Replaying programs on a real server with the simulated arm: run, loops, progress, pause,
resume, single-step, stop, busy, E-stop."""

from __future__ import annotations

import asyncio
import itertools
import json

import pytest
import websockets

from app.client import PendantError
from tests.support.server import wait_for
from tests.support.teach import near, program_client, wait_joints

_n = itertools.count()

A = [0.0, 0.0, 0.0, 0.0, 0.0]
B = [40.0, 20.0, 30.0, 10.0, -20.0]
C = [-40.0, -10.0, 10.0, 0.0, 20.0]


@pytest.fixture
def arm(server):
    with program_client(server, "runner-test") as client:
        yield client


def _positions(arm):
    tag = next(_n)
    return [arm.teach(f"run-{tag}-{i}", joints=q)["id"] for i, q in enumerate((A, B, C))]


def _move(pid, speed=100):
    return {"type": "move", "position_id": pid, "speed_percent": speed}


def test_run_loops_and_progress(arm):
    a, b, c = _positions(arm)
    steps = [
        _move(a),
        _move(b),
        {"type": "gripper", "angle": 20},
        {"type": "wait", "seconds": 0.1},
        _move(c),
        {"type": "gripper", "action": "open"},
    ]
    prog = arm.create_program(f"loops-{next(_n)}", steps, loops=1)
    started = arm.run_program(prog["id"], loops=2)
    assert started["state"] == "running" and started["steps"] == 6 and started["loops"] == 2
    seen = set()

    def watch():
        s = arm.state()
        if s["program"]:
            assert s["mode"] in ("playing", "paused")
            assert s["program"]["id"] == prog["id"] and s["program"]["steps"] == 6
            seen.add((s["program"]["loop"], s["program"]["step"]))
            return None
        return s

    wait_for(watch, timeout=60, interval=0.01, what="the program to end")
    last = arm.program_status()["last"]
    assert (
        last["result"] == "done"
        and (last["loop"], last["step"]) == (2, 6)
        and last["message"] is None
    )
    assert {loop for loop, _ in seen} == {1, 2}  # progress published for both loops
    assert len({step for _, step in seen}) >= 3
    state = arm.state()
    assert near(state["joints"], C) and state["gripper"] == pytest.approx(90, abs=1)
    assert state["program"] is None and state["mode"] == "idle"


def test_pause_resume_step_stop(arm):
    a, b, c = _positions(arm)
    prog = arm.create_program(f"pause-{next(_n)}", [_move(a), _move(b, 10), _move(c), _move(a)])
    arm.goto(a, speed_percent=100)
    arm.wait_idle()
    arm.run_program(prog["id"])
    wait_for(lambda: arm.state()["program"]["step"] == 2, timeout=20, what="step 2")
    wait_for(lambda: not near(arm.state()["joints"], A, 1.0), timeout=10, what="moving")
    paused = arm.pause_program()["program"]
    assert paused["state"] == "paused" and paused["step"] == 2
    s1 = wait_for(
        lambda: (s := arm.state())["mode"] == "paused" and s, timeout=5, what="mode paused"
    )
    held = s1["joints"]
    assert not near(held, B, 1.0)  # stopped part way, not at the target
    s2 = arm.state()
    assert near(s2["joints"], held, 0.3)  # and it stays there
    arm.resume_program()
    wait_for(lambda: arm.state()["program"]["step"] == 3, timeout=30, what="step 3")
    assert near(arm.state()["joints"], B, 1.0) or arm.state()["program"]["step"] == 3
    arm.pause_program()
    wait_for(lambda: arm.state()["mode"] == "paused", timeout=5, what="paused again")
    stepped = arm.step_program()["program"]
    assert stepped["step"] == 3
    wait_for(
        lambda: (p := arm.state()["program"]) and p["step"] == 4 and p["state"] == "paused",
        timeout=30,
        what="one step run, then paused",
    )
    wait_joints(arm, C)
    stop = arm.stop_program()
    assert stop["program"] is None and stop["last"]["result"] == "stopped"
    assert arm.state()["program"] is None
    with pytest.raises(PendantError) as err:
        arm.resume_program()
    assert err.value.code == "no_program"


def test_busy_and_estop_end_the_program(arm):
    a, b, _ = _positions(arm)
    prog = arm.create_program(
        f"estop-{next(_n)}", [_move(a), {"type": "wait", "seconds": 30}, _move(b)]
    )
    arm.run_program(prog["id"])
    with pytest.raises(PendantError) as err:
        arm.run_program(prog["id"])
    assert err.value.code == "busy"
    with pytest.raises(PendantError) as err:
        arm.delete_program(prog["id"])
    assert err.value.code == "busy"
    wait_for(lambda: arm.state()["program"]["step"] == 2, timeout=20, what="waiting step")
    arm.estop()
    last = arm.wait_program_done(timeout=40)
    # the controller ends the run itself and the record says why
    assert last["result"] == "stopped" and "E-stop" in (last["message"] or ""), last
    assert last["step"] == 2
    assert arm.state()["estop"] is True
    arm.reset()
    with pytest.raises(PendantError) as err:
        arm.run_program(999_999)
    assert err.value.code == "not_found"


def test_empty_program_and_wait_timeout(arm):
    prog = arm.create_program(f"empty-{next(_n)}", [])
    with pytest.raises(PendantError) as err:
        arm.run_program(prog["id"])
    assert err.value.status == 422
    a, *_ = _positions(arm)
    prog = arm.create_program(f"long-{next(_n)}", [_move(a), {"type": "wait", "seconds": 20}])
    arm.run_program(prog["id"])
    with pytest.raises(TimeoutError):
        arm.wait_program_done(timeout=0.3)
    assert arm.stop_program()["last"]["result"] == "stopped"


def _distance_to_segment(p, a, b) -> float:
    ab = [y - x for x, y in zip(a, b, strict=True)]
    ap = [y - x for x, y in zip(a, p, strict=True)]
    t = max(0.0, min(1.0, sum(u * v for u, v in zip(ap, ab, strict=True)) / sum(u * u for u in ab)))
    return sum((x + t * u - y) ** 2 for x, u, y in zip(a, ab, p, strict=True)) ** 0.5


def test_linear_step_keeps_the_tcp_on_a_line(arm):
    tag = next(_n)
    up = arm.teach(f"lin-up-{tag}", joints=[-20.0, 0.0, 20.0, 0.0, 0.0])
    down = arm.teach(f"lin-down-{tag}", joints=[20.0, 20.0, 30.0, -10.0, 0.0])
    arm.goto(up["id"], speed_percent=100)
    arm.wait_idle()
    prog = arm.create_program(
        f"lin-{tag}",
        [{"type": "move", "position_id": down["id"], "kind": "linear", "speed_percent": 40}],
    )
    arm.run_program(prog["id"])
    a, b = up["tcp"]["position"], down["tcp"]["position"]
    worst = 0.0
    samples = 0

    def sample():
        nonlocal worst, samples
        s = arm.state()
        worst = max(worst, _distance_to_segment(s["tcp"]["position"], a, b))
        samples += 1
        return s["program"] is None

    wait_for(sample, timeout=30, interval=0.01, what="the linear program to end")
    assert arm.program_status()["last"]["result"] == "done"
    assert samples > 5
    assert worst < 3.0, f"TCP left the straight line by {worst:.1f} mm"
    wait_joints(arm, down["joints"])


def test_endless_program_of_instant_steps_keeps_the_server_responsive(arm, server, ws_factory):
    prog = arm.create_program(f"spin-{next(_n)}", [{"type": "wait", "seconds": 0}], loops=0)
    started = arm.run_program(prog["id"])
    assert started["loops"] == 0
    loops = wait_for(
        lambda: (p := arm.state()["program"]) and p["loop"] > 20 and p["loop"],
        timeout=10,
        what="many loops",
    )
    # the event loop is not starved: the state stream keeps its 50 Hz, by the server's clock
    ws = ws_factory(server, "watcher")
    first = ws.state()
    last = ws.state(lambda s: s["seq"] >= first["seq"] + 50, timeout=60, what="50 more frames")
    took = (last["time"] - first["time"]) * 50 / (last["seq"] - first["seq"])
    assert took < 2.0, f"50 frames were sent over {took:.2f} s"
    for _ in range(10):
        arm.state()
    assert arm.state()["program"]["loop"] >= loops
    assert arm.stop_program()["last"]["result"] == "stopped"


def test_progress_and_program_done_reach_websocket_clients(arm, server):
    a, b, _ = _positions(arm)
    prog = arm.create_program(
        f"ws-{next(_n)}", [_move(a), {"type": "wait", "seconds": 0.3}, _move(b)]
    )

    async def watch():
        async with websockets.connect(server.ws_url) as ws:
            await ws.send(json.dumps({"type": "hello", "client_id": "ws-watcher"}))
            await asyncio.to_thread(arm.run_program, prog["id"])
            steps, done = set(), None
            while done is None:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 20))
                if msg["type"] == "state" and msg["program"]:
                    steps.add(msg["program"]["step"])
                elif msg["type"] == "event" and msg["event"] == "program_done":
                    done = msg
            return steps, done

    steps, done = asyncio.run(watch())
    assert steps >= {2} and steps <= {1, 2, 3}
    assert done["result"]["result"] == "done" and prog["name"] in done["message"]


def test_start_paused_then_single_step_through(arm):
    a, b, _ = _positions(arm)
    arm.goto(a, speed_percent=100)
    arm.wait_idle()
    prog = arm.create_program(f"stepper-{next(_n)}", [_move(b), _move(a)])
    started = arm.run_program(prog["id"], paused=True)
    assert started["state"] == "paused" and started["step"] == 1
    assert arm.state()["mode"] == "paused"
    assert near(arm.state()["joints"], A)  # nothing moved
    arm.step_program()
    wait_for(
        lambda: (p := arm.state()["program"]) and p["step"] == 2 and p["state"] == "paused",
        timeout=20,
        what="step 1 done, paused at step 2",
    )
    wait_joints(arm, B)
    arm.step_program()
    last = arm.wait_program_done(timeout=20)
    assert last["result"] == "done"
    wait_joints(arm, A)
