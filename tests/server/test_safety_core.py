"""Each transition of the safety core that matters, in process (milliseconds each)."""

from __future__ import annotations

import numpy as np
import pytest

from app.link.protocol import Err
from app.server.safety_core import (
    AbortProgram,
    Announce,
    Clear,
    Deadman,
    Halt,
    Kind,
    Link,
    Mode,
    PersistLatch,
    PersistPose,
    PowerUp,
    Refuse,
    SendEstop,
    Setpoint,
    Ticket,
    refusal,
)
from tests.support.safety_core import Spec, make_core, path_to, ready, up


def kinds(actions) -> list[type]:
    return [type(a) for a in actions]


def code(actions) -> str | None:
    r = refusal(actions)
    return r.code if r else None


def start_move(core, now=0.0, q1=(30, 0, 0, 0, 0), **kw):
    assert core.begin(now, path_to(core, q1), kind=Kind.MOVE, client_id="a", **kw) == []


# --- power-up ---------------------------------------------------------------------------


def test_starts_unconfirmed_and_refuses_motion_until_the_link_is_up():
    core = make_core()
    assert core.mode is Mode.UNCONFIRMED and core.link is Link.DOWN
    assert code(core.check_motion()) == "link_down"
    assert code(core.confirm_begin()) == "link_down"


def test_link_up_needs_a_confirm_before_any_motion():
    core = make_core()
    acts = up(core)
    assert kinds(acts) == [Announce] and acts[0].event == "connected"
    assert core.mode is Mode.UNCONFIRMED
    assert code(core.check_motion()) == "not_confirmed"
    assert [type(a) for a in core.confirm_begin()] == [PowerUp]
    acts = core.confirm_done(1.0)
    assert core.mode is Mode.IDLE and core.confirmed and not core.eased
    assert kinds(acts) == [PersistPose]


def test_first_move_after_confirm_is_eased_then_full_speed():
    core = ready(ease_percent=20)
    assert core.percent(80) == 20
    start_move(core)
    assert core.percent(80) == 80
    refused = core.percent(0)  # a returned refusal, never an exception
    assert isinstance(refused, Refuse) and "outside 1..100" in refused.message
    assert refused.allowed == {"min": 1, "max": 100} and refused.status == 422


def test_a_confirm_whose_link_dropped_meanwhile_is_refused():
    core = make_core()
    up(core)
    core.confirm_begin()
    core.link_down("unplugged")
    up(core, 1.0)
    assert code(core.confirm_done(2.0)) == "link_down"
    assert not core.confirmed


def test_link_up_takes_the_powered_arms_pose_or_the_saved_one():
    core = make_core()
    core.link_up(0, arm_state="Idle", angles=(1, 2, 3, 4, 5, 40), saved=(np.zeros(5), 45.0))
    assert core.q.tolist() == [1, 2, 3, 4, 5] and core.gripper == 40
    core.link_down("x")
    core.link_up(0, arm_state="Limp", angles=(9, 9, 9, 9, 9, 9), saved=(np.ones(5), 30.0))
    assert core.q.tolist() == [1] * 5 and core.gripper == 30


# --- moves ------------------------------------------------------------------------------


def test_a_move_streams_setpoints_then_settles_on_the_arms_report():
    core = ready()
    start_move(core, 0.0)
    assert core.mode is Mode.MOVING
    sent = [core.tick(t) for t in np.arange(0.02, 0.6, 0.02)]
    assert all(kinds(a) in ([Setpoint], []) for a in sent)
    assert sum(1 for a in sent if a) >= 20
    assert core.motion is not None  # the final setpoint went, the arm has not said so
    core.status(0.7, "Idle", (30, 0, 0, 0, 0, 45))
    acts = core.tick(0.72)
    assert core.motion is None and core.mode is Mode.IDLE and kinds(acts) == [PersistPose]


def test_a_move_ends_after_the_settle_timeout_without_a_report():
    core = ready()
    start_move(core, 0.0)
    for t in np.arange(0.02, 0.6, 0.02):
        core.tick(t)
    core.tick(1.0)
    assert core.motion is not None
    core.tick(1.8)
    assert core.motion is None


