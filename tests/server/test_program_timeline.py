"""A program's planned motion against time (issue 15 item 4), on a real server: what the plot
draws is what the arm then does (same end pose, the run takes as long as planned), inside the
joint ranges and speed limits, and a step the arm would refuse ends the plan with its reason."""

from __future__ import annotations

import itertools

import pytest

from app.client import PendantError
from tests.support.teach import near, program_client, wait_joints

_n = itertools.count()

A = [30.0, 10.0, 20.0, 0.0, 10.0]
B = [-30.0, 0.0, 30.0, 10.0, -10.0]


@pytest.fixture
def arm(server):
    with program_client(server, "timeline-test") as client:
        yield client


def _program(arm, steps):
    return arm.create_program(f"timeline-{next(_n)}", steps)["id"]


def test_the_plan_is_what_the_arm_then_does(arm):
    home = arm.state()["joints"]
    a = arm.teach(f"tl-a-{next(_n)}", joints=A)["id"]
    b = arm.teach(f"tl-b-{next(_n)}", joints=B)["id"]
    steps = [
        {"type": "move", "position_id": a},
        {"type": "wait", "seconds": 0.5},
        {"type": "gripper", "angle": 20},
        {"type": "set_speed", "percent": 50},
        {"type": "move", "position_id": b, "kind": "linear"},
        {"type": "move", "position_id": a, "speed_percent": 80},
    ]
    pid = _program(arm, steps)
    arm.set_speed(100)
    plan = arm.timeline(pid)
    assert plan["complete"] and not plan["problems"], plan["problems"]
    assert [s["type"] for s in plan["steps"]] == [s["type"] for s in steps]
    t, q = plan["t"], plan["joints_deg"]
    assert len(t) == len(q) == len(plan["tcp_speed_mm_s"]) == len(plan["gripper_deg"])
    assert t == sorted(t) and t[0] == 0 and t[-1] == plan["duration"]
    assert near(q[0], home) and near(q[-1], A, 0.05)
    wait_step = plan["steps"][1]
    assert wait_step["t1"] - wait_step["t0"] == pytest.approx(0.5, abs=1e-3)
    assert plan["gripper_deg"][-1] == 20
    # inside the ranges, the joint speeds under their limits at the override of each move
    for j, info in enumerate(plan["joints"]):
        assert all(info["min"] - 1e-6 <= row[j] <= info["max"] + 1e-6 for row in q)
        assert 0 < info["peak_speed"] <= info["max_speed"] * 1.01, info
    # the straight line runs at half speed (the set_speed step): its TCP speed under half the cap
    line = plan["steps"][4]
    on_line = [
        v for ti, v in zip(t, plan["tcp_speed_mm_s"], strict=True) if line["t0"] < ti <= line["t1"]
    ]
    assert on_line and max(on_line) <= plan["tcp_limit_mm_s"] * 0.5 * 1.05
    # a slower override plans the moves without a speed of their own slower (speeds and
    # accelerations scaled: a quarter of both takes two to four times as long); a move with
    # its own speed keeps its time
    slow = arm.timeline(pid, speed_percent=25)["steps"]

    def took(steps, i):
        return steps[i]["t1"] - steps[i]["t0"]

    assert 2 * 0.98 <= took(slow, 0) / took(plan["steps"], 0) <= 4 * 1.02
    assert took(slow, 5) == pytest.approx(took(plan["steps"], 5), rel=0.02)

    arm.run_program(pid)
    last = arm.wait_program_done(timeout=120)
    ran = last["finished"] - last["started"]  # the server's clock
    assert last["result"] == "done", last
    wait_joints(arm, A, tol=0.6)
    # the run takes the planned time, plus a little per step for the runner's hand-overs
    assert plan["duration"] * 0.95 <= ran <= plan["duration"] + 0.5 * len(steps) + 3, (
        ran,
        plan["duration"],
    )


def test_a_refused_step_ends_the_plan_with_its_reason(arm):
    # a straight line from one side of the base to the other passes over the base axis,
    # through poses the wrist cannot keep its pitch in: the controller refuses it
    left = arm.teach(f"tl-l-{next(_n)}", joints=[-80.0, 40.0, 60.0, 0.0, 0.0])["id"]
    right = arm.teach(f"tl-r-{next(_n)}", joints=[80.0, 40.0, 60.0, 0.0, 0.0])["id"]
    pid = _program(
        arm,
        [
            {"type": "move", "position_id": left},
            {"type": "move", "position_id": right, "kind": "linear"},
            {"type": "wait", "seconds": 1},
        ],
    )
    plan = arm.timeline(pid)
    assert not plan["complete"]
    assert len(plan["steps"]) == 2 and plan["problems"][0].startswith("step 2:"), plan
    assert "straight line" in plan["problems"][0] or "reach" in plan["problems"][0]


def test_bad_requests_say_what_is_allowed(arm):
    with pytest.raises(PendantError) as err:
        arm.timeline(10**9)
    assert err.value.status == 404
    pid = _program(arm, [{"type": "wait", "seconds": 1}])
    for bad in (0, 101):
        with pytest.raises(PendantError) as err:
            arm.timeline(pid, speed_percent=bad)
        assert err.value.status == 422
    assert arm.timeline(pid)["duration"] == 1.0
