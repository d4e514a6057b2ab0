"""The motion controller: the async shell around the safety core, and the only writer of
motion to the serial link.

What may move and when is decided by :class:`~app.server.safety_core.SafetyCore` (mode,
E-stop latch, confirmation, active motion, deadman, link state, program); this shell feeds
it events (requests, link events, arm statuses, the 50 Hz tick, the deadman timer) and
carries out the actions it returns: ``J`` setpoints, ``H``, the realtime ``!``, announcements,
aborting the program, saving the pose. It owns the link, the control lock and the loop;
``moves.py`` plans the moves (straight lines in a worker thread), ``pose_memory.py`` keeps the
last pose across restarts.

Safe power-up: hobby servos have no feedback and jump to their first pulse, so after every
(re)connect the controller starts from the pose the arm reports (when it is already powered)
or the last saved pose, stays ``unconfirmed`` until :meth:`confirm` sends ``P <pose>``, and
runs the first move after that at reduced speed.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable, Coroutine, Sequence
from typing import Any

import numpy as np

from app.link import probe
from app.link.driver import CommandRefused, LinkDown, LinkEvent
from app.link.protocol import ArmStatus, Err, restart_words
from app.listeners import Listeners

from . import motion, moves
from .errors import Refusal
from .motion import JogCaps, JogSpec, PlanError, PlanSteps
from .pose_memory import PoseMemory
from .safety_core import (
    AbortProgram,
    Action,
    Announce,
    Clear,
    Config,
    Deadman,
    Gripper,
    Halt,
    Kind,
    PersistLatch,
    PersistPose,
    PowerUp,
    QuerySettings,
    Refuse,
    SafetyCore,
    SendEstop,
    Setpoint,
    SettingLine,
    Ticket,
    rounded,
)
from .security import ControlLock
from .settings import Settings
from .writer import LinkWriter
from .zones import Guard, zones_of

log = logging.getLogger("armpendant.controller")
_events_log = logging.getLogger("armpendant.events")  # `serve` prints it at INFO
_EVENT_LEVELS = {"estop": logging.WARNING, "link_lost": logging.WARNING,
                 "arm_restarted": logging.WARNING}  # fmt: skip

# the arm's error:N -> (API code, HTTP status, what to do)
ARM_REFUSALS = {
    Err.LIMIT: ("joint_limit", 422, "the arm's own limits are tighter ($L): stay inside them"),
    Err.STOPPED: ("estop_latched", 409, "E-stop is latched: reset first"),
    Err.NOT_POWERED: ("not_confirmed", 409, "the servos are not powered: confirm the pose"),
    Err.SPEED: ("validation", 422, "speed out of range"),
    Err.BUSY: (
        "arm_busy",
        409,
        "the arm is still moving or easing a trim in: send it again when the arm is at rest",
    ),
}


def _waits(action: Action) -> bool:
    """A command whose answer the caller waits for (a halt, a line the arm must take)."""
    if isinstance(action, (Halt, Gripper)):
        return not action.fire_and_forget if isinstance(action, Halt) else action.wait
    return isinstance(action, (Clear, PowerUp, SettingLine, QuerySettings))


class MotionController:
    def __init__(
        self, robot, link, store, *, settings: Settings, link_factory: Callable | None = None
    ) -> None:
        self._link_factory = link_factory  # (port, baud) -> a new link, for switch_link
        self.robot, self.link, self.store, self.settings = robot, link, store, settings
        self._writer = LinkWriter(lambda: self.link)  # the only writer of the link
        self.lock = ControlLock()
        self.names: dict[str, str] = {}
        self.caps = JogCaps(joint_fraction=settings.jog_fraction, tcp_max=settings.jog_tcp_max_mm_s)
        self.program_info: Callable[[], dict | None] | None = None  # set by the program runner
        self.runner = None  # the ProgramRunner: aborted on E-stop and on a lost link
        self.memory = PoseMemory(store, robot)
        self.guard = Guard(robot, zones_of(robot, settings.keepout))
        self.bringup = None  # the bring-up wizard (bringup.BringUp): trims, captured limits
        q, g = self.memory.load()
        self.core = SafetyCore(
            Config(
                deadman_s=settings.deadman_s,
                stream_hz=settings.stream_hz,
                ease_percent=settings.ease_percent,
            ),
            q=q,
            gripper=g,
            jog_step=self._jog_increment,
            limits=self._limit_violations,
            speed_percent=settings.default_speed_percent,
            keepout=self.guard.reason if self.guard.active else None,
            keepout_hold=self.guard.hold,
            latched=self.memory.load_latch(),
        )
        self._halt_sent_at = 0.0  # wall time the last H was handed to the link
        self._status_event = asyncio.Event()
        self._seq = 0
        self._listeners: Listeners[dict] = Listeners("state")
        self._event_listeners: Listeners[dict] = Listeners("event")
        self._idle = asyncio.Event()
        self._idle.set()
        self._task: asyncio.Task | None = None
        self._sends: set[asyncio.Task] = set()
        self._remove_link_listener: Callable[[], None] | None = None

    # --- lifecycle ---------------------------------------------------------------------

    async def start(self) -> None:
        self._remove_link_listener = self.link.add_listener(self._on_link_event)
        if self.link.state == "connected":
            self._on_connected()
        self._task = asyncio.create_task(self._loop(), name="motion-loop")

    async def close(self) -> None:
        if self._task:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._remove_link_listener:
            self._remove_link_listener()
        self._act(self.core.pose_to_persist())
        await asyncio.to_thread(self.memory.close)  # the last pose is in the store after this

    # --- what others read --------------------------------------------------------------

    @property
    def mode(self) -> str:
        return str(self.core.mode)

    @property
    def estop_latched(self) -> bool:
        return self.core.estop_latched

    @property
    def confirmed(self) -> bool:
        return self.core.confirmed

    @property
    def speed_percent(self) -> int:
        return self.core.speed_percent

    @property
    def message(self) -> str | None:
        return self.core.message

    @property
    def joints(self) -> np.ndarray:
        return self.core.joints

    @property
    def setpoint(self) -> np.ndarray:
        """The joints last commanded (what a captured limit is taken from)."""
        return self.core.q.copy()

    @property
    def target(self) -> tuple[np.ndarray, float]:
        """Where the arm is going: joints and gripper."""
        return self.core.target.copy(), float(self.core.target_g)

    def activity(self) -> str:
        """What keeps the arm busy now: "program", "planning", the motion's kind ("move",
        "step", "jog") or "idle"."""
        core = self.core
        if core.program_active:
            return "program"
        if core.planning:
            return "planning"
        return str(core.motion.kind) if core.motion is not None else "idle"

    @property
    def gripper(self) -> float:
        return self.core.gripper

    def program_event(self, what: str) -> None:
        """The program runner's events for the core: ``check`` (may one start?), ``begin``,
        ``end``; a refusal is raised."""
        core = self.core
        events = {"check": core.program_check, "begin": core.program_begin}
        if what == "end":
            core.program_end()
            return
        self._act(events[what]())

    def program_port(self) -> ProgramPort:
        return ProgramPort(self)

    # --- listeners ---------------------------------------------------------------------

    def add_listener(self, cb: Callable[[dict], None]) -> Callable[[], None]:
        """``cb(state_dict)`` at the state rate, in the event loop."""
        return self._listeners.add(cb)

    def add_event_listener(self, cb: Callable[[dict], None]) -> Callable[[], None]:
        """``cb({"type": "event", "event", "message", ...})`` for takeover, estop, faults."""
        return self._event_listeners.add(cb)

    def announce(self, event: str, message: str, **extra) -> None:
        # one line per event in the server's output: who and why are in the message
        _events_log.log(_EVENT_LEVELS.get(event, logging.INFO), "%s: %s", event, message)
        msg = {"type": "event", "event": event, "message": message, "time": time.time(), **extra}
        self._event_listeners.notify(msg)

    # --- the state ---------------------------------------------------------------------

    def _program(self) -> dict | None:
        if self.program_info is None:
            return None
        try:
            return self.program_info()
        except Exception:
            log.exception("program_info failed")
            return None

    def display_mode(self, program: dict | None) -> str:
        mode = self.mode
        if program and mode in ("idle", "moving"):
            return "paused" if program.get("state") == "paused" else "playing"
        return mode

    def snapshot(self) -> dict:
        core = self.core
        q = core.joints
        pos, ypr = self.robot.pose(q)
        program = self._program()
        info = self.link.info
        return {
            "type": "state",
            "seq": self._seq,
            "time": time.time(),
            "mode": self.display_mode(program),
            "joints": rounded(q),
            "gripper": round(core.gripper, 1),
            "target": rounded(core.target),
            "target_gripper": round(float(core.target_g), 1),
            # pitch: the tool pitch the jog and IK use (YPR's pitch is the paper's angle)
            "tcp": {
                "position": rounded(pos),
                "ypr": rounded(ypr),
                "pitch": round(float(self.robot.tool_pitch(q)), 3),
            },
            "speed_percent": core.speed_percent,
            "estop": core.estop_latched,
            "confirmed": core.confirmed,
            "link": {
                "status": self.link.state,
                "port": self.link.url,
                "baud": self.link.baud,
                "firmware": f"{info.firmware} {info.version}" if info is not None else None,
                "protocol": info.protocol if info is not None else None,
                # why the link is not up, in words with what to do (None while connected)
                "problem": None if self.link.state == "connected" else self.link.last_error or None,
                "arm_state": core.arm_state,
            },
            "control": self.lock.snapshot(),
            "bringup": self.bringup.ghost() if self.bringup is not None else None,
            "program": program,
            "message": core.message,
        }

    def _publish(self) -> None:
        if not self._listeners:
            return
        self._seq += 1
        self._listeners.notify(self.snapshot())

    # --- carrying out the core's actions -------------------------------------------------

    def _act(self, actions: Sequence[Action]) -> Coroutine[Any, Any, None] | None:
        """Carry out ``actions`` in order, now; from the first command that waits for the
        arm (a halt, a line whose answer matters) on, the rest is in the coroutine returned
        (await it, or :meth:`_fire` it)."""
        for i, action in enumerate(actions):
            if _waits(action):
                return self._do(list(actions[i:]))
            self._act_one(action)
        self._sync_idle()
        return None

    async def _do(self, actions: Sequence[Action]) -> list[Any]:
        """Carry out ``actions`` in order, waiting for each command that waits for the arm;
        returns the answers of the awaited lines. Awaited directly, a wire command's line
        is on the link before anything else runs on the loop (see ``writer.py``)."""
        answers: list[Any] = []
        for i, action in enumerate(actions):
            if isinstance(action, Halt) and not action.fire_and_forget:
                self._sync_idle()
                await self._halt_arm(action)
                await self._do([*self.core.halt_done(), *actions[i + 1 :]])
                return answers
            if _waits(action):
                answers.append(await self._wire(action))
            else:
                self._act_one(action)
        self._sync_idle()
        return answers

    async def _wire(self, action: Action) -> Any:
        """One wire command whose answer the caller waits for; a refusal says what failed."""
        if isinstance(action, Gripper):
            await self._command(self._writer.send(action), "the gripper command (G)")
            self.core.gripper_done(action.angle)
            return None
        if isinstance(action, Clear):
            return await self._command(self._writer.send(action), "the latch clear ($X)")
        if isinstance(action, PowerUp):
            await self._command(self._writer.send(action), "the power-up pose (P)")
            for v in action.speeds:  # sticky J speed: the arm tracks our profile, not its own
                try:
                    await self._writer.tracking_speed(action, v)
                    break
                except (CommandRefused, LinkDown) as exc:
                    log.info("F %s refused: %r", v, exc)
            return None
        if isinstance(action, SettingLine):
            try:
                return await self._command(self._writer.send(action), f"{action.line!r}")
            finally:
                self.core.setting_done()
        assert isinstance(action, QuerySettings)
        return await self._command(self._writer.send(action), "the settings query ($S)")

    def _act_now(self, actions: Sequence[Action]) -> None:
        """From a callback (link event, timer): the halt part runs as a task."""
        coro = self._act(actions)
        if coro is not None:
            self._fire(coro)

    def _act_one(self, action: Action) -> None:
        if isinstance(action, (Setpoint, Gripper)):  # a move's gripper: fired alongside
            self._fire(self._writer.send(action))
        elif isinstance(action, SendEstop):
            try:
                self._writer.estop(action)
            except Exception as exc:  # still latched here: nothing moves until reset
                log.warning("estop write failed: %r", exc)
        elif isinstance(action, Halt):  # fire_and_forget: a setpoint refused before sending
            self._fire(self._writer.send(action))
        elif isinstance(action, Announce):
            extra = dict(action.extra)
            if action.client_id is not None:
                extra["tag"] = self.lock.tag_of(action.client_id)
            if action.stamp_halt:
                extra["halted_at"] = self._halt_sent_at
            self.announce(action.event, action.message, **extra)
        elif isinstance(action, AbortProgram):
            if self.runner is not None:
                try:
                    self.runner.abort(action.why)
                except Exception:
                    log.exception("aborting the program failed")
        elif isinstance(action, PersistPose):
            try:
                self.memory.save(action.pose, force=action.force)
            except Exception:  # the latch holds even if the pose could not be saved
                log.exception("saving the pose failed")
        elif isinstance(action, PersistLatch):
            try:
                self.memory.save_latch(action.latched, action.message)
            except Exception:  # latched in the core whatever the store does
                log.exception("keeping the E-stop latch failed")
        elif isinstance(action, Deadman):
            asyncio.get_running_loop().call_at(action.due, self._deadman_due, action.jog)
        elif isinstance(action, Refuse):
            raise action.error()

    def _sync_idle(self) -> None:
        """Idle: no motion and no halt in flight (a stop returns once the arm has stopped)."""
        if self.core.motion is None and not self.core.halting:
            self._idle.set()
        else:
            self._idle.clear()

    def _fire(self, coro) -> None:
        task = asyncio.ensure_future(coro)
        self._sends.add(task)
        task.add_done_callback(self._sent)

    def _sent(self, task: asyncio.Task) -> None:
        self._sends.discard(task)
        if task.cancelled():
            return
        exc = task.exception()
        if exc is None or isinstance(exc, LinkDown):
            return  # a lost link is handled by its own event
        if isinstance(exc, CommandRefused):
            self._act_now(self.core.command_failed(exc.code, exc.detail))
        else:
            log.warning("serial command failed: %r", exc)
            self.core.message = f"serial command failed: {exc!r}"

    def _deadman_due(self, jog: int) -> None:
        """The deadman timer (asyncio's clock is ``time.monotonic``): the ``H`` goes out
        within a loop iteration of the last heartbeat + the deadman time."""
        self._act_now(self.core.deadman(time.monotonic(), jog))

    def _jog_increment(self, q, spec, dt, percent, ramp):
        return motion.jog_increment(self.robot, q, spec, dt, percent, self.caps, ramp)

    def _limit_violations(self, q) -> list[str]:
        return motion.limit_violations(self.robot, q)

    def use_robot(self, robot) -> None:
        """The robot every check, plan and IK uses from now on: the robot file's, narrowed by
        what the bring-up captured (its limits, its gripper angles)."""
        self.robot = robot

    # --- link events -------------------------------------------------------------------

    def _on_link_event(self, event: ArmStatus | LinkEvent) -> None:
        if isinstance(event, ArmStatus):
            self._status_event.set()
            self._act_now(self.core.status(time.monotonic(), event.state, event.angles))
        elif event.kind == "connected":
            self._on_connected()
        elif event.kind == "lost":
            self._act_now(self.core.link_down(event.message or "link lost"))

    def _on_connected(self) -> None:
        status = self.link.status
        cause = self.link.take_restart()
        self._act_now(
            self.core.link_up(
                time.monotonic(),
                arm_state=status.state if status is not None else None,
                angles=status.angles if status is not None else None,
                saved=self.memory.load(),
                restart_cause=cause,
                restart_words=restart_words(cause) if cause else "",
            )
        )
        if self.bringup is not None:  # a new board gets the saved trims and limits back
            self.bringup.link_up()

    # --- the loop ----------------------------------------------------------------------

    async def _loop(self) -> None:
        period = 1.0 / self.settings.state_hz
        next_t = time.monotonic()
        while True:
            try:
                self._act_now(self.core.tick(time.monotonic()))
                self._expire_control()
                self._publish()
                self._act(self.core.pose_to_persist(force=False))
            except Exception:  # keep the loop alive whatever one tick did
                log.exception("control tick failed")
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind (stalled loop): do not burst
                next_t = time.monotonic()
                delay = 0
            await asyncio.sleep(max(0.0, delay))

    async def _halt_arm(self, halt: Halt) -> None:
        """``H``, then a fresh status, so the state shows where the arm really stopped."""
        if self.link.state != "connected":
            return
        try:
            self._status_event.clear()
            self._halt_sent_at = time.time()
            await self._writer.send(halt)
            with contextlib.suppress(LinkDown):
                await self._writer.status_query(halt)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._status_event.wait(), 0.3)
        except Exception as exc:  # the link may be gone; the state is already safe
            log.warning("halt failed: %r", exc)

    # --- checks ------------------------------------------------------------------------

    def remember_name(self, client_id: str, name: str | None) -> None:
        """The human label a client sent (X-Client-Name or hello), shown as owner_name."""
        if name:
            if len(self.names) > 1000:
                self.names.clear()
            self.names[client_id] = name[:64]

    def check_control(self, client_id: str, name: str | None = None) -> None:
        """Refusal unless ``client_id`` holds control (the first to ask gets it); the core
        learns who holds it, and refuses anyone else's motion and settings itself."""
        try:
            self.lock.ensure(client_id, name or self.names.get(client_id))
        finally:
            self._sync_control()

    def _sync_control(self) -> None:
        self._act(self.core.control(self.lock.owner))

    def check_motion(
        self, client_id: str, *, program: bool = False, idle_only: bool = True, what: str
    ) -> None:
        """Refusal unless ``client_id`` may start a motion now (early, before a plan; the
        core decides again when the motion starts)."""
        self.check_control(client_id)
        refused = self.core.check_motion(
            program=program, idle_only=idle_only, what=what, client_id=client_id
        )
        self._act(refused)

    def _percent(self, requested: float | None) -> float:
        pct = self.core.percent(requested)
        if isinstance(pct, Refuse):
            raise pct.error()
        return pct

    async def _behind_stop(self) -> None:
        """The stop wins: a motion asked for while a stop's ``H`` is unacknowledged waits
        behind the ack (the core refuses it while the stop is under way)."""
        if self.core.halting:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._idle.wait(), 2.0)

    def check_setting(self, client_id: str, what: str) -> None:
        """Refusal unless ``client_id`` may change a setting now (early; the core decides
        again when the line goes out)."""
        self.check_control(client_id)
        self._act(self.core.setting_check(client_id=client_id, what=what))

    async def setting(self, line: str, client_id: str | None) -> list[str]:
        """A settings line for the arm's EEPROM (``$T``, ``$L``, ``$E``): the core decides
        (a 409 saying which state allows it, nothing sent) and the line goes out at once.
        ``client_id`` None: the server's own reconnect."""
        if client_id is not None:
            self.check_control(client_id)
        answers = await self._do(self.core.setting(line, client_id=client_id))
        return answers[0] if answers else []

    async def settings_query(self, client_id: str | None) -> list[str]:
        """The arm's EEPROM settings (``$S``), when a setting may follow."""
        answers = await self._do(self.core.settings_query(client_id=client_id))
        return answers[0] if answers else []

    async def _command(self, coro, what: str) -> Any:
        """Await one link command; its failure becomes a Refusal that says what happened."""
        try:
            return await coro
        except CommandRefused as exc:
            refusal = ARM_REFUSALS.get(exc.code, ("refused", 409, "see docs/protocol.md"))
            raise Refusal(
                refusal[0],
                f"the arm refused {what}: error:{exc.code} {exc.detail}; {refusal[2]}",
                status=refusal[1],
            ) from None
        except Exception as exc:
            raise Refusal(
                "link_down",
                f"{what} failed: {exc!r}; check the link",
                allowed={"link": self.link.state},
                status=503,
            ) from None

    # --- moves -------------------------------------------------------------------------

    async def move_joints(
        self,
        joints,
        *,
        gripper: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
        program: bool = False,
    ) -> dict:
        await self._behind_stop()
        self.check_motion(client_id, program=program, what="moving")
        pct = self._percent(speed_percent)
        grip = None
        if gripper is not None:
            moves.check_gripper(self.robot, gripper)
            grip = (self.gripper, float(gripper))
        traj = moves.joint_move(self.robot, self.core.q, joints, pct, grip)
        target_g, grip_speed = None, 0.0
        if grip is not None and abs(grip[1] - grip[0]) > 0.05:
            target_g = grip[1]
            grip_speed = max(1.0, abs(grip[1] - grip[0]) / max(traj.duration, 1e-3))
            grip_speed = min(grip_speed, self.robot.gripper.max_speed_dps)
        ticket = await self._check_path(traj, program=program, what="moving", client_id=client_id)
        await self._do(
            self.core.begin(
                time.monotonic(),
                traj,
                kind=Kind.MOVE,
                client_id=client_id,
                program=program,
                target_g=target_g,
                gripper_speed=grip_speed,
                ticket=ticket,
            )
        )
        return {"duration": round(traj.duration, 3), "target": rounded(traj.target)}

    async def move_path(
        self,
        times,
        joints,
        *,
        speed_percent: float | None = None,
        client_id: str,
        program: bool = False,
    ) -> dict:
        """Replay a recorded joint path with its timing at ``speed_percent`` (25..200 % of
        the recording, default 100), from its first sample (where the arm must be). The speed
        override does not scale it (the recording was jogged at the override of its time);
        the slow first move after a confirm caps it as it caps every move."""
        await self._behind_stop()
        self.check_motion(client_id, program=program, what="moving")
        pct = 100.0 if speed_percent is None else float(speed_percent)
        if not self.core.eased:
            pct = min(pct, self.core.config.ease_percent)
        # planned in a worker under the core's plan ticket, as a straight line is: no other
        # motion starts meanwhile, and begin() refuses a plan a stop or a move made stale
        ticket = self.core.plan_begin(program=program, what="moving", client_id=client_id)
        if isinstance(ticket, Refuse):
            raise ticket.error()
        try:
            traj, runs_at = await asyncio.to_thread(
                moves.timed_path, self.robot, ticket.q0, times, joints, pct, self.guard
            )
        finally:
            self.core.plan_end()
        await self._do(
            self.core.begin(
                time.monotonic(),
                traj,
                kind=Kind.MOVE,
                client_id=client_id,
                program=program,
                ticket=ticket,
            )
        )
        return {
            "duration": round(traj.duration, 3),
            "target": rounded(traj.target),
            "speed_percent": round(runs_at, 1),
        }

    async def _check_path(self, traj, *, program: bool, what: str, client_id: str) -> Ticket | None:
        """A joint-interpolated path against the keep-out zones, in a worker (a sample per
        0.5 deg: up to some ms); no other motion may start meanwhile, and a stop in between
        makes the ticket stale (``begin`` refuses it)."""
        if not self.guard.active:
            return None
        ticket = self.core.plan_begin(program=program, what=what, client_id=client_id)
        if isinstance(ticket, Refuse):
            raise ticket.error()
        thing = "the jog step" if what == "jogging" else "the move"
        try:
            await asyncio.to_thread(
                moves.check_joint_path, self.guard, ticket.q0, traj.target, thing
            )
        finally:
            self.core.plan_end()
        return ticket

    async def disconnect_link(self, client_id: str) -> dict:
        """Let go of the arm's port (to flash it, or to use it from another program); the
        arm holds its pose. ``switch_link`` connects again."""
        self._check_switch(client_id)
        if self.link.state == "closed":
            return {"port": self.link.url, "status": "closed"}
        await self._detach_link("disconnected from the page or the API")
        self.announce("link_closed", f"the pendant let go of {self.link.url}")
        return {"port": self.link.url, "status": "closed"}

    def _check_switch(self, client_id: str) -> None:
        self.check_control(client_id)
        if self.core.program_active or self.core.motion is not None or self.core.planning:
            raise Refusal(
                "busy",
                "the arm is moving or a program runs: stop it before changing its port",
                {"actions": ["stop", "program/stop"]},
            )

    async def switch_link(self, port: str, baud: int, client_id: str) -> dict:
        """Drive the arm on another port or baud, without a restart: refused while anything
        moves or a program runs; a port that does not answer as the armpendant firmware is
        refused with the probe's words and the old link kept. The E-stop latch, the pose to
        confirm and control stay as they are (the new link comes up as a reconnect)."""
        self._check_switch(client_id)
        if self._link_factory is None:
            raise Refusal("unavailable", "this server cannot switch the arm's port", status=501)
        same = port == self.link.url and self.link.state != "closed"
        if same:
            await self._detach_link(f"reconnecting {port} at {baud} baud")
        if port != "sim":
            verdict = await asyncio.to_thread(probe.probe, port, baud)
            if not verdict.ok:
                if same:  # back to how it was, so the arm is not left without a link
                    await self._attach_link(self._link_factory(port, self.link.baud))
                raise Refusal(
                    verdict.problem or "no_arm",
                    f"{verdict.message}: {verdict.advice}" if verdict.advice else verdict.message,
                    {"port": port, "baud": baud, "problem": verdict.problem},
                    status=422,
                )
        if not same and self.link.state != "closed":
            await self._detach_link(f"switching to {port} at {baud} baud")
        await self._attach_link(self._link_factory(port, baud))
        self.announce("link_switched", f"the arm's port is now {port} at {baud} baud")
        return {"port": port, "baud": baud}

    async def _detach_link(self, why: str) -> None:
        if self._remove_link_listener:
            self._remove_link_listener()
            self._remove_link_listener = None
        await self.link.close()
        self._act_now(self.core.link_down(why))

    async def _attach_link(self, link) -> None:
        self.link = link
        self._remove_link_listener = link.add_listener(self._on_link_event)
        await link.start()

    async def move_linear(
        self,
        position,
        *,
        pitch: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
        program: bool = False,
    ) -> dict:
        await self._behind_stop()
        self.check_motion(client_id, program=program, what="moving")
        pct = self._percent(speed_percent)
        plan = moves.linear_move(self.robot, self.settings, position, pitch, pct, self.guard)
        return await self._run_linear(client_id, plan, Kind.MOVE, program=program)

    async def _run_linear(
        self, client_id: str, plan: Callable[[np.ndarray], PlanSteps], kind: Kind, program: bool
    ) -> dict:
        """Solve a straight-line plan (an IK per 2 mm: tens of ms) in a worker thread, so the
        state stream, heartbeats and an E-stop are served meanwhile. A stop, E-stop or fault
        in between abandons the plan; a plan from a stale pose never runs."""
        what = "jogging" if kind is Kind.STEP else "moving"
        ticket = self.core.plan_begin(program=program, what=what, client_id=client_id)
        if isinstance(ticket, Refuse):
            raise ticket.error()
        assert isinstance(ticket, Ticket)
        try:
            traj = await asyncio.to_thread(
                motion.run_plan, plan(ticket.q0), lambda: self.core.stale(ticket)
            )
        except PlanError as exc:
            raise moves.refuse(exc) from None
        finally:
            self.core.plan_end()
        self.check_control(client_id)
        await self._do(
            self.core.begin(
                time.monotonic(),
                traj,
                kind=kind,
                client_id=client_id,
                program=program,
                ticket=ticket,
                what=what,
            )
        )
        return {"duration": round(traj.duration, 3), "target": rounded(traj.target)}

    def plan_position_joints(self, position, pitch: float | None = None) -> np.ndarray:
        """Joint angles reaching ``position`` (nearest to now); Refusal if unreachable."""
        return moves.position_joints(self.robot, position, pitch, self.core.q, self.guard)

    async def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no move or jog is active; False on timeout."""
        try:
            await asyncio.wait_for(self._idle.wait(), timeout)
        except TimeoutError:
            return False
        return True

    # --- jogging -----------------------------------------------------------------------

    async def jog_start(self, spec: JogSpec, *, client_id: str) -> dict:
        """Start a continuous jog; it needs heartbeats. The first setpoint goes out now."""
        moves.check_spec(self.robot, spec)
        await self._behind_stop()
        self.check_control(client_id)
        await self._do(self.core.jog_start(time.monotonic(), time.time(), spec, client_id))
        return {"jog": spec.describe(), "deadman_ms": int(self.settings.deadman_s * 1000)}

    async def heartbeat(self, client_id: str, scale: float | None = None) -> bool:
        return self.core.heartbeat(time.monotonic(), time.time(), client_id, scale)

    async def jog_stop(self, client_id: str | None = None) -> bool:
        """Stop a jog at once (anyone may stop the arm)."""
        if not self.core.jogging:
            return False
        await self._do(self.core.jog_stop())
        return True

    async def client_gone(self, client_id: str) -> None:
        """A WebSocket closed: its jog stops at once."""
        await self._do(self.core.client_gone(client_id))

    async def jog_step(self, spec: JogSpec, *, client_id: str) -> dict:
        """A fixed step (deg or mm) at jog speed, TCP under the jog cap."""
        moves.check_spec(self.robot, spec)
        moves.check_step(spec)
        await self._behind_stop()
        self.check_motion(client_id, program=False, what="jogging")
        pct = self._percent(None)
        if spec.mode == "joint" or spec.axis == "pitch":
            traj = moves.step_joint(self.robot, self.caps, self.core.q, spec, pct)
            ticket = await self._check_path(
                traj, program=False, what="jogging", client_id=client_id
            )
            await self._do(
                self.core.begin(
                    time.monotonic(),
                    traj,
                    kind=Kind.STEP,
                    client_id=client_id,
                    what="jogging",
                    ticket=ticket,
                )
            )
            return {"duration": round(traj.duration, 3), "target": rounded(traj.target)}
        plan = moves.step_linear(self.robot, self.settings, self.caps, spec, pct, self.guard)
        return await self._run_linear(client_id, plan, Kind.STEP, program=False)

    # --- stop, estop, reset, confirm ----------------------------------------------------

    async def stop(self, client_id: str | None = None) -> None:
        """Stop motion where it is (not latched). Anyone may stop the arm."""
        await self._do(self.core.stop())

    async def estop(self, client_id: str | None = None) -> None:
        """E-stop: the realtime '!' goes out first, then the latch. Anyone, always; never
        raises. The latch is the core's: only :meth:`reset` clears it."""
        name = (
            (self.names.get(client_id) or f"client {self.lock.tag_of(client_id)}")
            if client_id
            else None
        )  # never the id: it is the client's secret
        try:
            self._act_now(self.core.estop(time.monotonic(), name))
        except Exception:  # latched in the core whatever an action did
            log.exception("carrying out the E-stop failed")

    async def reset(self, client_id: str) -> None:
        self.check_control(client_id)
        try:
            await self._do(self.core.reset_begin())
        except Refusal:
            self.core.reset_failed()
            raise
        self._act(self.core.reset_done(time.monotonic()))

    async def confirm(self, client_id: str) -> dict:
        """Power the servos at the pose shown (``P``); the first move after it runs slow."""
        self.check_control(client_id)
        top = [j.max_speed_dps for j in self.robot.joints]
        speeds = sorted({max(top), min(top)}, reverse=True)  # the first the arm takes
        pose = self.core.pose6()
        try:
            await self._do(self.core.confirm_begin(speeds))
        except Refusal:
            self.core.confirm_failed()
            raise
        self._act(self.core.confirm_done(time.monotonic()))
        if self.bringup is not None:  # settings a powered, unconfirmed arm had to wait for
            self.bringup.confirmed()
        return {"pose": pose}

    # --- speed, gripper, control -------------------------------------------------------

    async def set_speed(self, percent: float, client_id: str) -> int:
        self.check_control(client_id)
        self._act(self.core.set_speed(percent))
        return self.core.speed_percent

    async def set_gripper(self, angle: float, client_id: str, *, program: bool = False) -> dict:
        self.check_motion(client_id, program=program, idle_only=False, what="driving the gripper")
        moves.check_gripper(self.robot, angle)
        speed = self.robot.gripper.max_speed_dps * self._percent(None) / 100.0
        grip = self.core.gripper_request(angle, speed, client_id=client_id, program=program)
        await self._do(grip)
        return {"gripper": round(float(angle), 1)}

    async def control(self, action: str, client_id: str, name: str | None = None) -> dict:
        """Announcements name a client by its display name or its tag, never by its id."""
        name = name or self.names.get(client_id)
        me = name or f"client {self.lock.tag_of(client_id)}"
        if action == "acquire":
            try:
                self.lock.acquire(client_id, name)
            finally:
                self._sync_control()
        elif action == "release":
            released = self.lock.release(client_id)
            self._sync_control()
            if released:
                self.announce(
                    "released", f"{me} released control", previous=self.lock.tag_of(client_id)
                )
        elif action == "takeover":
            before = self.lock.snapshot()
            previous = self.lock.takeover(client_id, name)
            self._sync_control()
            if previous != client_id:
                await self._do(self.core.control_taken(client_id))
                was = before["owner_name"] or (previous and f"client {before['owner']}")
                self.announce(
                    "takeover",
                    f"{me} took control" + (f" from {was}" if previous else ""),
                    owner=self.lock.tag_of(client_id),
                    owner_name=name,
                    previous=before["owner"],
                    previous_name=before["owner_name"],
                )
        else:
            raise Refusal(
                "validation",
                f"unknown control action {action!r}",
                allowed={"actions": ["acquire", "release", "takeover"]},
                status=422,
            )
        return self.lock.view(client_id)

    def client_seen(self, client_id: str | None) -> None:
        """A request or a WebSocket message from ``client_id`` (keeps its control alive)."""
        self.lock.seen(client_id)

    def socket_opened(self, client_id: str) -> None:
        self.lock.socket_opened(client_id)

    def socket_closed(self, client_id: str) -> None:
        self.lock.socket_closed(client_id)

    def _expire_control(self) -> None:
        """Release control held by a client gone for the grace period (no socket, no
        request); a running program keeps its starter's control."""
        grace = self.settings.control_grace_s
        if grace <= 0 or self.lock.owner is None:
            return
        if self.lock.gone_for(time.monotonic()) <= grace:
            return
        if self.core.program_active:
            return
        gone = self.lock.snapshot()
        self.lock.release(self.lock.owner)
        self._sync_control()
        who = gone["owner_name"] or f"client {gone['owner']}"
        self.announce(
            "released",
            f"control released: {who} was gone for {grace:g} s (no connection, no request)",
            previous=gone["owner"],
            previous_name=gone["owner_name"],
            reason="gone",
        )


