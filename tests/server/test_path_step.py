"""Recorded paths (issue 15 item 3) on a real server with the simulated arm: ``POST /path``
and the ``path`` program step replay a joint stream with its timing at 25-200 % speed, through
the recorded poses without stopping, slowed where a joint's cap needs it; the step is in the
program export and the Python script, and a bad path is refused with what is allowed."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from app.client import PendantError
from tests.support.teach import program_client, wait_joints

_n = itertools.count()
RATE_HZ = 50


def recorded(seconds: float = 2.0, amp: float = 20.0) -> tuple[list[float], list[list[float]]]:
    """A smooth joint stream as jogging records it: J1 and J2 swing, 50 samples a second."""
    t = [round(i / RATE_HZ, 3) for i in range(int(seconds * RATE_HZ) + 1)]
    q = [
        [round(amp * math.sin(math.pi * ti / seconds), 3),
         round(0.5 * amp * (1 - math.cos(math.pi * ti / seconds)), 3), 10.0, 0.0, 5.0]
        for ti in t
    ]  # fmt: skip
    return t, q


@pytest.fixture
def arm(server):
    with program_client(server, "path-test") as client:
        client.set_speed(100)  # the override scales a path's speed too
        yield client


def _distance_to_path(q, path) -> float:
    return float(np.min(np.abs(np.asarray(path) - np.asarray(q)).max(axis=1)))


def test_a_path_replays_through_its_poses_at_the_asked_speed(arm, ws_factory, server):
    t, q = recorded()
    arm.move_joints([30.0, 0.0, 0.0, 0.0, 0.0])
    arm.wait_idle()
    with pytest.raises(PendantError) as err:  # not at the path's start
        arm.move_path(t, q)
    assert err.value.status == 409 and err.value.code == "not_at_start", err.value
    arm.move_joints(q[0])
    arm.wait_idle()
    watch = ws_factory(server, "path-watch")
    since = watch.mark()
    r = arm.move_path(t, q, speed_percent=200)
    assert r["speed_percent"] == 200 and r["duration"] == pytest.approx(t[-1] / 2, abs=0.01)
    watch.state(lambda s: s["mode"] == "moving", timeout=30, since=since, what="path start")
    rest = watch.mark()
    end = watch.state(lambda s: s["mode"] == "idle", timeout=30, since=rest, what="path end")
    frames = [s for s in watch.states(since) if s["time"] <= end["time"]]
    first = next(i for i, s in enumerate(frames) if s["mode"] == "moving")
    moving = frames[first:-1]
    # no stop between samples: from its first frame to its end, the arm is moving throughout
    assert moving and all(s["mode"] == "moving" for s in moving), [s["mode"] for s in frames]
    ran = moving[-1]["time"] - moving[0]["time"]
    assert ran == pytest.approx(t[-1] / 2, abs=0.25)
    for s in moving:  # every pose on the way is on the recorded path
        assert _distance_to_path(s["joints"], q) <= 1.5, s["joints"]
    wait_joints(arm, q[-1], tol=0.3)


def test_100_percent_is_the_recorded_speed_whatever_the_override(arm, ws_factory, server):
    """Issue 27 item 4: the override is not applied on top (the path was jogged at one)."""
    t, q = recorded(seconds=3.0, amp=15.0)
    arm.move_joints(q[0])
    arm.wait_idle()
    arm.set_speed(50)
    try:
        watch = ws_factory(server, "path-watch-100")
        since = watch.mark()
        r = arm.move_path(t, q, speed_percent=100)
        assert r["speed_percent"] == 100 and r["duration"] == pytest.approx(t[-1], rel=0.05), r
        start = watch.state(lambda s: s["mode"] == "moving", 30, since=since, what="start")
        end = watch.state(lambda s: s["mode"] == "idle", 30, since=watch.mark(), what="end")
        assert end["time"] - start["time"] == pytest.approx(t[-1], rel=0.05)
    finally:
        arm.set_speed(100)


def test_a_path_too_fast_for_the_servos_is_slowed_to_their_caps(arm):
    t, q = recorded(seconds=0.5, amp=40.0)  # J1 peaks at 250 deg/s recorded
    arm.move_joints(q[0])
    arm.wait_idle()
    r = arm.move_path(t, q, speed_percent=200)
    assert r["speed_percent"] < 50, r  # the base servo's 90 deg/s and 360 deg/s2 decide
    arm.wait_idle(timeout=30)
    pid = arm.create_program(f"fast-{next(_n)}", [{"type": "path", "t": t, "joints": q,
                                                   "speed_percent": 200}])["id"]  # fmt: skip
    plan = arm.timeline(pid)
    assert plan["complete"], plan["problems"]
    for j in plan["joints"]:
        assert j["peak_speed"] <= j["max_speed"] * 1.02, j


def test_the_path_step_runs_exports_and_scripts(arm):
    t, q = recorded(seconds=1.0)
    steps = [{"type": "path", "t": t, "joints": q, "speed_percent": 50}]
    pid = arm.create_program(f"path-{next(_n)}", steps)["id"]
    assert arm.program(pid)["steps"][0]["joints"][-1] == q[-1]
    arm.move_joints([-20.0, 0.0, 0.0, 0.0, 0.0])  # away from the start: the step goes there
    arm.wait_idle()
    arm.run_program(pid)
    assert arm.wait_program_done(timeout=60)["result"] == "done"
    wait_joints(arm, q[-1], tol=0.3)
    exported = [p for p in arm.export()["programs"] if p["name"].startswith("path-")]
    assert exported and exported[-1]["steps"][0]["type"] == "path"
    script = arm.script(pid)
    assert "arm.move_path(path_t, path_joints, speed_percent=50)" in script
    compile(script, "replay.py", "exec")


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda t, q: (t[::-1], q), "increases"),
        (lambda t, q: (t, q[:-1]), "samples"),
        (lambda t, q: (t, [*q[:-1], [500.0, 0, 0, 0, 0]]), "360"),
        (lambda t, q: (t, [*q[:-1], [170.0, 0, 0, 0, 0]]), "outside"),
    ],
)
def test_a_bad_path_is_refused_with_what_is_allowed(arm, change, says):
    t, q = change(*recorded(seconds=0.4))
    with pytest.raises(PendantError) as err:
        arm.create_program(f"bad-{next(_n)}", [{"type": "path", "t": t, "joints": q}])
    assert err.value.status == 422 and says in err.value.message, err.value.message
