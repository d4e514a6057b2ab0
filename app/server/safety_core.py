"""The safety core of the motion controller: a synchronous state machine, no I/O, time passed in.

It owns what decides whether the arm may move: the E-stop latch, the power-up confirmation,
the link state, the active motion (a trajectory, a hold-to-jog with its deadman, a program
step), whether a program runs, and the pose the server believes the arm holds. Its methods
take one event each (a request, a link event, an arm status, a tick) and return the actions
the shell (:mod:`app.server.controller`) carries out, in order: stream a setpoint, halt, write
the E-stop byte, announce, abort the program, persist the pose, or refuse.

The mode is not stored beside the flags: :attr:`SafetyCore.mode` derives it from them in one
place, so mode and flags cannot disagree (a step jog is ``jogging``, a latched E-stop is
``stopped`` whatever else happened meanwhile).

Requests that can be refused return a list ending with a :class:`Refuse`; the shell raises
it as the API's :class:`~app.server.errors.Refusal`. Nothing here awaits or touches a port,
so every sequence of events can be replayed in a test (tests/server/test_safety_props.py).
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from app.link.protocol import Err

from .errors import Refusal


class Mode(enum.StrEnum):
    UNCONFIRMED = "unconfirmed"
    IDLE = "idle"
    JOGGING = "jogging"
    MOVING = "moving"
    STOPPED = "stopped"  # E-stop latched
    FAULT = "fault"  # the link to the arm is lost


class Link(enum.StrEnum):
    DOWN = "down"  # not connected yet
    UP = "up"
    LOST = "lost"  # was up, lost; until it is up again


class Kind(enum.StrEnum):
    MOVE = "move"  # a planned trajectory (a manual move or a program step)
    STEP = "step"  # a fixed jog step: a trajectory, shown as jogging
    JOG = "jog"  # hold-to-jog: streamed while heartbeats come


class Path(Protocol):
    """What a planned move offers the core (``motion.Trajectory``)."""

    @property
    def duration(self) -> float: ...
    @property
    def target(self) -> np.ndarray: ...
    def at(self, t: float) -> np.ndarray: ...


# --- actions ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Setpoint:
    """Stream one ``J`` setpoint (already checked against the joint limits)."""

    q: np.ndarray


@dataclass(frozen=True)
class Halt:
    """``H``, then a fresh status; the shell reports back with :meth:`SafetyCore.halt_done`."""

    fire_and_forget: bool = False  # a refused setpoint: no wait for the status


@dataclass(frozen=True)
class SendEstop:
    """Write the realtime ``!`` now."""


@dataclass(frozen=True)
class Gripper:
    """``G``: the gripper to ``angle`` at ``speed`` deg/s (checked against its range first)."""

    angle: float
    speed: float
    wait: bool = True  # the caller awaits its ``ok`` (a move's gripper is fired alongside)


@dataclass(frozen=True)
class Clear:
    """``$X``: clear the arm's E-stop latch (a reset); then :meth:`SafetyCore.reset_done`."""


@dataclass(frozen=True)
class PowerUp:
    """``P``: power the servos at ``pose`` (the confirmed pose), then the tracking speed."""

    pose: tuple[float, ...]
    speeds: tuple[float, ...] = ()  # ``F`` values to try in order, the first taken wins


@dataclass(frozen=True)
class SettingLine:
    """A settings line for the arm's EEPROM (``$T``, ``$L``, ``$E``): decided now, sent now;
    the shell reports back with :meth:`SafetyCore.setting_done`."""

    line: str


@dataclass(frozen=True)
class QuerySettings:
    """``$S``: read the arm's EEPROM settings (trims, limits); moves nothing."""


@dataclass(frozen=True)
class Announce:
    event: str
    message: str
    extra: dict[str, Any] = field(default_factory=dict)
    client_id: str | None = None  # the shell adds this client's tag (never the id)
    stamp_halt: bool = False  # the shell adds when the last ``H`` went out


@dataclass(frozen=True)
class AbortProgram:
    why: str


@dataclass(frozen=True)
class PersistPose:
    pose: list[float]  # [j1..j5, gripper], rounded
    force: bool = True


@dataclass(frozen=True)
class PersistLatch:
    """Keep the E-stop latch (or its reset) across a restart of the server."""

    latched: bool
    message: str = ""


@dataclass(frozen=True)
class Deadman:
    """Check jog number ``jog`` at ``due`` (the shell's timer calls :meth:`SafetyCore.deadman`
    with it): a number, not the core's live motion, so nothing outside holds the core's
    state."""

    due: float
    jog: int


@dataclass(frozen=True)
class Refuse:
    code: str
    message: str
    allowed: Any = None
    status: int = 409

    def error(self) -> Refusal:
        return Refusal(self.code, self.message, self.allowed, status=self.status)