class ProgramPort:
    """What the program runner may do with the controller: its motion is the program's
    (the core refuses manual motion while a program runs, and program motion when none
    does), and it reads the flags it needs without building a state snapshot."""

    def __init__(self, ctl: MotionController) -> None:
        self._ctl = ctl

    @property
    def robot(self):
        return self._ctl.robot  # the bring-up may narrow it while a program waits

    @property
    def estop_latched(self) -> bool:
        return self._ctl.estop_latched

    @property
    def confirmed(self) -> bool:
        return self._ctl.confirmed

    @property
    def speed_percent(self) -> int:
        return self._ctl.speed_percent

    @property
    def gripper(self) -> float:
        return self._ctl.gripper

    def program_check(self) -> None:
        """Refusal unless a program may start now (latched, not confirmed, manual motion)."""
        self._ctl.program_event("check")

    def program_begin(self) -> None:
        self._ctl.program_event("begin")

    def program_end(self) -> None:
        self._ctl.program_event("end")

    async def move_joints(self, joints, **kw) -> dict:
        return await self._ctl.move_joints(joints, program=True, **kw)

    async def move_linear(self, position, **kw) -> dict:
        return await self._ctl.move_linear(position, program=True, **kw)

    async def move_path(self, times, joints, **kw) -> dict:
        return await self._ctl.move_path(times, joints, program=True, **kw)

    async def set_gripper(self, angle: float, client_id: str) -> dict:
        return await self._ctl.set_gripper(angle, client_id, program=True)

    def gripper_angle(self, action: str) -> float:
        """The open or closed angle: captured in the bring-up wizard, else the robot file's
        (the controller's robot carries either)."""
        g = self.robot.gripper
        return g.open_deg if action == "open" else g.closed_deg

    async def set_speed(self, percent: float, client_id: str) -> int:
        """A "set speed" step: the override from this step on (as ``PUT /speed``)."""
        return await self._ctl.set_speed(percent, client_id)

    async def wait_idle(self, timeout: float | None = None) -> bool:
        return await self._ctl.wait_idle(timeout)

    async def stop(self, client_id: str | None = None) -> None:
        await self._ctl.stop(client_id)
