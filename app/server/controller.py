"""The motion controller: the only writer of motion to the serial link.

Modes: unconfirmed, idle, jogging, moving, stopped (E-stop latched), fault (link lost or
arm fault); the state also shows playing / paused while a program runs.

A 50 Hz task streams the setpoints of the active move or jog as ``J`` lines (at the link's
stream rate: 50 Hz on USB, 20 Hz at 9600 baud), checks each against the joint limits first,
runs the hold-to-jog deadman and publishes the state to its listeners. Refusals raise
:class:`Refusal` with a message that says what is allowed.

Safe power-up: hobby servos have no feedback and jump to their first pulse, so after every
(re)connect the controller starts from the pose the arm reports (when it is already powered)
or the last saved pose, stays ``unconfirmed`` until :meth:`confirm` sends ``P <pose>``, and
runs the first move after that at reduced speed.

Split by job: this module holds the state, the loop, the link events, stop/E-stop/confirm and
the checks; ``moves.py`` plans joint and straight-line moves, ``jogging.py`` runs hold-to-jog
and steps, ``pose_memory.py`` keeps the last pose across restarts.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable

import numpy as np

from app.link.protocol import restart_words

from . import motion
from .errors import Refusal
from .jogging import ActiveJog, JogMixin
from .motion import JogCaps, PlanError, Trajectory
from .moves import MoveMixin
from .moves import rounded as _rounded
from .pose_memory import PoseMemory
from .security import ControlLock
from .settings import Settings

log = logging.getLogger("armpendant.controller")
_events_log = logging.getLogger("armpendant.events")  # `serve` prints it at INFO
_EVENT_LEVELS = {"estop": logging.WARNING, "link_lost": logging.WARNING,
                 "arm_restarted": logging.WARNING}  # fmt: skip

SETTLE_TIMEOUT_S = 1.0
# the arm's error:N -> (API code, HTTP status, what to do)
ARM_REFUSALS = {
    4: ("joint_limit", 422, "the arm's own limits are tighter ($L): stay inside them"),
    7: ("estop_latched", 409, "E-stop is latched: reset first"),
    8: ("not_confirmed", 409, "the servos are not powered: confirm the pose"),
    9: ("validation", 422, "speed out of range"),
}


class MotionController(JogMixin, MoveMixin):
    def __init__(self, robot, link, store, *, settings: Settings) -> None:
        self.robot, self.link, self.store, self.settings = robot, link, store, settings
        self.lock = ControlLock()
        self.names: dict[str, str] = {}
        self.caps = JogCaps(joint_fraction=settings.jog_fraction, tcp_max=settings.jog_tcp_max_mm_s)
        self.mode = "unconfirmed"
        self.confirmed = False
        self.estop_latched = False
        self.speed_percent = int(settings.default_speed_percent)
        self.message: str | None = None
        self.program_info: Callable[[], dict | None] | None = None  # set by the program runner
        self.runner = None  # the ProgramRunner: aborted on E-stop and on a lost link
        self.memory = PoseMemory(store, robot)
        q, g = self.memory.load()
        self._q = q  # commanded joint setpoint (float, unrounded)
        self._g = g
        self._target, self._target_g = q.copy(), g
        self._arm_angles: list[float] | None = None
        self._arm_state: str | None = None
        self._traj: Trajectory | None = None
        self._traj_t0 = 0.0
        self._traj_tau, self._warp, self._traj_override = 0.0, 1.0, 100.0
        self._settle_t0: float | None = None
        self._status_at = 0.0
        self._jog: ActiveJog | None = None
        self._eased = True
        self._resync = False
        self._halting = False
        self._halt_sent_at = 0.0  # wall time the last H was handed to the link
        self._clearing = False  # a reset's $X is on its way: do not repeat the '!'
        self._estop_sent = 0.0  # monotonic time of the last '!' written
        self._estop_presses = 0
        self._planning = False  # a straight-line plan is being solved in a worker thread
        self._drops = 0  # counts stops, E-stops, faults: a plan made before one never runs
        self._lost = False
        self._status_event = asyncio.Event()
        self._confirmed_at = 0.0
        self._last_send = 0.0
        self._seq = 0
        self._listeners: list[Callable[[dict], None]] = []
        self._event_listeners: list[Callable[[dict], None]] = []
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
        self._persist_pose(force=True)
        await asyncio.to_thread(self.memory.close)  # the last pose is in the store after this

    # --- listeners ---------------------------------------------------------------------

    def add_listener(self, cb: Callable[[dict], None]) -> Callable[[], None]:
        """``cb(state_dict)`` at the state rate, in the event loop."""
        self._listeners.append(cb)
        return lambda: self._listeners.remove(cb) if cb in self._listeners else None

    def add_event_listener(self, cb: Callable[[dict], None]) -> Callable[[], None]:
        """``cb({"type": "event", "event", "message", ...})`` for takeover, estop, faults."""
        self._event_listeners.append(cb)
        return lambda: self._event_listeners.remove(cb) if cb in self._event_listeners else None

    def announce(self, event: str, message: str, **extra) -> None:
        # one line per event in the server's output: who and why are in the message
        _events_log.log(_EVENT_LEVELS.get(event, logging.INFO), "%s: %s", event, message)
        msg = {"type": "event", "event": event, "message": message, "time": time.time(), **extra}
        for cb in list(self._event_listeners):
            try:
                cb(msg)
            except Exception:  # a broken listener must not stop the controller
                log.exception("event listener failed")

    # --- state -------------------------------------------------------------------------

    @property
    def joints(self) -> np.ndarray:
        """Where the arm is: its reported commanded angles when idle, else our setpoint."""
        if (
            self._arm_angles is not None
            and self._traj is None
            and self._jog is None
            and not self._halting
        ):
            return np.array(self._arm_angles[:5], float)
        return self._q.copy()

    @property
    def gripper(self) -> float:
        if self._arm_angles is not None and len(self._arm_angles) > 5:
            return float(self._arm_angles[5])
        return float(self._g)

    def _program(self) -> dict | None:
        if self.program_info is None:
            return None
        try:
            return self.program_info()
        except Exception:
            log.exception("program_info failed")
            return None

    def display_mode(self, program: dict | None) -> str:
        if program and self.mode in ("idle", "moving"):
            return "paused" if program.get("state") == "paused" else "playing"
        return self.mode

    def snapshot(self) -> dict:
        q = self.joints
        tcp = None
        try:
            pos, ypr = self.robot.pose(q)
            tcp = {"position": _rounded(pos), "ypr": _rounded(ypr)}
            tcp["pitch"] = round(motion.tcp_pitch(self.robot, q), 3)  # the jog's and IK's pitch
        except Exception:  # a model without FK still reports joints
            tcp = None
        program = self._program()
        info = getattr(self.link, "info", None)
        firmware = None
        if info is not None:
            fw = getattr(info, "firmware", None) or getattr(info, "fw", None)
            ver = getattr(info, "version", None)
            firmware = f"{fw} {ver}" if fw and ver else (fw or str(info))
        return {
            "type": "state",
            "seq": self._seq,
            "time": time.time(),
            "mode": self.display_mode(program),
            "joints": _rounded(q),
            "gripper": round(self.gripper, 1),
            "target": _rounded(self._target),
            "target_gripper": round(float(self._target_g), 1),
            "tcp": tcp,
            "speed_percent": self.speed_percent,
            "estop": self.estop_latched,
            "confirmed": self.confirmed,
            "link": {
                "status": self.link.state,
                "port": self.settings.serial,
                "baud": self.settings.baud,
                "firmware": firmware,
                "arm_state": self._arm_state,
            },
            "control": self.lock.snapshot(),
            "program": program,
            "message": self.message,
        }

    def _publish(self) -> None:
        if not self._listeners:
            return
        self._seq += 1
        state = self.snapshot()
        for cb in list(self._listeners):
            try:
                cb(state)
            except Exception:
                log.exception("state listener failed")

    # --- link events -------------------------------------------------------------------

    def _on_link_event(self, event) -> None:
        kind = getattr(event, "kind", None)
        if kind is None:
            self._on_status(event)
        elif kind == "connected":
            self._on_connected()
        elif kind == "lost":
            self._on_lost(getattr(event, "message", "") or "link lost")

    def _on_connected(self) -> None:
        self._lost = False
        status = getattr(self.link, "status", None)
        self._drop_motion()
        if status is not None and status.state not in ("Limp", None):
            self._q = np.array(status.angles[:5], float)
            self._g = float(status.angles[5])
            self._arm_angles = list(status.angles)
            self._arm_state = status.state
        else:
            self._q, self._g = self.memory.load()
            self._arm_angles = None
        self._target, self._target_g = self._q.copy(), self._g
        self.confirmed = False
        # the latch is the server's: a reconnect or a power-cycled arm never clears it
        arm_latched = status is not None and status.state == "Stop"
        self.estop_latched = self.estop_latched or arm_latched
        if self.estop_latched and not arm_latched:
            self._send_estop()  # pressed while the link was down, or the arm restarted
        self.mode = "stopped" if self.estop_latched else "unconfirmed"
        self.message = "arm connected: check the pose shown, then confirm it to power the servos"
        if self.estop_latched:
            self.message = "arm connected, E-stop still latched: reset, then confirm the pose"
        self.announce("connected", self.message)
        take_restart = getattr(self.link, "take_restart", None)
        cause = take_restart() if take_restart else None
        if cause:  # the link came back from an arm that restarted: say so, in words
            words = restart_words(cause)
            self.message = f"{words}; check the pose shown, then confirm it to power the servos"
            self.announce("arm_restarted", words, cause=cause)

    def _abort_program(self, why: str) -> None:
        if self.runner is not None:
            try:
                self.runner.abort(why)
            except Exception:
                log.exception("aborting the program failed")

    def _on_lost(self, why: str) -> None:
        if self._lost:  # a reconnect attempt failed again: keep the first message
            return
        self._lost = True
        self._abort_program(f"link lost: {why}")
        had_motion = self._drop_motion()
        self._persist_pose(force=True)
        self.confirmed = False
        self.mode = "fault"
        self._arm_angles = None
        self.message = f"link lost ({why}); motion dropped" if had_motion else f"link lost ({why})"
        self.announce("link_lost", self.message)

    def _on_status(self, status) -> None:
        angles = list(getattr(status, "angles", []) or [])
        if len(angles) < 6:
            return
        state = getattr(status, "state", None)
        self._arm_state = state
        self._status_at = time.monotonic()
        self._status_event.set()
        if self.estop_latched and state != "Stop":
            self._send_estop(repeat=True)  # the arm missed the '!' (or restarted): again
        if state == "Limp":  # no pulses yet: its angles are boot defaults, not the arm's pose
            self._arm_angles = None
            if self.confirmed and time.monotonic() - self._confirmed_at > 1.0:
                self._drop_motion()
                self.confirmed = False
                self.mode = "unconfirmed"
                self.message = "the arm restarted (servos limp): confirm the pose again"
            return
        self._arm_angles = angles
        moving = self._traj is not None or self._jog is not None or self._halting
        if (self._resync or not moving) and state not in ("Move", "Jog"):
            # at rest the arm's report is the truth: the next move starts from it
            self._q, self._g = np.array(angles[:5], float), float(angles[5])
            self._resync = False
        if state == "Stop" and not self.estop_latched:
            self._latch_estop("the arm reports an E-stop (Stop); reset to continue")
        elif state == "Fault" and self.mode != "fault":
            self._drop_motion()
            self.mode = "fault"
            self.message = "the arm reports a fault; reset to clear it"

    # --- the loop ----------------------------------------------------------------------

    async def _loop(self) -> None:
        period = 1.0 / self.settings.state_hz
        next_t = time.monotonic()
        while True:
            try:
                await self._tick(time.monotonic())
                self._expire_control()
                self._publish()
                self._persist_pose()
            except Exception:  # keep the loop alive whatever one tick did
                log.exception("control tick failed")
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:  # fell behind (stalled loop): do not burst
                next_t = time.monotonic()
                delay = 0
            await asyncio.sleep(max(0.0, delay))

    def _stream_due(self, now: float) -> bool:
        return now - self._last_send >= 1.0 / self.settings.stream_hz - 0.004

    async def _tick(self, now: float) -> None:
        if self._jog is not None:
            await self._tick_jog(now)
        elif self._traj is not None:
            self._tick_traj(now)

    def _tick_traj(self, now: float) -> None:
        traj = self._traj
        t = self._progress(now)
        if t >= traj.duration:
            self._settle(now, traj.target)
            return
        if self._stream_due(now):
            self._send_setpoint(traj.at(t))

    def _progress(self, now: float) -> float:
        """Time along the trajectory. Lowering the override mid-move slows it smoothly
        (a 0.3 s filter on the rate, so the deceleration stays gentle); raising it never
        runs a move faster than it was planned."""
        dt = max(0.0, now - self._traj_t0)
        self._traj_t0 = now
        want = min(1.0, self.speed_percent / max(self._traj_override, 1.0))
        self._warp += (want - self._warp) * min(1.0, dt / 0.3)
        self._traj_tau += dt * self._warp
        return self._traj_tau

    def _settle(self, now: float, target: np.ndarray) -> None:
        """Send the final setpoint, then finish once the arm reports it there (or 1 s on)."""
        if self._settle_t0 is None:
            if self._send_setpoint(target):
                self._settle_t0 = now
            return
        arm = self._arm_angles
        there = (
            arm is not None
            and self._status_at > self._settle_t0
            and float(np.abs(np.asarray(arm[:5]) - np.round(target, 1)).max()) <= 0.15
        )
        if there or now - self._settle_t0 > SETTLE_TIMEOUT_S:
            self._finish_motion()

    # --- sending -----------------------------------------------------------------------

    def _send_setpoint(self, q) -> bool:
        """Check and stream one J setpoint; on a limit violation stop everything instead."""
        q = np.asarray(q, float)
        bad = motion.limit_violations(self.robot, q)
        if bad:
            self._drop_motion()
            self.mode = "idle" if self.confirmed else self.mode
            self.message = f"setpoint refused before sending: {bad[0]}"
            self._fire(self.link.halt())
            return False
        self._q = q
        self._last_send = time.monotonic()
        self._fire(self.link.jog(_rounded(q)))
        return True

    def _fire(self, coro) -> None:
        task = asyncio.ensure_future(coro)
        self._sends.add(task)
        task.add_done_callback(self._sent)

    def _sent(self, task: asyncio.Task) -> None:
        self._sends.discard(task)
        if task.cancelled():
            return
        exc = task.exception()
        if exc is None:
            return
        code = getattr(exc, "code", None)
        if code == 7:
            self._latch_estop("the arm is E-stopped (error:7); reset to continue")
        elif code == 8:
            self._drop_motion()
            self.confirmed = False
            self.mode = "unconfirmed"
            self.message = "the arm's servos are not powered (error:8): confirm the pose"
        elif code is not None:
            self._drop_motion()
            self._resync = True
            self.mode = "idle" if self.confirmed else self.mode
            self.message = f"the arm refused a setpoint: error:{code} {getattr(exc, 'detail', '')}"
        elif type(exc).__name__ != "LinkDown":
            self.message = f"serial command failed: {exc!r}"

    def _drop_motion(self) -> bool:
        had = self._traj is not None or self._jog is not None
        self._drops += 1
        self._traj = None
        self._jog = None
        self._target, self._target_g = self._q.copy(), self._g
        self._idle.set()
        return had

    def _finish_motion(self) -> None:
        self._traj = None
        self._jog = None
        if self.mode in ("moving", "jogging"):
            self.mode = "idle"
        self._idle.set()
        self._persist_pose(force=True)

    def _persist_pose(self, force: bool = False) -> None:
        """Remember the pose (at most once a second unless ``force``) once it is confirmed:
        before that, the pose shown is a guess and must not overwrite the last real one."""
        if self.confirmed:
            self.memory.save([*_rounded(self.joints), round(self.gripper, 1)], force=force)

    # --- checks ------------------------------------------------------------------------

    def remember_name(self, client_id: str, name: str | None) -> None:
        """The human label a client sent (X-Client-Name or hello), shown as owner_name."""
        if name:
            if len(self.names) > 1000:
                self.names.clear()
            self.names[client_id] = name[:64]

    def check_control(self, client_id: str, name: str | None = None) -> None:
        self.lock.ensure(client_id, name or self.names.get(client_id))

    async def _command(self, coro, what: str) -> None:
        """Await one link command; its failure becomes a Refusal that says what happened."""
        try:
            await coro
        except Exception as exc:
            code = getattr(exc, "code", None)
            if code is None:
                raise Refusal(
                    "link_down",
                    f"{what} failed: {exc!r}; check the link",
                    allowed={"link": self.link.state},
                    status=503,
                ) from None
            refusal = ARM_REFUSALS.get(code, ("refused", 409, "see docs/protocol.md"))
            raise Refusal(
                refusal[0],
                f"the arm refused {what}: error:{code} {getattr(exc, 'detail', '')}; {refusal[2]}",
                status=refusal[1],
            ) from None

    def _check_link(self) -> None:
        if self.link.state != "connected":
            raise Refusal(
                "link_down",
                f"the arm is not connected (link {self.link.state}); wait for it to connect",
                allowed={"link": self.link.state},
                status=503,
            )

    def _check_can_move(self, client_id: str, *, idle_only: bool = True) -> None:
        self.check_control(client_id)
        if self.estop_latched:
            raise Refusal(
                "estop_latched",
                "E-stop is latched: POST /reset to clear it first",
                allowed={"actions": ["reset"]},
            )
        self._check_link()
        if not self.confirmed:
            raise Refusal(
                "not_confirmed",
                "the power-up pose is not confirmed: check it, then POST /confirm",
                allowed={"actions": ["confirm"], "pose": _rounded(self._q)},
            )
        if self.mode == "fault":
            raise Refusal(
                "link_down", "the arm is in fault: reset first", allowed={"actions": ["reset"]}
            )
        if idle_only and (self._traj is not None or self._jog is not None):
            raise Refusal(
                "busy",
                f"the arm is {self.mode}: wait for it or stop it first",
                allowed={"actions": ["stop", "jog_stop"]},
            )
        if idle_only and self._planning:
            raise Refusal(
                "busy",
                "another straight-line move is being planned: wait for it to start",
                allowed={"actions": ["stop"]},
            )

    def _percent(self, speed_percent: float | None) -> float:
        pct = float(self.speed_percent if speed_percent is None else speed_percent)
        if not 1 <= pct <= 100:
            raise Refusal(
                "validation",
                f"speed_percent {pct:g} is outside 1..100",
                allowed={"min": 1, "max": 100},
                status=422,
            )
        if not self._eased:
            pct = min(pct, self.settings.ease_percent)
        return pct

    @staticmethod
    def _refuse(exc: PlanError) -> Refusal:
        status = 422 if exc.code in ("joint_limit", "unreachable") else 409
        return Refusal(exc.code, exc.message, exc.allowed, status=status)

    def _begin(self, traj: Trajectory, mode: str) -> None:
        self._traj, self._traj_t0 = traj, time.monotonic()
        self._traj_tau, self._warp, self._traj_override = 0.0, 1.0, float(self.speed_percent)
        self._settle_t0 = None
        self._target = traj.target.copy()
        self.mode = mode
        self.message = None
        self._eased = True
        self._idle.clear()

    # --- halting -----------------------------------------------------------------------

    async def _halt_arm(self) -> None:
        """``H``, then a fresh status, so the state shows where the arm really stopped."""
        if self.link.state != "connected":
            return
        self._halting = True
        try:
            self._status_event.clear()
            self._halt_sent_at = time.time()
            await self.link.halt()
            with contextlib.suppress(Exception):
                await self.link.query_status()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._status_event.wait(), 0.3)
            if self._arm_angles is not None:
                self._q = np.array(self._arm_angles[:5], float)
                self._resync = False
        except Exception as exc:  # the link may be gone; the state is already safe
            log.warning("halt failed: %r", exc)
        finally:
            self._halting = False

    # --- stop, estop, reset ------------------------------------------------------------

    async def stop(self, client_id: str | None = None) -> None:
        """Stop motion where it is (not latched). Anyone may stop the arm."""
        had = self._traj is not None or self._jog is not None
        self._traj = self._jog = None
        self._resync = True
        await self._halt_arm()
        self._drop_motion()
        if self.mode in ("moving", "jogging"):
            self.mode = "idle"
        self.message = "stopped" if had else self.message

    def _latch_estop(self, message: str) -> None:
        self._abort_program(message)
        self._drop_motion()
        self.estop_latched = True
        self.mode = "stopped"
        self.message = message
        self._resync = True
        self.announce("estop", message)

    def _send_estop(self, repeat: bool = False) -> None:
        """Write the realtime '!' now if the link is up (a repeat at most every 0.2 s)."""
        now = time.monotonic()
        if repeat and (self._clearing or now - self._estop_sent < 0.2):
            return
        if self.link.state != "connected":
            return  # sent when the link comes back (_on_connected)
        self._estop_sent = now
        try:
            self.link.estop()
        except Exception as exc:  # still latched here: nothing moves until reset
            log.warning("estop write failed: %r", exc)

    async def estop(self, client_id: str | None = None) -> None:
        """E-stop: the realtime '!' goes out first, then the latch. Anyone, always; never
        raises. The latch is the server's: only :meth:`reset` clears it."""
        self._estop_presses += 1
        self._send_estop()
        if self.estop_latched:  # pressed again: the arm got its '!' again, no new event
            return
        name = (
            (self.names.get(client_id) or f"client {self.lock.tag_of(client_id)}")
            if client_id
            else None
        )
        who = f" by {name}" if name else ""  # never the id: it is the client's secret
        self._latch_estop(f"E-stop{who}: latched, reset to continue")
        try:
            self._persist_pose(force=True)
        except Exception:  # the latch holds even if the pose could not be saved
            log.exception("saving the pose on E-stop failed")

    async def reset(self, client_id: str) -> None:
        self.check_control(client_id)
        self._check_link()
        presses = self._estop_presses
        self._clearing = True
        try:
            await self._command(self.link.clear(), "the latch clear ($X)")
        finally:
            self._clearing = False
        if self._estop_presses != presses:  # pressed while the $X was on its way: it wins
            self._send_estop()
            raise Refusal(
                "estop_latched",
                "E-stop was pressed during the reset: still latched, reset again",
                allowed={"actions": ["reset"]},
            )
        self.estop_latched = False
        self._drop_motion()
        self._resync = True
        self.mode = "idle" if self.confirmed else "unconfirmed"
        self.message = "reset" if self.confirmed else "reset: confirm the power-up pose"

    async def confirm(self, client_id: str) -> dict:
        """Power the servos at the pose shown (``P``); the first move after it runs slow."""
        self.check_control(client_id)
        if self.estop_latched:
            raise Refusal(
                "estop_latched",
                "E-stop is latched: POST /reset first",
                allowed={"actions": ["reset"]},
            )
        self._check_link()
        pose = [*_rounded(self._q), round(float(self._g), 1)]
        await self._command(self.link.power_up(pose), "the power-up pose (P)")
        await self._set_tracking_speed()
        self.confirmed = True
        self._confirmed_at = time.monotonic()
        self._eased = False
        self._drop_motion()
        self.mode = "idle"
        self.message = "power-up pose confirmed"
        self._persist_pose(force=True)
        return {"pose": pose}

    async def _set_tracking_speed(self) -> None:
        """Sticky J speed: fast enough that the arm tracks our profile, not its own."""
        for v in sorted(
            {
                max(j.max_speed_dps for j in self.robot.joints),
                min(j.max_speed_dps for j in self.robot.joints),
            },
            reverse=True,
        ):
            try:
                await self.link.set_speed(round(v, 1))
                return
            except Exception as exc:
                log.info("F %s refused: %r", v, exc)

    # --- speed, gripper, control -------------------------------------------------------

    async def set_speed(self, percent: float, client_id: str) -> int:
        self.check_control(client_id)
        if not 1 <= percent <= 100:
            raise Refusal(
                "validation",
                f"speed {percent} is outside 1..100 %",
                allowed={"min": 1, "max": 100},
                status=422,
            )
        self.speed_percent = round(percent)
        return self.speed_percent

    def _check_gripper(self, angle: float) -> None:
        g = self.robot.gripper
        if not g.min_deg <= angle <= g.max_deg:
            raise Refusal(
                "joint_limit",
                f"gripper {angle:.1f} is outside {g.min_deg:.1f}..{g.max_deg:.1f}",
                allowed={"min": g.min_deg, "max": g.max_deg},
                status=422,
            )

    async def set_gripper(self, angle: float, client_id: str) -> dict:
        self._check_can_move(client_id, idle_only=False)
        self._check_gripper(angle)
        speed = self.robot.gripper.max_speed_dps * self._percent(None) / 100.0
        cmd = self.link.gripper(round(float(angle), 1), speed=round(max(speed, 1.0), 1))
        await self._command(cmd, "the gripper command (G)")
        self._target_g = float(angle)
        self._g = float(angle)
        return {"gripper": round(float(angle), 1)}

    async def control(self, action: str, client_id: str, name: str | None = None) -> dict:
        """Announcements name a client by its display name or its tag, never by its id."""
        name = name or self.names.get(client_id)
        me = name or f"client {self.lock.tag_of(client_id)}"
        if action == "acquire":
            self.lock.acquire(client_id, name)
        elif action == "release":
            if self.lock.release(client_id):
                self.announce(
                    "released", f"{me} released control", previous=self.lock.tag_of(client_id)
                )
        elif action == "takeover":
            before = self.lock.snapshot()
            previous = self.lock.takeover(client_id, name)
            if previous != client_id:
                if self._jog is not None and self._jog.client_id != client_id:
                    await self._halt_jog("jog stopped: control was taken over")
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
        if self.runner is not None and getattr(self.runner, "active", False):
            return
        gone = self.lock.snapshot()
        self.lock.release(self.lock.owner)
        who = gone["owner_name"] or f"client {gone['owner']}"
        self.announce(
            "released",
            f"control released: {who} was gone for {grace:g} s (no connection, no request)",
            previous=gone["owner"],
            previous_name=gone["owner_name"],
            reason="gone",
        )