def test_busy_while_moving_and_while_planning():
    core = ready()
    start_move(core)
    assert code(core.check_motion()) == "busy"
    assert core.check_motion(idle_only=False) == []
    core.stop()
    core.halt_done()
    ticket = core.plan_begin()
    assert isinstance(ticket, Ticket)
    assert code(core.check_motion()) == "busy"
    core.plan_end()
    assert core.check_motion() == []


def test_a_plan_made_before_a_stop_never_runs():
    core = ready()
    ticket = core.plan_begin()
    core.stop()
    core.plan_end()
    assert core.stale(ticket)
    path = path_to(core, (10, 0, 0, 0, 0))
    assert code(core.begin(0, path, kind=Kind.MOVE, client_id="a", ticket=ticket)) == "stopped"


def test_a_plan_from_a_pose_the_arm_left_is_refused():
    core = ready()
    ticket = core.plan_begin()
    core.plan_end()
    core.status(0.1, "Idle", (3, 0, 0, 0, 0, 45))  # at rest: the report is the pose
    path = path_to(core, (10, 0, 0, 0, 0))
    assert code(core.begin(0, path, kind=Kind.MOVE, client_id="a", ticket=ticket)) == "busy"


def test_a_setpoint_outside_the_limits_is_never_sent():
    core = ready()
    assert core.begin(0, path_to(core, (200, 0, 0, 0, 0), 0.1), kind=Kind.MOVE, client_id="a") == []
    acts = core.tick(0.2)
    assert kinds(acts) == [Halt] and acts[0].fire_and_forget
    assert core.motion is None and "refused before sending" in core.message


def test_lowering_the_override_slows_a_running_move():
    fast, slow = ready(), ready()
    for core in (fast, slow):
        start_move(core, 0.0)
    slow.set_speed(10)
    for t in np.arange(0.02, 0.3, 0.02):
        fast.tick(t)
        slow.tick(t)
    assert slow.motion.tau < 0.7 * fast.motion.tau


def test_a_step_jog_shows_as_jogging():
    core = ready()
    core.begin(0, path_to(core, (5, 0, 0, 0, 0)), kind=Kind.STEP, client_id="a")
    assert core.mode is Mode.JOGGING


# --- jog and deadman --------------------------------------------------------------------


def test_jog_start_streams_at_once_and_arms_the_deadman():
    core = ready(deadman_s=0.5)
    acts = core.jog_start(1.0, 100.0, Spec(0, 1), "a")
    assert kinds(acts) == [Deadman, Setpoint] and acts[0].due == pytest.approx(1.5)
    assert core.mode is Mode.JOGGING


def test_the_deadman_halts_at_its_time_and_a_heartbeat_moves_it():
    core = ready(deadman_s=0.5)
    jog = core.jog_start(1.0, 100.0, Spec(0, 1), "a")[0].jog
    assert core.heartbeat(1.3, 100.3, "a")
    assert not core.heartbeat(1.3, 100.3, "someone else")
    rearm = core.deadman(1.5, jog)
    assert kinds(rearm) == [Deadman] and rearm[0].due == pytest.approx(1.8)
    acts = core.deadman(1.8, jog)
    assert kinds(acts) == [Halt, Announce] and acts[1].event == "deadman"
    assert acts[1].extra["silent_ms"] == pytest.approx(500, abs=1) and acts[1].stamp_halt
    assert core.motion is None and core.halting
    assert core.mode is Mode.JOGGING  # until the arm has stopped
    assert core.deadman(1.9, jog) == []  # a stale timer does nothing
    core.halt_done()
    assert not core.halting and core.mode is Mode.IDLE


def test_a_heartbeat_changes_a_jogs_speed_without_a_new_start():
    """A gamepad stick pushed further: the heartbeat's scale applies from the next setpoint
    (same jog, same deadman), clamped to 0..1; another client's scale changes nothing."""
    core = ready(deadman_s=5.0)
    number = core.jog_start(0.0, 100.0, Spec(0, 1, scale=0.25), "a")[0].jog
    jog = core.motion
    assert jog is not None and jog.number == number
    assert core.heartbeat(0.1, 100.1, "a", scale=1.0)
    assert core.motion is jog and jog.spec.scale == 1.0
    assert not core.heartbeat(0.1, 100.1, "b", scale=0.1) and jog.spec.scale == 1.0
    assert core.heartbeat(0.2, 100.2, "a", scale=7.0) and jog.spec.scale == 1.0
    assert core.heartbeat(0.3, 100.3, "a") and jog.spec.scale == 1.0  # no scale: kept


