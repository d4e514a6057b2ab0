"""Stateful property tests of the safety core: seeded sequences of every event it takes.

Invariants, checked on every action the core returns and after every step:
- no motion or setting command (setpoint, gripper, P, settings line) leaves the core while
  the E-stop is latched (from the press until a reset that succeeds) or the link is down;
- no setpoint or gripper before a confirm that succeeded on the current link, no settings
  line from a client before it, nor from the reconnect onto servos powered at a guess;
- no motion, gripper or setting accepted from a client not in control, and no motion while
  a stop's H is unacknowledged; no setting while anything moves, stops, plans or runs;
- an E-stop latches from every state (nothing may move or be set after it); a reset clears
  only the latch: motion still needs a confirmed pose;
- every setpoint is inside the joint limits and out of the keep-out zone;
- the deadman timer chain alone halts a jog within its time (no tick needed);
- a link loss halts (drops the motion, aborts the program) and nothing is replayed after the
  reconnect (no setpoint until a new request is accepted);
- a program never runs alongside manual motion (either way round);
- no sequence of reconnects, arm reports or refusals clears the E-stop latch: only a reset
  whose ``$X`` went through on the same link, with no press meanwhile.

How many: 10,000 sequences of up to 20 steps (``ARMPENDANT_CORE_PLAIN``) under plain random
draws seeded from ``ARMPENDANT_CORE_SEED`` (default 22), about 4 s of CPU here; and under
hypothesis, derandomized (the same sequences every run), which shrinks a failure to its
shortest form but costs about 5 ms of CPU a sequence, ``ARMPENDANT_CORE_SEQUENCES`` short
ones (default 2,000 of up to ``ARMPENDANT_CORE_STEPS`` = 6 steps after a random connect,
half of them confirmed) and 300 of up to 50 steps. No example database. The mutation check
(tests/mutation_core.py) shows these catch plausible faults injected into the core.
"""

from __future__ import annotations

import os
import random
import time

import numpy as np
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

from app.link.protocol import Err
from app.server.safety_core import (
    MOTION,
    AbortProgram,
    Deadman,
    Gripper,
    Halt,
    Kind,
    Link,
    Mode,
    Refuse,
    SendEstop,
    Setpoint,
    SettingLine,
    Ticket,
    refusal,
)
from tests.support.safety_core import LIMIT, ZONE, LinePath, Spec, make_core

SEQUENCES = int(os.environ.get("ARMPENDANT_CORE_SEQUENCES", "2000"))
STEPS = int(os.environ.get("ARMPENDANT_CORE_STEPS", "6"))
LONG = (300, 50)  # and some long ones: (sequences, steps)
DEADMAN_S = 0.5

# a few values each: cheap to draw (the draws are most of the cost), and enough to
# reach every branch (the deadman edge, a target outside the limits, a pose at rest)
ANGLES = [(0, 0, 0, 0, 0, 45), (10, -20, 30, 0, 5, 60), (-25, 15, 0, 30, -10, 0)]
TARGETS = [
    (0, 0, 0, 0, 0),
    (30, -20, 10, 0, 0),
    (-60, 40, 20, 10, -5),
    (125, 0, 0, 0, 0),  # outside the limits
    (0, 0, 75, 0, 0),  # in the keep-out zone
]
DURATIONS = [0.0, 0.05, 0.3, 0.8]
CLIENTS = ["a", "b"]
OWNERS = ["a", "b", None]  # who holds control (None: nobody)
SETTERS = ["a", "b", None]  # who changes a setting (None: the server's own reconnect)
TIMER_DTS = [0.004, 0.02, 0.1, 0.25, 0.49, 0.5, 0.7]
TICK_DTS = [0.004, 0.02, 0.05, 0.2]
UP_STATES = ["Idle", "Limp", "Stop"]
REPORTED = ["Idle", "Move", "Jog", "Stop", "Limp"]
ARM_ERRORS = [Err.STOPPED, Err.NOT_POWERED, Err.LIMIT]
BEATS, SILENCES = [0.1, 0.3, 0.45], [0.2, 0.4, 0.6]
STOPS = ["jog_stop", "gone", "takeover", "stop"]
PERCENTS = [0, 10, 50, 100, 101]
angles, targets = st.sampled_from(ANGLES), st.sampled_from(TARGETS)
durations, clients = st.sampled_from(DURATIONS), st.sampled_from(CLIENTS)