Action = (
    Setpoint
    | Halt
    | SendEstop
    | Gripper
    | Clear
    | PowerUp
    | SettingLine
    | QuerySettings
    | Announce
    | AbortProgram
    | PersistPose
    | PersistLatch
    | Deadman
    | Refuse
)


WIRE = (Setpoint, Halt, SendEstop, Gripper, Clear, PowerUp, SettingLine, QuerySettings)
"""The commands that reach the arm's link: the writer (``app/server/writer.py``) executes
exactly these, and nothing else writes to the link."""
MOTION = (Setpoint, Gripper, PowerUp, SettingLine)
"""The wire commands that can move a servo (a trim or a limit moves it too)."""


def refusal(actions: Sequence[Action]) -> Refuse | None:
    return next((a for a in actions if isinstance(a, Refuse)), None)


# --- state -----------------------------------------------------------------------------


@dataclass(eq=False)
class Motion:
    kind: Kind
    client_id: str
    program: bool = False
    path: Path | None = None
    spec: Any = None  # the JogSpec of a hold-to-jog
    started: float = 0.0
    last_heartbeat: float = 0.0
    heartbeat_at: float = 0.0  # the last heartbeat in wall time, for the deadman event
    t_last: float = 0.0  # trajectory time keeping (see _progress)
    tau: float = 0.0
    warp: float = 1.0
    override: float = 100.0
    settle_t0: float | None = None
    number: int = 0  # a jog's number, which its deadman timers carry


@dataclass(frozen=True)
class Ticket:
    """A straight-line plan in a worker: it is stale once a stop or a fault came meanwhile."""

    drops: int
    q0: np.ndarray


@dataclass(frozen=True)
class Config:
    deadman_s: float = 0.5
    stream_hz: float = 50.0
    ease_percent: float = 25.0
    settle_timeout_s: float = 1.0
    estop_repeat_s: float = 0.2  # a missed '!' is written again at most this often
    limp_grace_s: float = 1.0  # a Limp status this soon after P is the P still on its way


REPORT_TOL_DEG = 0.15  # a plan's start and the pose now: the same within the report's rounding


def rounded(values) -> list[float]:
    """Angles as the API and the serial lines carry them: 0.1 degree."""
    return [round(float(v), 1) for v in values]


PHASES = ("latched", "link-down", "unconfirmed", "confirming", "stopping", "planning",
          "moving", "jogging", "setting", "running", "idle")  # fmt: skip

JogStep = Callable[[np.ndarray, Any, float, float, float], tuple[np.ndarray, str | None]]
KeepOutCheck = Callable[[np.ndarray, np.ndarray], str | None]
KeepOutHold = Callable[[np.ndarray, np.ndarray], np.ndarray]