def test_a_tick_past_the_deadman_halts_too():
    core = ready(deadman_s=0.5)
    core.jog_start(0.0, 0.0, Spec(0, 1), "a")
    assert kinds(core.tick(0.4)) == [Setpoint]
    assert kinds(core.tick(0.51)) == [Halt, Announce]


def test_a_jog_holds_at_the_limit_and_says_why():
    core = ready()
    core.q[0] = 99.9
    acts = core.jog_start(0.0, 0.0, Spec(0, 1), "a")
    assert kinds(acts) == [Deadman, Setpoint, Halt] and acts[1].q[0] == 100.0
    assert "reached its limit" in core.message and core.motion is None


def test_jog_stop_client_gone_and_takeover_end_the_jog():
    for end in (
        lambda c: c.jog_stop(),
        lambda c: c.client_gone("a"),
        lambda c: c.control_taken("b"),
    ):
        core = ready()
        core.jog_start(0.0, 0.0, Spec(0, 1), "a")
        assert kinds(end(core)) == [Halt] and core.motion is None
    core = ready()
    core.jog_start(0.0, 0.0, Spec(0, 1), "a")
    assert core.client_gone("b") == [] and core.control_taken("a") == []


# --- E-stop and reset -------------------------------------------------------------------


def test_estop_writes_the_byte_first_then_latches_and_aborts_the_program():
    core = ready()
    start_move(core)
    acts = core.estop(0.1, "Ann")
    assert kinds(acts) == [SendEstop, AbortProgram, Announce, PersistLatch, PersistPose]
    assert "by Ann" in acts[2].message
    assert core.mode is Mode.STOPPED and core.motion is None
    assert core.tick(0.2) == []
    assert code(core.check_motion()) == "estop_latched"
    assert code(core.confirm_begin()) == "estop_latched"
    assert kinds(core.estop(0.3)) == [SendEstop]  # pressed again: no new event


def test_estop_while_the_link_is_down_latches_and_is_sent_on_reconnect():
    core = ready()
    core.link_down("gone")
    assert kinds(core.estop(1.0)) == [AbortProgram, Announce, PersistLatch]
    acts = up(core, 2.0, arm_state="Idle")
    assert kinds(acts) == [SendEstop, Announce] and core.estop_latched
    assert core.mode is Mode.STOPPED
    acts = up(core, 3.0, arm_state="Stop")  # the arm is latched itself: no second '!'
    assert kinds(acts) == [Announce]


def test_reset_clears_the_latch_unless_estop_was_pressed_meanwhile():
    core = ready()
    core.estop(0.0)
    assert [type(a) for a in core.reset_begin()] == [Clear]
    core.estop(0.1)
    acts = core.reset_done(0.2)
    assert kinds(acts) == [SendEstop, Refuse] and acts[1].code == "estop_latched"
    assert core.estop_latched
    assert [type(a) for a in core.reset_begin()] == [Clear]
    assert core.reset_done(0.3) == [PersistLatch(False)]
    assert not core.estop_latched and core.mode is Mode.IDLE


def test_reset_needs_the_link_and_a_reconnect_in_between_clears_nothing():
    core = ready()
    core.estop(0.0)
    core.link_down("x")
    assert code(core.reset_begin()) == "link_down"
    up(core, 1.0, arm_state="Stop")
    assert [type(a) for a in core.reset_begin()] == [Clear]
    core.link_down("y")
    up(core, 2.0, arm_state="Stop")
    assert code(core.reset_done(3.0)) == "link_down" and core.estop_latched


def test_a_missed_estop_is_repeated_at_most_every_200_ms_and_not_while_clearing():
    core = ready()
    core.estop(0.0)
    assert core.status(0.1, "Idle", (0, 0, 0, 0, 0, 45)) == []
    assert kinds(core.status(0.25, "Idle", (0, 0, 0, 0, 0, 45))) == [SendEstop]
    core.reset_begin()
    assert core.status(0.6, "Idle", (0, 0, 0, 0, 0, 45)) == []