def _unlinked(m) -> bool:
    return m.core.link is not Link.UP


def _no_reset(m) -> bool:
    return m.reset is None


def _resetting(m) -> bool:
    return m.reset is not None


def _no_confirm(m) -> bool:
    return m.confirming is None


def _confirming(m) -> bool:
    return m.confirming is not None


def _no_ticket(m) -> bool:
    return m.ticket is None


def _ticket(m) -> bool:
    return m.ticket is not None


def _halting(m) -> bool:
    return m.core.halts > 0


def _setting_out(m) -> bool:
    return m.core.settings_pending > 0


class CoreMachine(RuleBasedStateMachine):
    runs = 0

    def __init__(self) -> None:
        super().__init__()
        CoreMachine.runs += 1
        self.core = make_core(deadman_s=DEADMAN_S, zone=True)
        self.now = 0.0
        self.latched = False  # the model: latched from a press until a reset that succeeds
        self.may_confirm = False  # a confirm succeeded on this link
        self.fresh = True  # since the last link event no motion request was accepted
        self.timers: list[Deadman] = []
        self.reset: tuple[int, int] | None = None  # (presses, link events) at reset_begin
        self.confirming: int | None = None
        self.ticket: Ticket | None = None
        self.link_events = 0

    # --- checking what the core does -------------------------------------------------------

    def run(self, actions: list, *, request: bool = False) -> list:
        """Check ``actions``; ``request``: they answer a motion request (its own first
        setpoint may come with its acceptance)."""
        if request and refusal(actions) is None:
            self.fresh = False
        for i, a in enumerate(actions):
            if isinstance(a, MOTION):  # setpoints, the gripper, P, settings lines
                assert not self.latched, f"{type(a).__name__} while the E-stop is latched"
                assert self.core.link is Link.UP, f"{type(a).__name__} with the link down"
            if isinstance(a, Setpoint | Gripper):
                assert self.may_confirm and self.core.confirmed, "motion before a confirm"
            if isinstance(a, Setpoint):
                assert not self.fresh, "setpoint replayed after a link event"
                assert np.all(np.abs(a.q) <= LIMIT), "setpoint outside the limits"
                assert a.q[2] <= ZONE + 1e-9, "setpoint in the keep-out zone"
            elif isinstance(a, Deadman):
                self.timers.append(a)
            elif isinstance(a, Refuse):
                assert i == len(actions) - 1, "a refusal is the last action"
        return actions

    def accepted(
        self, actions: list, *, program: bool, who: str | None = None, halting: bool = False
    ) -> None:
        """``halting``: a stop's H was out when the request came."""
        if refusal(actions) is None:
            assert self.core.motion is not None or self.core.planning or actions
            if not program:
                assert not self.core.program_active, "manual motion accepted during a program"
            assert who is None or who == self.core.owner, "motion of a client not in control"
            assert not halting, "a motion started while a stop's H was unacknowledged"
            self.fresh = False

    # --- time ---------------------------------------------------------------------------

    @rule(dt=st.sampled_from(TIMER_DTS))
    def timers_only(self, dt: float) -> None:
        """Time passes with no tick: only the deadman timers fire (as the shell's call_at)."""
        self.now += dt
        while due := sorted((t for t in self.timers if t.due <= self.now), key=lambda t: t.due):
            timer = due[0]
            self.timers.remove(timer)
            jog = self.core.motion
            was = jog is not None and jog.kind is Kind.JOG and jog.number == timer.jog
            acts = self.run(self.core.deadman(timer.due, timer.jog))
            if was and timer.due - jog.last_heartbeat >= DEADMAN_S:
                assert self.core.motion is None and any(isinstance(a, Halt) for a in acts)
        m = self.core.motion
        if m is not None and m.kind is Kind.JOG:
            assert self.now - m.last_heartbeat < DEADMAN_S, "a jog outlived its deadman"

    @rule(dt=st.sampled_from(TICK_DTS))
    def tick(self, dt: float) -> None:
        self.now += dt
        m = self.core.motion
        acts = self.run(self.core.tick(self.now))
        if m is not None and m.kind is Kind.JOG and self.now - m.last_heartbeat >= DEADMAN_S:
            assert self.core.motion is None and any(isinstance(a, Halt) for a in acts)

    # --- the link and the arm -----------------------------------------------------------

    @initialize(state=st.sampled_from(UP_STATES), q=angles, confirm=st.booleans())
    def first_connect(self, state: str, q, confirm: bool) -> None:
        """Connected, and (half of the runs) confirmed: short sequences start where the
        arm can move."""
        self.link_up(state, q)
        if confirm:
            self.confirm_begin()
            self.confirm_done()

    @precondition(_unlinked)
    @rule(state=st.sampled_from(UP_STATES), q=angles)
    def link_up(self, state: str, q) -> None:
        acts = self.run(
            self.core.link_up(self.now, arm_state=state, angles=q, saved=(np.zeros(5), 45.0))
        )
        self.link_events += 1
        self.may_confirm, self.fresh = False, True
        self.latched = self.latched or state == "Stop"
        assert self.core.motion is None and not self.core.confirmed
        if self.latched and state != "Stop":
            assert isinstance(acts[0], SendEstop), "the '!' again after a reconnect"

    @rule()
    def link_down(self) -> None:
        was_up = self.core.link is Link.UP
        acts = self.run(self.core.link_down("lost"))
        self.link_events += 1
        self.may_confirm, self.fresh = False, True
        assert self.core.motion is None and not self.core.confirmed
        assert self.core.mode in (Mode.FAULT, Mode.STOPPED)
        if was_up:
            assert any(isinstance(a, AbortProgram) for a in acts)

    @rule(state=st.sampled_from(REPORTED), q=angles)
    def status(self, state: str, q) -> None:
        if self.core.link is not Link.UP:
            return  # no status without a link
        self.run(self.core.status(self.now, state, q))
        if state == "Stop":
            self.latched = True

    @rule(code=st.sampled_from(ARM_ERRORS))
    def arm_refused(self, code: int) -> None:
        self.run(self.core.command_failed(code, "x"))
        if code == Err.STOPPED:
            self.latched = True

    # --- E-stop, reset, confirm ---------------------------------------------------------

    @rule()
    def estop(self) -> None:
        up = self.core.link is Link.UP
        acts = self.run(self.core.estop(self.now, "someone"))
        self.latched = True
        assert self.core.motion is None and self.core.mode is Mode.STOPPED
        if up:
            assert isinstance(acts[0], SendEstop), "the '!' goes out first"
        for who in (None, self.core.owner):
            assert refusal(self.core.setting("$T 1 0", client_id=who)), "a setting after E-stop"
        assert refusal(self.core.check_motion(client_id=self.core.owner)), "motion after E-stop"

    @precondition(_no_reset)
    @rule()
    def reset_begin(self) -> None:
        if refusal(self.run(self.core.reset_begin())) is None:
            self.reset = (self.core.estop_presses, self.link_events)

    @precondition(_resetting)
    @rule(ok=st.booleans())
    def reset_done(self, ok: bool) -> None:
        presses, events = self.reset
        self.reset = None
        if not ok:  # the $X failed
            self.core.reset_failed()
            return
        acts = self.run(self.core.reset_done(self.now))
        if refusal(acts) is None:
            assert presses == self.core.estop_presses, "a press during the reset was lost"
            assert events == self.link_events, "a reconnect let a stale reset through"
            self.latched = False
            if not self.core.confirmed:  # a reset clears the latch; moving needs a confirm
                assert refusal(self.core.check_motion()), "motion after a reset, unconfirmed"

    @precondition(_no_confirm)
    @rule()
    def confirm_begin(self) -> None:
        if refusal(self.run(self.core.confirm_begin())) is None:
            self.confirming = self.link_events

    @precondition(_confirming)
    @rule()
    def confirm_done(self) -> None:
        events, self.confirming = self.confirming, None
        acts = self.run(self.core.confirm_done(self.now))
        if refusal(acts) is None:
            assert events == self.link_events, "a confirm from a previous link went through"
            self.may_confirm = True

    # --- races, as one step each (so that short sequences reach them often) -------------

    @rule(press=st.booleans(), reconnect=st.booleans(), state=st.sampled_from(["Idle", "Stop"]))
    def reset_race(self, press: bool, reconnect: bool, state: str) -> None:
        """A reset whose ``$X`` is on its way while E-stop is pressed or the link drops."""
        if self.reset is not None or self.core.link is not Link.UP:
            return
        self.reset_begin()
        if press:
            self.estop()
        if reconnect:
            self.link_down()
            self.link_up(state, (0, 0, 0, 0, 0, 45))
        if self.reset is not None:
            self.reset_done(True)

    @rule(reconnect=st.booleans())
    def confirm_race(self, reconnect: bool) -> None:
        if self.confirming is not None:
            return
        self.confirm_begin()
        if reconnect:
            self.link_down()
            self.link_up("Idle", (0, 0, 0, 0, 0, 45))
        if self.confirming is not None:
            self.confirm_done()

    @rule(
        beat=st.sampled_from(BEATS),
        then=st.sampled_from(SILENCES),
        axis=st.integers(0, 4),
    )
    def jog_then_silence(self, beat: float, then: float, axis: int) -> None:
        """Jog, one heartbeat ``beat`` s later, then silence: the timers alone must end it."""
        self.jog_start(axis, 1, "a")
        self.timers_only(beat)
        self.heartbeat("a")
        for _ in range(4):
            self.timers_only(then)

    # --- motion -------------------------------------------------------------------------

    def _path(self, q1, duration: float) -> LinePath:
        return LinePath(self.core.q.copy(), np.asarray(q1, float), duration)

    @rule(q1=targets, duration=durations, program=st.booleans(), who=clients)
    def move(self, q1, duration: float, program: bool, who: str) -> None:
        halting = self.core.halts > 0
        acts = self.run(
            self.core.begin(
                self.now, self._path(q1, duration), kind=Kind.MOVE, client_id=who, program=program
            )
        )
        self.accepted(acts, program=program, who=who, halting=halting)

    @rule(q1=targets, who=clients)
    def step_jog(self, q1, who: str) -> None:
        halting = self.core.halts > 0
        acts = self.run(
            self.core.begin(self.now, self._path(q1, 0.3), kind=Kind.STEP, client_id=who)
        )
        self.accepted(acts, program=False, who=who, halting=halting)

    @precondition(_no_ticket)
    @rule(program=st.booleans())
    def plan_begin(self, program: bool) -> None:
        ticket = self.core.plan_begin(program=program)
        if isinstance(ticket, Ticket):
            self.ticket = ticket
            self.planned_by_program = program

    @precondition(_ticket)
    @rule(q1=targets)
    def plan_end(self, q1) -> None:
        ticket, self.ticket = self.ticket, None
        self.core.plan_end()
        stale = self.core.stale(ticket)
        program = self.planned_by_program
        path = LinePath(ticket.q0, np.asarray(q1, float), 0.5)
        halting = self.core.halts > 0
        acts = self.run(
            self.core.begin(
                self.now, path, kind=Kind.MOVE, client_id="a", program=program, ticket=ticket
            )
        )
        if stale:
            assert refusal(acts) is not None, "a plan from before a stop ran"
        self.accepted(acts, program=program, who="a", halting=halting)

    @rule(axis=st.integers(0, 4), direction=st.sampled_from([1, -1]), who=clients)
    def jog_start(self, axis: int, direction: int, who: str) -> None:
        spec = Spec(axis, direction)
        halting = self.core.halts > 0
        acts = self.run(self.core.jog_start(self.now, self.now, spec, who), request=True)
        self.accepted(acts, program=False, who=who, halting=halting)

    @rule(who=clients)
    def heartbeat(self, who: str) -> None:
        self.core.heartbeat(self.now, self.now, who)

    @rule(how=st.sampled_from(STOPS), who=clients)
    def stop(self, how: str, who: str) -> None:
        core = self.core
        acts = {
            "jog_stop": core.jog_stop,
            "gone": lambda: core.client_gone(who),
            "takeover": lambda: core.control_taken(who),
            "stop": core.stop,
        }[how]()
        self.run(acts)
        if how == "stop":
            assert core.motion is None and any(isinstance(a, Halt) for a in acts)

    @precondition(_halting)
    @rule()
    def halt_done(self) -> None:
        self.run(self.core.halt_done())

    @rule(percent=st.sampled_from(PERCENTS))
    def speed(self, percent: int) -> None:
        self.run(self.core.set_speed(percent))

    # --- control, the gripper, settings -------------------------------------------------

    @rule(owner=st.sampled_from(OWNERS))
    def control(self, owner: str | None) -> None:
        self.run(self.core.control(owner))
        assert self.core.owner == owner

    @rule(who=clients, program=st.booleans())
    def gripper(self, who: str, program: bool) -> None:
        acts = self.run(self.core.gripper_request(30.0, 60.0, client_id=who, program=program))
        if refusal(acts) is None:
            assert who == self.core.owner, "the gripper of a client not in control"
            assert self.core.confirmed and not self.core.estop_latched

    @rule(who=st.sampled_from(SETTERS))
    def setting(self, who: str | None) -> None:
        core = self.core
        busy = core.motion is not None or core.halts or core.planning or core.program_active
        acts = self.run(core.setting("$T 2 150", client_id=who))
        sent = [a for a in acts if isinstance(a, SettingLine)]
        if not sent:
            assert refusal(acts) is not None, "a setting neither sent nor refused"
            return
        assert not busy, "a setting sent while the arm moves, stops, plans or runs a program"
        if who is None:  # the reconnect: servos limp, or the pose confirmed
            assert core.confirmed or core.arm_state == "Limp", "a setting on a powered guess"
        else:
            assert who == core.owner, "a setting from a client not in control"
            assert core.confirmed and self.may_confirm, "a setting before a confirm"

    @precondition(_setting_out)
    @rule()
    def setting_done(self) -> None:
        self.run(self.core.setting_done())

    # --- the program --------------------------------------------------------------------

    @rule()
    def program_begin(self) -> None:
        manual = self.core.motion is not None and not self.core.motion.program
        acts = self.run(self.core.program_begin())
        if manual:
            assert refusal(acts) is not None, "a program started beside manual motion"

    @rule()
    def program_end(self) -> None:
        self.core.program_end()

    # --- after every step ---------------------------------------------------------------

    @invariant()
    def consistent(self) -> None:
        core = self.core
        if self.latched:
            assert core.estop_latched and core.mode is Mode.STOPPED, "the latch was cleared"
        if core.confirmed:
            assert self.may_confirm, "confirmed without a confirm on this link"
        self.may_confirm = core.confirmed
        self.latched = core.estop_latched  # latches the model did not predict are fine
        if core.program_active and core.motion is not None:
            assert core.motion.program, "manual motion during a program"
        if core.link is not Link.UP or core.estop_latched or not core.confirmed:
            assert core.motion is None


