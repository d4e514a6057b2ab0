"""Keep-out zones where motion is decided, in process through the real parts: the shipped
robot's model, ``zones.Guard``, ``motion.jog_increment``, the safety core, the planners.

A jog holds at the boundary and says so; a setpoint that enters is never sent; a joint move,
a straight line and a target by position are refused naming the zone and the part; an arm
powered up inside a zone may move out of it, never further in."""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest

from app.server import motion, moves
from app.server.errors import Refusal
from app.server.motion import JogCaps, JogSpec, PlanError
from app.server.safety_core import Config, Halt, Kind, SafetyCore, Setpoint
from app.server.settings import Settings
from app.server.zones import Guard, joint_samples
from kinematics import default_robot
from kinematics import keepout as k
from tests.support.safety_core import LinePath

ROBOT = default_robot()
HOME = np.zeros(5)
TABLE_Z = 40.0
FIXTURE = k.Box("fixture", (190.0, 100.0, 140.0), (250.0, 160.0, 170.0))
ZONES = k.Zones(table_z=TABLE_Z, boxes=(FIXTURE,))
GUARD = Guard(ROBOT, ZONES)
SIDE = np.array([30.0, 0.0, 0.0, 0.0, 0.0])  # the arm turned towards the fixture, above it
DEEP = np.array([0.0, -50.0, -30.0, 0.0, 0.0])  # the wrist well below the table
LOW = k.KeepOut(ROBOT.chain, k.Zones(table_z=1e4))  # every part "hits": depth gives its low z


def lowest_z(q) -> float:
    return 1e4 - max(h.depth_mm for h in LOW.hits(list(map(float, q))))


def ready_core(q=HOME, guard: Guard = GUARD) -> SafetyCore:
    caps = JogCaps()
    core = SafetyCore(
        Config(),
        q=q,
        gripper=45.0,
        jog_step=lambda q, spec, dt, pct, ramp: motion.jog_increment(
            ROBOT, q, spec, dt, pct, caps, ramp
        ),
        limits=partial(motion.limit_violations, ROBOT),
        keepout=guard.reason,
        keepout_hold=guard.hold,
    )
    core.control("a")  # client "a" holds control
    angles = (*map(float, q), 45.0)
    core.link_up(0.0, arm_state="Idle", angles=angles, saved=(np.asarray(q, float), 45.0))
    core.confirm_begin()
    core.confirm_done(0.0)
    return core


def jog_until_it_holds(core: SafetyCore, spec: JogSpec, seconds: float = 10.0):
    """Tick a hold-to-jog at 50 Hz with heartbeats; the setpoints sent and the halt."""
    sent = []
    acts = core.jog_start(0.0, 0.0, spec, "a")
    now = 0.0
    while now < seconds:
        sent += [a.q for a in acts if isinstance(a, Setpoint)]
        if any(isinstance(a, Halt) for a in acts):
            return sent
        now += 0.02
        core.heartbeat(now, now, "a")
        acts = core.tick(now)
    raise AssertionError(f"the jog did not hold within {seconds} s; at {core.q}")


@pytest.mark.parametrize(
    "spec",
    [JogSpec("joint", 2, -1), JogSpec("cartesian", "z", -1)],
    ids=["joint 2 down", "tcp down"],
)
def test_a_jog_holds_at_the_table_and_says_so(spec):
    core = ready_core()
    sent = jog_until_it_holds(core, spec)
    assert len(sent) > 20  # it jogged a while first
    assert all(GUARD.hits(q) == [] for q in sent), "a setpoint inside the table was sent"
    assert core.message.startswith("jog held: keep-out zone: the ")
    assert "would go below the table (no part below z = 40 mm" in core.message
    assert core.motion is None and core.halting
    # held at the boundary, not a tick before it: the lowest part within 0.3 mm of the table
    assert TABLE_Z <= lowest_z(sent[-1]) < TABLE_Z + 0.3


def test_a_jog_into_the_fixture_holds_at_it():
    core = ready_core(SIDE)
    sent = jog_until_it_holds(core, JogSpec("cartesian", "z", -1))
    assert "would enter the keep-out box 'fixture'" in core.message
    assert all(GUARD.hits(q) == [] for q in sent)