def test_the_arm_reporting_stop_latches_the_server():
    core = ready()
    start_move(core)
    acts = core.status(0.1, "Stop", (0, 0, 0, 0, 0, 45))
    assert kinds(acts) == [AbortProgram, Announce, PersistLatch] and core.mode is Mode.STOPPED


def test_arm_refusals_of_streamed_setpoints():
    core = ready()
    start_move(core)
    assert kinds(core.command_failed(Err.STOPPED)) == [AbortProgram, Announce, PersistLatch]
    assert core.estop_latched and core.command_failed(Err.STOPPED) == []
    core = ready()
    start_move(core)
    core.command_failed(Err.NOT_POWERED)
    assert core.mode is Mode.UNCONFIRMED and core.motion is None
    core = ready()
    start_move(core)
    core.command_failed(Err.LIMIT, "j1")
    assert core.mode is Mode.IDLE and core.resync and "error:4" in core.message


def test_a_limp_arm_after_the_confirm_grace_needs_a_new_confirm():
    core = ready()
    core.status(0.5, "Limp", (0, 0, 0, 0, 0, 45))  # the P may still be on its way
    assert core.confirmed
    core.status(1.5, "Limp", (0, 0, 0, 0, 0, 45))
    assert not core.confirmed and core.mode is Mode.UNCONFIRMED


# --- link -------------------------------------------------------------------------------


def test_link_loss_drops_motion_aborts_the_program_and_saves_the_pose():
    core = ready()
    core.program_begin()
    core.begin(0, path_to(core, (20, 0, 0, 0, 0)), kind=Kind.MOVE, client_id="a", program=True)
    acts = core.link_down("unplugged")
    assert kinds(acts) == [AbortProgram, PersistPose, Announce]
    assert "motion dropped" in core.message
    assert core.mode is Mode.FAULT and core.motion is None and not core.confirmed
    assert core.link_down("again") == []
    up(core, 1.0)
    assert core.mode is Mode.UNCONFIRMED and core.tick(1.1) == []


def test_a_restart_of_the_arm_is_announced_on_reconnect():
    core = make_core()
    acts = core.link_up(
        0,
        arm_state="Limp",
        angles=None,
        saved=(np.zeros(5), 45.0),
        restart_cause="watchdog",
        restart_words="the arm restarted",
    )
    assert [a.event for a in acts] == ["connected", "arm_restarted"]
    assert acts[1].extra == {"cause": "watchdog"}


# --- the program ------------------------------------------------------------------------


def test_no_manual_motion_while_a_program_runs():
    core = ready()
    assert core.program_begin() == []
    refused = refusal(core.check_motion(what="jogging"))
    assert refused.code == "busy" and "program" in refused.message and "jogging" in refused.message
    assert code(core.jog_start(0, 0, Spec(0, 1), "a")) == "busy"
    assert code(core.check_motion(idle_only=False)) == "busy"  # the gripper too
    assert core.check_motion(program=True) == []
    core.program_end()
    assert core.check_motion() == []
    assert code(core.check_motion(program=True)) == "stopped"


def test_a_program_does_not_start_beside_manual_motion_latched_or_unconfirmed():
    core = ready()
    start_move(core)
    assert code(core.program_begin()) == "busy"
    core.estop(0.1)
    assert code(core.program_begin()) == "estop_latched"
    core = make_core()
    up(core)
    assert code(core.program_begin()) == "not_confirmed"
    assert not core.program_active


def test_a_latch_kept_from_before_a_restart_holds_until_a_reset():
    core = make_core(latched="E-stop by Ann: latched, reset to continue")
    assert core.estop_latched and core.mode is Mode.STOPPED
    assert "by Ann" in core.message and "restart" in core.message
    acts = up(core, 1.0, arm_state="Idle")  # a fresh board: it gets its '!' first
    assert kinds(acts)[0] is SendEstop and core.estop_latched
    assert code(core.confirm_begin()) == "estop_latched"
    assert [type(a) for a in core.reset_begin()] == [Clear]
    assert core.reset_done(2.0) == [PersistLatch(False)] and not core.estop_latched