def _run(sequences: int, steps: int) -> None:
    CoreMachine.runs = 0
    t0, cpu0 = time.perf_counter(), time.process_time()
    run_state_machine_as_test(
        CoreMachine,
        settings=settings(
            max_examples=sequences,
            stateful_step_count=steps,
            deadline=None,
            database=None,
            derandomize=True,  # seeded: the same sequences every run
            suppress_health_check=list(HealthCheck),
            phases=[Phase.generate, Phase.shrink],
        ),
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    print(f"\n{CoreMachine.runs} sequences of up to {steps} steps: {wall:.1f} s ({cpu:.1f} s CPU)")
    assert CoreMachine.runs >= sequences


def test_the_safety_core_keeps_its_invariants_over_random_sequences():
    _run(SEQUENCES, STEPS)


def test_the_safety_core_keeps_its_invariants_over_long_sequences():
    _run(*LONG)


# --- 10,000 sequences: the same machine under plain random draws --------------------------
# Hypothesis costs about 5 ms of CPU a sequence (its draws and bookkeeping), the core
# microseconds. This driver picks the same rules with the same values from ``random.Random``
# and checks the same invariants after every step, so 10,000 sequences take seconds. It does
# not shrink: a failure names its seed and its steps (``_plain_sequence(seed, steps)`` replays
# it), and the hypothesis runs above stay for the shrinking.

PLAIN_SEQUENCES = int(os.environ.get("ARMPENDANT_CORE_PLAIN", "10000"))
SEED = int(os.environ.get("ARMPENDANT_CORE_SEED", "22"))
PLAIN_STEPS = 20
_B = (True, False)
PLAIN = [  # (rule, its precondition, a draw of its arguments)
    ("timers_only", None, lambda r: {"dt": r.choice(TIMER_DTS)}),
    ("tick", None, lambda r: {"dt": r.choice(TICK_DTS)}),
    ("link_up", _unlinked, lambda r: {"state": r.choice(UP_STATES), "q": r.choice(ANGLES)}),
    ("link_down", None, lambda r: {}),
    ("status", None, lambda r: {"state": r.choice(REPORTED), "q": r.choice(ANGLES)}),
    ("arm_refused", None, lambda r: {"code": r.choice(ARM_ERRORS)}),
    ("estop", None, lambda r: {}),
    ("reset_begin", _no_reset, lambda r: {}),
    ("reset_done", _resetting, lambda r: {"ok": r.choice(_B)}),
    ("confirm_begin", _no_confirm, lambda r: {}),
    ("confirm_done", _confirming, lambda r: {}),
    (
        "reset_race",
        None,
        lambda r: {
            "press": r.choice(_B),
            "reconnect": r.choice(_B),
            "state": r.choice(["Idle", "Stop"]),
        },
    ),
    ("confirm_race", None, lambda r: {"reconnect": r.choice(_B)}),
    (
        "jog_then_silence",
        None,
        lambda r: {"beat": r.choice(BEATS), "then": r.choice(SILENCES), "axis": r.randrange(5)},
    ),
    (
        "move",
        None,
        lambda r: {
            "q1": r.choice(TARGETS),
            "duration": r.choice(DURATIONS),
            "program": r.choice(_B),
            "who": r.choice(CLIENTS),
        },
    ),
    ("step_jog", None, lambda r: {"q1": r.choice(TARGETS), "who": r.choice(CLIENTS)}),
    ("plan_begin", _no_ticket, lambda r: {"program": r.choice(_B)}),
    ("plan_end", _ticket, lambda r: {"q1": r.choice(TARGETS)}),
    (
        "jog_start",
        None,
        lambda r: {
            "axis": r.randrange(5),
            "direction": r.choice((1, -1)),
            "who": r.choice(CLIENTS),
        },
    ),
    ("heartbeat", None, lambda r: {"who": r.choice(CLIENTS)}),
    ("stop", None, lambda r: {"how": r.choice(STOPS), "who": r.choice(CLIENTS)}),
    ("halt_done", _halting, lambda r: {}),
    ("speed", None, lambda r: {"percent": r.choice(PERCENTS)}),
    ("program_begin", None, lambda r: {}),
    ("program_end", None, lambda r: {}),
    ("control", None, lambda r: {"owner": r.choice(OWNERS)}),
    ("gripper", None, lambda r: {"who": r.choice(CLIENTS), "program": r.choice(_B)}),
    ("setting", None, lambda r: {"who": r.choice(SETTERS)}),
    ("setting_done", _setting_out, lambda r: {}),
]


def _plain_sequence(seed: int, steps: int) -> int:
    """One random sequence of at most ``steps`` rules after the first connect; its length."""
    r = random.Random(seed)
    m = CoreMachine()
    start = {"state": r.choice(UP_STATES), "q": r.choice(ANGLES), "confirm": r.choice(_B)}
    trace: list = [("first_connect", start)]
    try:
        m.first_connect(**start)
        m.consistent()
        for _ in range(r.randint(1, steps)):
            name, _pre, draw = r.choice([p for p in PLAIN if p[1] is None or p[1](m)])
            kwargs = draw(r)
            trace.append((name, kwargs))
            getattr(m, name)(**kwargs)
            m.consistent()
    except AssertionError as exc:
        raise AssertionError(f"seed {seed}, steps {trace}: {exc}") from exc
    return len(trace) - 1


def test_the_plain_driver_draws_every_rule_of_the_machine():
    # hypothesis marks each @rule function with this attribute (the @initialize one apart)
    rules = {n for n, f in vars(CoreMachine).items() if hasattr(f, "hypothesis_stateful_rule")}
    assert rules == {name for name, _pre, _draw in PLAIN}


def test_the_safety_core_keeps_its_invariants_over_ten_thousand_sequences():
    base = SEED  # the same sequences every run (ARMPENDANT_CORE_SEED for others)
    t0, cpu0 = time.perf_counter(), time.process_time()
    steps = sum(_plain_sequence(base + i, PLAIN_STEPS) for i in range(PLAIN_SEQUENCES))
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    print(
        f"\n{PLAIN_SEQUENCES} sequences ({steps} steps, seeds from {base}):"
        f" {wall:.1f} s ({cpu:.1f} s CPU)"
    )
    assert steps >= PLAIN_SEQUENCES