def test_an_arm_powered_up_in_a_zone_may_leave_it_but_not_go_deeper():
    core = ready_core(DEEP)
    assert GUARD.hits(DEEP)  # powered up with the wrist below the table
    jog_until_it_holds(core, JogSpec("joint", 2, -1))  # further down: held at once
    assert "below the table" in core.message
    assert np.allclose(core.q, DEEP, atol=1e-6)
    core.halt_done()
    up = core.jog_start(10.0, 10.0, JogSpec("joint", 2, 1), "a")  # up: allowed
    assert [a for a in up if isinstance(a, Setpoint)] and core.jogging
    for i in range(1, 50):
        core.heartbeat(10 + i * 0.02, 0, "a")
        core.tick(10 + i * 0.02)
    assert core.jogging and core.q[1] > DEEP[1] + 1.0


def test_a_path_setpoint_that_enters_is_never_sent():
    """The core's last guard: a trajectory (planned without the check) halts before its
    first setpoint inside a zone, saying why."""
    core = ready_core()
    path = LinePath(HOME.copy(), DEEP.copy(), 1.0)
    assert core.begin(0.0, path, kind=Kind.MOVE, client_id="a") == []
    sent, now, acts = [], 0.0, []
    while core.motion is not None and now < 3:
        now += 0.02
        acts = core.tick(now)
        sent += [a.q for a in acts if isinstance(a, Setpoint)]
    assert sent and all(GUARD.hits(q) == [] for q in sent)
    assert any(isinstance(a, Halt) and a.fire_and_forget for a in acts)
    assert core.message.startswith("setpoint refused before sending: keep-out zone: the ")


def test_a_joint_move_into_the_table_is_refused_naming_zone_and_part():
    with pytest.raises(Refusal) as err:
        moves.check_joint_path(GUARD, HOME, DEEP)
    r = err.value
    assert r.status == 422 and r.code == "keepout"
    assert r.message.startswith("the move would enter a keep-out zone on the way, at joints [")
    assert r.allowed["zone"] == "table" and r.allowed["part"] in r.message
    assert r.allowed["zones"]["table"] == {"z_min": TABLE_Z}
    moves.check_joint_path(GUARD, HOME, SIDE)  # clear: no refusal


def test_a_straight_line_through_the_fixture_is_refused_though_its_end_is_clear():
    p = ROBOT.position(SIDE)
    below = [p[0], p[1], 90.0]  # under the fixture, a clear pose
    (q_end,) = ROBOT.ik(np.array(below), pitch=0.0, q_near=SIDE)[:1]
    assert GUARD.hits(q_end) == []
    plan = moves.linear_move(ROBOT, Settings(), below, 0.0, 50.0, GUARD)
    with pytest.raises(PlanError) as err:
        motion.run_plan(plan(SIDE))
    e = err.value
    assert e.code == "keepout" and e.allowed["zone"] == "fixture" and e.allowed["where"] == "line"
    assert e.message.startswith("the straight line enters a keep-out zone at s=0.")
    assert "would enter the keep-out box 'fixture'" in e.message
    # the same line without zones plans fine: it is the fixture that refuses it
    free = moves.linear_move(ROBOT, Settings(), below, 0.0, 50.0, Guard(ROBOT, k.Zones(None)))
    assert motion.run_plan(free(SIDE)) is not None


def test_a_position_target_takes_a_clear_solution_or_is_refused():
    below_table = ROBOT.position(DEEP)
    with pytest.raises(Refusal) as err:
        moves.position_joints(ROBOT, below_table, None, HOME, GUARD)
    assert err.value.code == "keepout" and err.value.status == 422
    assert "would put the arm in a keep-out zone" in err.value.message
    q = moves.position_joints(ROBOT, ROBOT.position(SIDE), None, HOME, GUARD)
    assert GUARD.hits(q) == []


def test_joint_samples_step_at_most_half_a_degree_and_end_on_the_target():
    s = joint_samples(HOME, DEEP)
    assert np.allclose(s[-1], DEEP)
    steps = np.abs(np.diff(np.vstack([HOME, s]), axis=0)).max(axis=1)
    assert steps.max() <= 0.5 + 1e-9


def test_marks_flag_every_sample_inside_until_the_path_leaves():
    path = np.vstack([joint_samples(HOME, DEEP), joint_samples(DEEP, HOME)])
    marks = GUARD.marks(path, HOME)
    inside = [GUARD.hits(q) != [] for q in path]
    assert [m is not None for m in marks] == inside