class SafetyCore:
    """``jog_step(q, spec, dt, percent, ramp) -> (q, why_stopped)`` and ``limits(q) ->
    [violations]`` are the robot's pure functions (``motion.jog_increment`` and
    ``motion.limit_violations``). ``keepout(q_from, q_to) -> why | None`` says a step enters
    a keep-out zone, ``keepout_hold(q_from, q_to)`` is the furthest safe pose towards q_to
    (``zones.Guard.reason`` and ``Guard.hold``): a jog holds there, and no setpoint that
    enters a zone is ever sent."""

    def __init__(
        self,
        config: Config,
        *,
        q: Sequence[float],
        gripper: float,
        jog_step: JogStep,
        limits: Callable[[np.ndarray], list[str]],
        speed_percent: int = 100,
        keepout: KeepOutCheck | None = None,
        keepout_hold: KeepOutHold | None = None,
        latched: str | None = None,
    ) -> None:
        """``latched``: the E-stop was latched when the server last stopped (its message):
        it still is, until a reset."""
        self.config = config
        self._jog_step = jog_step
        self._limits = limits
        self._keepout = keepout
        self._keepout_hold = keepout_hold
        self.link = Link.DOWN
        self.estop_latched = latched is not None
        self.confirmed = False
        self.motion: Motion | None = None
        self.program_active = False
        self.planning = False
        self.speed_percent = int(speed_percent)
        self.message: str | None = None
        if latched is not None:
            self.message = f"{latched or 'E-stop latched'} (kept across a restart of the pendant)"
        self.q = np.asarray(q, float).copy()  # commanded setpoint (unrounded)
        self.g = float(gripper)
        self.target, self.target_g = self.q.copy(), self.g
        self.arm_angles: list[float] | None = None
        self.arm_state: str | None = None
        self.status_at = 0.0
        self.eased = True  # False after a confirm: the first move runs at ease_percent
        self.resync = False  # the next status at rest is the pose (after a stop or refusal)
        self.halts = 0  # halts in flight (H sent, fresh status not in yet)
        self.halted_kind: Kind | None = None  # what is being halted: shown until it stopped
        self.drops = 0  # stops, E-stops, faults: a plan made before one never runs
        self.epoch = 0  # link ups and losses: a P or $X from before one is stale
        self.confirmed_at = 0.0
        self.estop_sent = -1e9  # time of the last '!' written
        self.estop_presses = 0
        self.clearing = False  # a reset's $X is on its way: do not repeat the '!'
        self._reset_presses = 0
        self._reset_epoch = 0
        self._confirm_epoch = 0
        self.last_send = -1e9
        self.owner: str | None = None  # the client in control (the shell's lock grants it)
        self.settings_pending = 0  # settings lines sent, their ok not in yet
        self.confirming = False  # a confirm's P is on its way: nothing else starts
        self._jogs = 0  # jogs started (each jog's number)

    # --- derived state -------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        """The only place the mode is decided."""
        if self.estop_latched:
            return Mode.STOPPED
        if self.link is Link.LOST:
            return Mode.FAULT
        if not self.confirmed:
            return Mode.UNCONFIRMED
        kind = self.motion.kind if self.motion is not None else None
        if kind is None and self.halts:
            kind = self.halted_kind  # the H is out, the arm has not said it stopped yet
        if kind is not None:
            return Mode.MOVING if kind is Kind.MOVE else Mode.JOGGING
        return Mode.IDLE

    @property
    def phase(self) -> str:
        """The state in the words of docs/safety-core.md (one of :data:`PHASES`): the mode,
        told apart further by what is under way (a stop's halt, a plan, a setting, a
        program between its motions). The first that holds wins, in the order of PHASES."""
        if self.estop_latched:
            return "latched"
        if self.link is not Link.UP:
            return "link-down"
        if not self.confirmed:
            return "unconfirmed"
        if self.confirming:
            return "confirming"
        if self.halts:
            return "stopping"
        if self.planning:
            return "planning"
        if self.motion is not None:
            return "moving" if self.motion.kind is Kind.MOVE else "jogging"
        if self.settings_pending:
            return "setting"
        return "running" if self.program_active else "idle"

    @property
    def halting(self) -> bool:
        return self.halts > 0

    @property
    def joints(self) -> np.ndarray:
        """Where the arm is: its reported angles at rest, else the setpoint."""
        if self.arm_angles is not None and self.motion is None and not self.halting:
            return np.array(self.arm_angles[:5], float)
        return self.q.copy()

    @property
    def gripper(self) -> float:
        if self.arm_angles is not None and len(self.arm_angles) > 5:
            return float(self.arm_angles[5])
        return float(self.g)

    def pose_to_persist(self, force: bool = True) -> list[Action]:
        """The pose to remember, once confirmed: before that it is a guess and must not
        overwrite the last real one."""
        if not self.confirmed:
            return []
        return [PersistPose([*rounded(self.joints), round(self.gripper, 1)], force)]

    def pose6(self) -> list[float]:
        return [*rounded(self.q), round(float(self.g), 1)]

    # --- checks --------------------------------------------------------------------------

    def check_motion(
        self,
        *,
        program: bool = False,
        idle_only: bool = True,
        what: str = "moving",
        client_id: str | None = None,
    ) -> list[Action]:
        """May a motion start now? ``program``: asked by the running program's step. The
        one place where manual motion is refused while a program runs. ``client_id``: who
        asks; only the client in control may move the arm."""
        if client_id is not None and client_id != self.owner:
            return [self._control_refusal(what)]
        if self.estop_latched:
            return [
                Refuse(
                    "estop_latched",
                    "E-stop is latched: POST /reset to clear it first",
                    {"actions": ["reset"]},
                )
            ]
        if self.link is not Link.UP:
            return [self._link_refusal()]
        if not self.confirmed:
            return [
                Refuse(
                    "not_confirmed",
                    "the power-up pose is not confirmed: check it, then POST /confirm",
                    {"actions": ["confirm"], "pose": rounded(self.q)},
                )
            ]
        if self.program_active and not program:
            return [
                Refuse(
                    "busy",
                    f"a program is running: pause or stop it before {what}",
                    {"actions": ["program/pause", "program/stop", "stop", "estop"]},
                )
            ]
        if program and not self.program_active:
            return [Refuse("stopped", "the program was stopped", {"actions": ["program/run"]})]
        if self.confirming:
            return [
                Refuse(
                    "busy",
                    f"the pose is being confirmed (P): {what} once it is through",
                    {"actions": ["wait"]},
                )
            ]
        if idle_only and self.motion is not None:
            return [
                Refuse(
                    "busy",
                    f"the arm is {self.mode}: wait for it or stop it first",
                    {"actions": ["stop", "jog_stop"]},
                )
            ]
        if idle_only and self.planning:
            return [
                Refuse(
                    "busy",
                    "another move is being planned (its path checked): wait for it to start",
                    {"actions": ["stop"]},
                )
            ]
        if self.halts:  # the stop wins: nothing starts before the arm acknowledged its H
            return [
                Refuse(
                    "busy",
                    f"a stop is under way (the arm has not acknowledged its halt): {what} "
                    "starts once it has stopped; send it again",
                    {"actions": ["wait"], "state": "stopping"},
                )
            ]
        if self.settings_pending:
            return [
                Refuse(
                    "busy",
                    f"a setting is being written to the arm: {what} waits for its answer",
                    {"actions": ["wait"]},
                )
            ]
        return []

    def _control_refusal(self, what: str) -> Refuse:
        return Refuse(
            "not_in_control",
            f"another client holds control: take control before {what}",
            {"actions": ["takeover"], "state": "in control"},
        )

    def control(self, owner: str | None) -> list[Action]:
        """Who holds control now (the shell's lock granted, released or handed it over)."""
        self.owner = owner
        return []

    def _link_refusal(self) -> Refuse:
        return Refuse(
            "link_down",
            f"the arm is not connected (link {self.link}); wait for it to connect",
            {"link": str(self.link)},
            503,
        )

    def percent(self, requested: float | None) -> float | Refuse:
        """The speed for a new move: the override unless given; slow after a confirm."""
        pct = float(self.speed_percent if requested is None else requested)
        if not 1 <= pct <= 100:
            return Refuse("validation", f"speed_percent {pct:g} is outside 1..100",
                          {"min": 1, "max": 100}, 422)  # fmt: skip
        return pct if self.eased else min(pct, self.config.ease_percent)

    def set_speed(self, percent: float) -> list[Action]:
        if not 1 <= percent <= 100:
            return [
                Refuse(
                    "validation",
                    f"speed {percent} is outside 1..100 %",
                    {"min": 1, "max": 100},
                    422,
                )
            ]
        self.speed_percent = round(percent)
        return []

    # --- motion --------------------------------------------------------------------------

    def plan_begin(
        self, *, program: bool = False, what: str = "moving", client_id: str | None = None
    ) -> Ticket | Refuse:
        """A plan (a straight line, a keep-out check of a path) starts in a worker: no other
        may start meanwhile."""
        refused = refusal(self.check_motion(program=program, what=what, client_id=client_id))
        if refused:
            return refused
        self.planning = True
        return Ticket(self.drops, self.q.copy())

    def plan_end(self) -> None:
        self.planning = False

    def stale(self, ticket: Ticket) -> bool:
        return ticket.drops != self.drops

    def begin(
        self,
        now: float,
        path: Path,
        *,
        kind: Kind,
        client_id: str,
        program: bool = False,
        ticket: Ticket | None = None,
        target_g: float | None = None,
        gripper_speed: float = 0.0,
        what: str = "moving",
    ) -> list[Action]:
        """Start a planned move (a trajectory) now, if it still may; ``target_g``: the
        gripper goes there alongside, at ``gripper_speed``."""
        if ticket is not None and self.stale(ticket):
            return [
                Refuse(
                    "stopped",
                    "the arm was stopped while this move was being planned; it was not started",
                    {"actions": ["move"]},
                )
            ]
        refused = self.check_motion(program=program, what=what, client_id=client_id)
        if refused:
            return refused
        # the arm's report at rest (0.1 degree steps) may replace the setpoint meanwhile
        if ticket is not None and float(np.abs(ticket.q0 - self.q).max()) > REPORT_TOL_DEG:
            return [
                Refuse(
                    "busy",
                    "the arm moved while this move was being planned: send it again",
                    {"actions": ["move"]},
                )
            ]
        self.motion = Motion(
            kind, client_id, program, path=path, t_last=now, override=float(self.speed_percent)
        )
        self.target = np.asarray(path.target, float).copy()
        self.message = None
        self.eased = True
        if target_g is None:
            return []
        self.target_g = float(target_g)
        return [Gripper(float(target_g), max(1.0, float(gripper_speed)), wait=False)]

    def jog_start(self, now: float, wall: float, spec: Any, client_id: str) -> list[Action]:
        """A hold-to-jog: its first setpoint now, then one per stream period while
        heartbeats come; the deadman timer is armed at the last heartbeat + deadman_s."""
        m = self.motion
        if m is not None and m.kind is Kind.JOG and m.client_id == client_id:
            self.motion = None  # a new axis or direction mid-jog: restart from here
        refused = self.check_motion(what="jogging", client_id=client_id)
        if refused:
            return refused
        self._jogs += 1
        jog = Motion(Kind.JOG, client_id, spec=spec, started=now, last_heartbeat=now,
                     number=self._jogs)  # fmt: skip
        jog.heartbeat_at = wall
        self.motion = jog
        self.message = None
        self.last_send = now - 1.0 / self.config.stream_hz
        return [Deadman(now + self.config.deadman_s, jog.number), *self._tick_jog(now, jog)]

    def heartbeat(
        self, now: float, wall: float, client_id: str, scale: float | None = None
    ) -> bool:
        """Keep the client's jog alive; ``scale`` (0..1) changes its speed from the next
        setpoint on (a gamepad stick pushed further or less), without a new ramp."""
        m = self.motion
        if m is None or m.kind is not Kind.JOG or m.client_id != client_id:
            return False
        m.last_heartbeat, m.heartbeat_at = now, wall
        if scale is not None and m.spec is not None:
            m.spec = replace(m.spec, scale=min(1.0, max(0.0, float(scale))))
        return True

    def deadman(self, now: float, number: int) -> list[Action]:
        """The deadman timer of jog ``number`` fired: halt unless a heartbeat moved the
        deadline."""
        jog = self.motion
        if jog is None or jog.kind is not Kind.JOG or jog.number != number:
            return []  # released, replaced or already stopped
        due = jog.last_heartbeat + self.config.deadman_s
        if now < due:
            return [Deadman(due, number)]
        silent = now - jog.last_heartbeat
        message = f"jog stopped: no heartbeat for {int(self.config.deadman_s * 1000)} ms (deadman)"
        return [
            *self._halt_motion(message),
            Announce(
                "deadman",
                message,
                {"heartbeat_at": jog.heartbeat_at, "silent_ms": round(silent * 1000, 1)},
                client_id=jog.client_id,
                stamp_halt=True,
            ),
        ]

    @property
    def jogging(self) -> bool:
        return self.motion is not None and self.motion.kind is Kind.JOG

    def jog_stop(self, message: str = "jog stopped") -> list[Action]:
        return self._halt_motion(message) if self.jogging else []

    def client_gone(self, client_id: str) -> list[Action]:
        """A WebSocket closed: its jog stops at once."""
        if self.jogging and self.motion.client_id == client_id:
            return self._halt_motion("jog stopped: the jogging client disconnected")
        return []

    def control_taken(self, client_id: str) -> list[Action]:
        if self.jogging and self.motion.client_id != client_id:
            return self._halt_motion("jog stopped: control was taken over")
        return []

    def _halt_motion(self, message: str) -> list[Action]:
        """The motion ends here: no further setpoint, H, then the pose the arm reports."""
        if self.motion is not None:
            self.halted_kind = self.motion.kind
        self.motion = None
        self.message = message
        self.halts += 1
        return [Halt()]

    def stop(self) -> list[Action]:
        """Stop where it is (not latched); a plan under way is abandoned."""
        if self.motion is not None:
            self.halted_kind = self.motion.kind
        had = self._drop_motion()
        self.resync = True
        if had:
            self.message = "stopped"
        self.halts += 1
        return [Halt()]

    def halt_done(self) -> list[Action]:
        """The shell's H and its status are through (or failed: the state is safe anyway)."""
        self.halts = max(0, self.halts - 1)
        if not self.halts:
            self.halted_kind = None
        if self.motion is None:
            if self.arm_angles is not None:
                self.q = np.array(self.arm_angles[:5], float)
                self.resync = False
            self.target, self.target_g = self.q.copy(), self.g
        return self.pose_to_persist()

    def gripper_request(
        self, angle: float, speed: float, *, client_id: str, program: bool = False
    ) -> list[Action]:
        """Drive the gripper (it may move while the arm does, not while stopped or
        unconfirmed); :meth:`gripper_done` once the arm took it."""
        refused = self.check_motion(
            program=program, idle_only=False, what="driving the gripper", client_id=client_id
        )
        if refused:
            return refused
        return [Gripper(float(angle), max(1.0, float(speed)))]

    def gripper_done(self, angle: float) -> None:
        self.g = self.target_g = float(angle)

    # --- settings: a trim or a limit moves a servo, so it is motion ----------------------

    def setting(self, line: str, *, client_id: str | None, now: float = 0.0) -> list[Action]:
        """A settings line (``$T``, ``$L``, ``$E``) for the arm, or a refusal saying which
        state allows it. ``client_id`` None: the server's own reconnect, which gives a new
        board its saved values; it needs the servos limp (they hold no pulse a trim could
        shift) or the pose confirmed, and nothing moving. A client's change needs control,
        the pose confirmed, no program and nothing moving."""
        refused = self._settings_refusal(client_id, "changing a setting")
        if refused:
            return [refused]
        self.settings_pending += 1
        return [SettingLine(line)]

    def setting_check(self, *, client_id: str | None, what: str) -> list[Action]:
        """May a setting be changed now (early, before the work that leads to it)?"""
        refused = self._settings_refusal(client_id, what)
        return [refused] if refused else []

    def settings_query(self, *, client_id: str | None) -> list[Action]:
        """``$S`` before the reconnect's settings (it moves nothing, but it is only asked
        when a setting could follow)."""
        refused = self._settings_refusal(client_id, "reading the arm's settings")
        return [refused] if refused else [QuerySettings()]

    def setting_done(self) -> list[Action]:
        """The settings line was answered (or failed: nothing else waits for it)."""
        self.settings_pending = max(0, self.settings_pending - 1)
        return []

    def _settings_refusal(self, client_id: str | None, what: str) -> Refuse | None:
        if client_id is None:
            if self.estop_latched:
                return Refuse("estop_latched", f"E-stop is latched: no {what} until a reset",
                              {"actions": ["reset"], "state": "idle"})  # fmt: skip
            if self.link is not Link.UP:
                return self._link_refusal()
            if self.motion is not None or self.halts or self.planning or self.program_active:
                return Refuse("busy", f"the arm is {self.mode}: {what} waits until it is idle",
                              {"state": "idle"})  # fmt: skip
            if self.confirming:
                return Refuse("busy", f"the pose is being confirmed: {what} after it",
                              {"state": "idle"})  # fmt: skip
            if not self.confirmed and self.arm_state != "Limp":
                return Refuse(
                    "not_confirmed",
                    f"the servos are powered at an unconfirmed pose: {what} after a confirm",
                    {"actions": ["confirm"], "state": "idle"},
                )
            return None
        refused = refusal(self.check_motion(what=what, client_id=client_id))
        if refused is not None:
            allowed = dict(refused.allowed) if isinstance(refused.allowed, dict) else {}
            allowed.setdefault("state", "idle")  # the one state a setting may change in
            return replace(refused, allowed=allowed)
        return None

    def _drop_motion(self) -> bool:
        had = self.motion is not None
        self.drops += 1
        self.motion = None
        self.target, self.target_g = self.q.copy(), self.g
        return had

    # --- the tick ------------------------------------------------------------------------

    def tick(self, now: float) -> list[Action]:
        m = self.motion
        if m is None:
            return []
        if m.kind is Kind.JOG:
            if now - m.last_heartbeat >= self.config.deadman_s:
                return self.deadman(now, m.number)  # the tick came before the timer
            return self._tick_jog(now, m)
        return self._tick_path(now, m)

    def _stream_due(self, now: float) -> bool:
        return now - self.last_send >= 1.0 / self.config.stream_hz - 0.004

    def _tick_jog(self, now: float, jog: Motion) -> list[Action]:
        if not self._stream_due(now):
            return []
        dt = min(now - self.last_send, 0.1)
        ramp = (now - jog.started) / 0.2
        q, reason = self._jog_step(self.q, jog.spec, dt, self.speed_percent, ramp)
        if self._keepout is not None:
            why = self._keepout(self.q, np.asarray(q, float))
            if why:  # hold at the boundary: the furthest safe pose of this tick
                hold = self._keepout_hold
                q = hold(self.q, np.asarray(q, float)) if hold is not None else self.q
                reason = f"keep-out zone: {why}"
        out = self._send(now, q)
        if reason and self.motion is jog:
            out += self._halt_motion(f"jog held: {reason}")
        return out

    def _tick_path(self, now: float, m: Motion) -> list[Action]:
        path = m.path
        t = self._progress(now, m)
        if t < path.duration:
            return self._send(now, path.at(t)) if self._stream_due(now) else []
        # the end: send the final setpoint, then finish once the arm reports it there
        if m.settle_t0 is None:
            out = self._send(now, path.target)
            if out and isinstance(out[0], Setpoint):
                m.settle_t0 = now
            return out
        arm = self.arm_angles
        there = (
            arm is not None
            and self.status_at > m.settle_t0
            and float(np.abs(np.asarray(arm[:5]) - np.round(path.target, 1)).max()) <= 0.15
        )
        if there or now - m.settle_t0 > self.config.settle_timeout_s:
            self.motion = None
            return self.pose_to_persist()
        return []

    def _progress(self, now: float, m: Motion) -> float:
        """Time along the trajectory. Lowering the override mid-move slows it smoothly
        (a 0.3 s filter on the rate); raising it never runs a move faster than planned."""
        dt = max(0.0, now - m.t_last)
        m.t_last = now
        want = min(1.0, self.speed_percent / max(m.override, 1.0))
        m.warp += (want - m.warp) * min(1.0, dt / 0.3)
        m.tau += dt * m.warp
        return m.tau

    def _send(self, now: float, q) -> list[Action]:
        """One setpoint, checked first: a limit violation stops everything instead. The
        only place a Setpoint is made."""
        q = np.asarray(q, float)
        if self.estop_latched or not self.confirmed or self.link is not Link.UP:
            self._drop_motion()  # cannot happen while the checks above hold: never send
            return []
        bad = self._limits(q)
        if not bad and self._keepout is not None:
            why = self._keepout(self.q, q)
            bad = [f"keep-out zone: {why}"] if why else []
        if bad:
            self._drop_motion()
            self.message = f"setpoint refused before sending: {bad[0]}"
            return [Halt(fire_and_forget=True)]
        self.q = q
        self.last_send = now
        return [Setpoint(q)]

    # --- E-stop, reset, confirm ----------------------------------------------------------

    def _send_estop(self, now: float, repeat: bool = False) -> list[Action]:
        if repeat and (self.clearing or now - self.estop_sent < self.config.estop_repeat_s):
            return []
        if self.link is not Link.UP:
            return []  # sent when the link comes back (link_up)
        self.estop_sent = now
        return [SendEstop()]

    def _latch(self, message: str) -> list[Action]:
        self._drop_motion()
        self.estop_latched = True
        self.message = message
        self.resync = True
        return [AbortProgram(message), Announce("estop", message), PersistLatch(True, message)]

    def estop(self, now: float, who: str | None = None) -> list[Action]:
        """The '!' first, then the latch. Never refused; only :meth:`reset_done` clears it."""
        self.estop_presses += 1
        out = self._send_estop(now)
        if self.estop_latched:  # pressed again: the arm got its '!' again, no new event
            return out
        by = f" by {who}" if who else ""
        latch = self._latch(f"E-stop{by}: latched, reset to continue")
        return [*out, *latch, *self.pose_to_persist()]

    def reset_begin(self) -> list[Action]:
        """``$X``; the shell calls :meth:`reset_done` (or ``reset_failed``) once answered."""
        if self.link is not Link.UP:
            return [self._link_refusal()]
        self.clearing = True
        self._reset_presses = self.estop_presses
        self._reset_epoch = self.epoch
        return [Clear()]

    def reset_failed(self) -> None:
        self.clearing = False

    def reset_done(self, now: float) -> list[Action]:
        self.clearing = False
        if self.estop_presses != self._reset_presses:  # pressed meanwhile: it wins
            return [
                *self._send_estop(now),
                Refuse(
                    "estop_latched",
                    "E-stop was pressed during the reset: still latched, reset again",
                    {"actions": ["reset"]},
                ),
            ]
        if self.epoch != self._reset_epoch or self.link is not Link.UP:
            return [
                Refuse(
                    "link_down",
                    "the link dropped during the reset: nothing was cleared, reset again",
                    {"actions": ["reset"]},
                    503,
                )
            ]
        if self.estop_latched:  # a reset while not latched changes nothing that moves
            self._drop_motion()
            self.resync = True
        self.estop_latched = False
        self.message = "reset" if self.confirmed else "reset: confirm the power-up pose"
        return [PersistLatch(False)]

    def confirm_begin(self, speeds: Sequence[float] = ()) -> list[Action]:
        """``P`` at :meth:`pose6` (then the tracking speed ``F``, the first of ``speeds``
        the arm takes); the shell calls :meth:`confirm_done` once answered."""
        if self.estop_latched:
            latched = "E-stop is latched: POST /reset first"
            return [Refuse("estop_latched", latched, {"actions": ["reset"]})]
        if self.link is not Link.UP:
            return [self._link_refusal()]
        if self.motion is not None or self.halts or self.planning or self.settings_pending:
            return [Refuse("busy", f"the arm is {self.mode}: confirm once it is at rest",
                           {"actions": ["stop"]})]  # fmt: skip
        self._confirm_epoch = self.epoch
        self.confirming = True
        return [PowerUp(tuple(self.pose6()), tuple(float(v) for v in speeds))]

    def confirm_failed(self) -> None:
        self.confirming = False

    def confirm_done(self, now: float) -> list[Action]:
        self.confirming = False
        if self.epoch != self._confirm_epoch or self.link is not Link.UP:
            return [
                Refuse(
                    "link_down",
                    "the link dropped during the confirm: confirm the pose again",
                    {"actions": ["confirm"]},
                    503,
                )
            ]
        self.confirmed = True
        self.confirmed_at = now
        self.eased = False
        self._drop_motion()
        self.message = "power-up pose confirmed"
        return self.pose_to_persist()

    # --- the program ---------------------------------------------------------------------

    def program_check(self) -> list[Action]:
        if self.estop_latched:
            return [Refuse("estop_latched", "the E-stop is latched; reset it first (POST /reset)")]
        if not self.confirmed:
            return [Refuse("not_confirmed", "confirm the power-up pose first (POST /confirm)")]
        if self.motion is not None and not self.motion.program:
            return [
                Refuse(
                    "busy",
                    f"the arm is {self.mode}: stop it before running a program",
                    {"actions": ["stop", "jog_stop"]},
                )
            ]
        return []

    def program_begin(self) -> list[Action]:
        refused = self.program_check()
        if not refused:
            self.program_active = True
        return refused

    def program_end(self) -> None:
        self.program_active = False

    # --- the link and the arm ------------------------------------------------------------

    def link_up(
        self,
        now: float,
        *,
        arm_state: str | None,
        angles: Sequence[float] | None,
        saved: tuple[np.ndarray, float],
        restart_cause: str | None = None,
        restart_words: str = "",
    ) -> list[Action]:
        """Connected (again): no motion survives it, the pose needs a new confirm, and a
        latched E-stop stays latched (the '!' goes out again if the arm is not in Stop)."""
        self.link = Link.UP
        self.epoch += 1
        self._drop_motion()
        if arm_state not in ("Limp", None) and angles is not None:
            self.q, self.g = np.array(angles[:5], float), float(angles[5])
            self.arm_angles, self.arm_state = list(angles), arm_state
        else:
            self.q, self.g = np.asarray(saved[0], float).copy(), float(saved[1])
            self.arm_angles = None
        self.target, self.target_g = self.q.copy(), self.g
        self.arm_state = arm_state
        self.confirmed = False
        arm_latched = arm_state == "Stop"
        self.estop_latched = self.estop_latched or arm_latched
        out: list[Action] = []
        if self.estop_latched and not arm_latched:
            out += self._send_estop(now)  # pressed while the link was down, or the arm restarted
        check = "check the pose shown, then confirm it to power the servos"
        if self.estop_latched:
            self.message = "arm connected, E-stop still latched: reset, then confirm the pose"
        else:
            self.message = f"arm connected: {check}"
        out.append(Announce("connected", self.message))
        if restart_cause:
            self.message = f"{restart_words}; {check}"
            out.append(Announce("arm_restarted", restart_words, {"cause": restart_cause}))
        return out

    def link_down(self, why: str) -> list[Action]:
        """The link is lost: the program ends, motion is dropped (never replayed)."""
        if self.link is Link.LOST:  # a reconnect attempt failed again: keep the first message
            return []
        persist = self.pose_to_persist()
        self.link = Link.LOST
        self.epoch += 1
        had = self._drop_motion()
        self.confirmed = False
        self.arm_angles = None
        self.message = f"link lost ({why}); motion dropped" if had else f"link lost ({why})"
        return [AbortProgram(f"link lost: {why}"), *persist, Announce("link_lost", self.message)]

    def status(self, now: float, state: str | None, angles: Sequence[float]) -> list[Action]:
        """A status report of the arm (``state``, 6 angles)."""
        if len(angles) < 6:
            return []
        self.arm_state = state
        self.status_at = now
        out: list[Action] = []
        if self.estop_latched and state != "Stop":
            out += self._send_estop(now, repeat=True)  # the arm missed the '!' (or restarted)
        if state == "Limp":  # no pulses yet: its angles are boot defaults, not the arm's pose
            self.arm_angles = None
            if self.confirmed and now - self.confirmed_at > self.config.limp_grace_s:
                self._drop_motion()
                self.confirmed = False
                self.message = "the arm restarted (servos limp): confirm the pose again"
            return out
        self.arm_angles = list(angles)
        moving = self.motion is not None or self.halting
        if (self.resync or not moving) and state not in ("Move", "Jog"):
            # at rest the arm's report is the truth: the next move starts from it
            self.q, self.g = np.array(angles[:5], float), float(angles[5])
            self.resync = False
        if state == "Stop" and not self.estop_latched:
            out += self._latch("the arm reports an E-stop (Stop); reset to continue")
        return out

    def command_failed(self, code: int, detail: str = "") -> list[Action]:
        """The arm refused a streamed command (``error:N``)."""
        if code == Err.STOPPED:
            if self.estop_latched:
                return []
            return self._latch(f"the arm is E-stopped (error:{code}); reset to continue")
        self._drop_motion()
        if code == Err.NOT_POWERED:
            self.confirmed = False
            self.message = f"the arm's servos are not powered (error:{code}): confirm the pose"
        else:
            self.resync = True
            self.message = f"the arm refused a setpoint: error:{code} {detail}"
        return []
