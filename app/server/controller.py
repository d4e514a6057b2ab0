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
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import motion
from .errors import Refusal
from .motion import JogCaps, JogSpec, PlanError, Trajectory
from .security import ControlLock
from .settings import Settings

log = logging.getLogger("armpendant.controller")

LAST_POSE_KEY = "last_pose"
PERSIST_EVERY_S = 1.0
SETTLE_TIMEOUT_S = 1.0
# the arm's error:N -> (API code, HTTP status, what to do)
ARM_REFUSALS = {
    4: ("joint_limit", 422, "the arm's own limits are tighter ($L): stay inside them"),
    7: ("estop_latched", 409, "E-stop is latched: reset first"),
    8: ("not_confirmed", 409, "the servos are not powered: confirm the pose"),
    9: ("validation", 422, "speed out of range"),
}


@dataclass
class ActiveJog:
    spec: JogSpec
    client_id: str
    started: float
    last_heartbeat: float


def _rounded(values) -> list[float]:
    return [round(float(v), 1) for v in values]


class MotionController:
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
        q, g = self._saved_pose()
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
        self._planning = False  # a straight-line plan is being solved in a worker thread
        self._drops = 0  # counts stops, E-stops, faults: a plan made before one never runs
        self._lost = False
        self._status_event = asyncio.Event()
        self._confirmed_at = 0.0
        self._last_send = 0.0
        self._last_persist = 0.0
        self._persisted: list[float] | None = None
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
            self._q, self._g = self._saved_pose()
            self._arm_angles = None
        self._target, self._target_g = self._q.copy(), self._g
        self.confirmed = False
        self.estop_latched = bool(status is not None and status.state == "Stop")
        self.mode = "stopped" if self.estop_latched else "unconfirmed"
        self.message = "arm connected: check the pose shown, then confirm it to power the servos"
        self.announce("connected", self.message)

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

    async def _tick_jog(self, now: float) -> None:
        jog = self._jog
        if now - jog.last_heartbeat > self.settings.deadman_s:
            ms = int(self.settings.deadman_s * 1000)
            await self._halt_jog(f"jog stopped: no heartbeat for {ms} ms (deadman)")
            self.announce("deadman", self.message, client_id=jog.client_id)
            return
        if not self._stream_due(now):
            return
        dt = min(now - self._last_send, 0.1)
        ramp = (now - jog.started) / 0.2
        q, reason = motion.jog_increment(
            self.robot, self._q, jog.spec, dt, self.speed_percent, self.caps, ramp
        )
        self._send_setpoint(q)
        if reason:
            await self._halt_jog(f"jog held: {reason}")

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

    def _saved_pose(self) -> tuple[np.ndarray, float]:
        home = np.array(self.robot.home, float)
        g = self.robot.gripper
        servo = getattr(g, "servo", None)
        grip = float(getattr(servo, "center_deg", g.open_deg))
        try:
            value = self.store.get_setting(LAST_POSE_KEY) if self.store else None
        except Exception:
            log.exception("reading last_pose failed")
            value = None
        if isinstance(value, str):
            with contextlib.suppress(ValueError):
                value = json.loads(value)
        if isinstance(value, dict):
            value = [*value.get("joints", []), value.get("gripper", grip)]
        try:
            vals = [float(v) for v in value]
            q = np.array(vals[:5], float)
            if len(q) == 5 and not motion.limit_violations(self.robot, q):
                return q, float(vals[5]) if len(vals) > 5 else grip
        except (TypeError, ValueError):
            pass
        return home, grip

    def _persist_pose(self, force: bool = False) -> None:
        if self.store is None or not self.confirmed:
            return
        now = time.monotonic()
        if not force and now - self._last_persist < PERSIST_EVERY_S:
            return
        pose = [*_rounded(self.joints), round(self.gripper, 1)]
        if pose == self._persisted:
            return
        self._last_persist = now
        try:
            self.store.set_setting(LAST_POSE_KEY, pose)
            self._persisted = pose
        except Exception:
            log.exception("saving last_pose failed")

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

    async def _plan_off_loop(self, client_id: str, plan: Callable[[np.ndarray], Trajectory]):
        """Solve a straight-line plan (an IK per 2 mm: tens of ms) in a worker thread, so the
        state stream, heartbeats and an E-stop are served meanwhile; then check again that
        the move may still start from where it was planned (an E-stop or stop in between
        wins, and a plan from a stale pose never runs)."""
        q0, drops = self._q.copy(), self._drops
        self._planning = True
        try:
            traj = await asyncio.to_thread(plan, q0)
        except PlanError as exc:
            raise self._refuse(exc) from None
        finally:
            self._planning = False
        self._check_can_move(client_id)
        if drops != self._drops:
            raise Refusal(
                "stopped",
                "the arm was stopped while this move was being planned; it was not started",
                allowed={"actions": ["move"]},
            )
        if not np.array_equal(q0, self._q):
            raise Refusal(
                "busy",
                "the arm moved while this move was being planned: send it again",
                allowed={"actions": ["move"]},
            )
        return traj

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

    # --- moves -------------------------------------------------------------------------

    async def move_joints(
        self,
        joints,
        *,
        gripper: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
    ) -> dict:
        self._check_can_move(client_id)
        q1 = np.asarray(joints, float)
        if q1.shape != (5,):
            raise Refusal("validation", "joints needs exactly 5 values", status=422)
        pct = self._percent(speed_percent)
        grip = None
        g_speed = None
        if gripper is not None:
            self._check_gripper(gripper)
            grip = (self.gripper, float(gripper))
            g_speed = self.robot.gripper.max_speed_dps * pct / 100.0
        vmax, amax = motion.joint_caps(self.robot, pct)
        try:
            traj = motion.plan_joint_move(
                self.robot, self._q, q1, vmax, amax, gripper=grip, gripper_speed=g_speed
            )
        except PlanError as exc:
            raise self._refuse(exc) from None
        if grip is not None and abs(grip[1] - grip[0]) > 0.05:
            speed = max(1.0, abs(grip[1] - grip[0]) / max(traj.duration, 1e-3))
            self._target_g = grip[1]
            self._fire(
                self.link.gripper(
                    round(grip[1], 1), speed=round(min(speed, self.robot.gripper.max_speed_dps), 1)
                )
            )
        self._begin(traj, "moving")
        return {"duration": round(traj.duration, 3), "target": _rounded(traj.target)}

    async def move_linear(
        self,
        position,
        *,
        pitch: float | None = None,
        speed_percent: float | None = None,
        client_id: str,
    ) -> dict:
        self._check_can_move(client_id)
        pct = self._percent(speed_percent)
        vmax, amax = motion.joint_caps(self.robot, pct)

        def plan(q0: np.ndarray) -> Trajectory:
            return motion.plan_linear_move(
                self.robot,
                q0,
                position,
                pitch,
                vmax,
                amax,
                v_lin=self.settings.linear_max_mm_s * pct / 100.0,
                a_lin=self.settings.linear_max_mm_s2 * pct / 100.0,
            )

        traj = await self._plan_off_loop(client_id, plan)
        self._begin(traj, "moving")
        return {"duration": round(traj.duration, 3), "target": _rounded(traj.target)}

    def plan_position_joints(self, position, pitch: float | None = None) -> np.ndarray:
        """Joint angles reaching ``position`` (nearest to now); Refusal if unreachable."""
        sol = motion.ik_near(self.robot, position, pitch, self._q)
        if sol is None:
            raise self._refuse(motion.unreachable(self.robot, position, pitch))
        return sol

    async def wait_idle(self, timeout: float | None = None) -> bool:
        """Wait until no move or jog is active; False on timeout."""
        try:
            await asyncio.wait_for(self._idle.wait(), timeout)
        except TimeoutError:
            return False
        return True

    # --- jog ---------------------------------------------------------------------------

    def _check_spec(self, spec: JogSpec) -> None:
        if spec.mode == "joint":
            ok = isinstance(spec.axis, int) and 1 <= spec.axis <= len(self.robot.joints)
        else:
            ok = spec.axis in ("x", "y", "z", "pitch") and spec.frame in ("base", "tool")
        if not ok or spec.direction not in (1, -1):
            raise Refusal(
                "validation",
                f"bad jog {spec}: joint axis 1..5 or cartesian "
                "x/y/z/pitch in frame base/tool, direction 1 or -1",
                status=422,
            )

    async def jog_start(self, spec: JogSpec, *, client_id: str) -> dict:
        """Start a continuous jog; it needs heartbeats. The first setpoint goes out now."""
        self._check_spec(spec)
        same = self._jog is not None and self._jog.client_id == client_id
        if same:  # changing axis or direction mid-jog: restart from where it is
            self._jog = None
        self._check_can_move(client_id)
        now = time.monotonic()
        self._jog = ActiveJog(spec, client_id, now, now)
        self.mode = "jogging"
        self.message = None
        self._idle.clear()
        self._last_send = now - 1.0 / self.settings.stream_hz
        await self._tick_jog(now)
        return {"jog": spec.describe(), "deadman_ms": int(self.settings.deadman_s * 1000)}

    async def heartbeat(self, client_id: str) -> bool:
        jog = self._jog
        if jog is None or jog.client_id != client_id:
            return False
        jog.last_heartbeat = time.monotonic()
        return True

    async def jog_stop(self, client_id: str | None = None) -> bool:
        """Stop a jog at once (anyone may stop the arm)."""
        if self._jog is None:
            return False
        await self._halt_jog("jog stopped")
        return True

    async def client_gone(self, client_id: str) -> None:
        """A WebSocket closed: its jog stops at once."""
        if self._jog is not None and self._jog.client_id == client_id:
            await self._halt_jog("jog stopped: the jogging client disconnected")

    async def _halt_jog(self, message: str) -> None:
        self._jog = None  # no further setpoint from the loop
        await self._halt_arm()
        self._finish_motion()
        self._target = self._q.copy()
        self.message = message

    async def _halt_arm(self) -> None:
        """``H``, then a fresh status, so the state shows where the arm really stopped."""
        if self.link.state != "connected":
            return
        self._halting = True
        try:
            self._status_event.clear()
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

    async def jog_step(self, spec: JogSpec, *, client_id: str) -> dict:
        """A fixed step (deg or mm) at jog speed, TCP under the jog cap."""
        self._check_spec(spec)
        if spec.step is None or not 0 < abs(spec.step) <= 100:
            raise Refusal(
                "validation",
                "step must be between 0 and 100 (deg or mm)",
                allowed={"min": 0, "max": 100},
                status=422,
            )
        self._check_can_move(client_id)
        pct = self._percent(None)
        vmax, amax = motion.joint_caps(self.robot, pct, self.caps.joint_fraction)
        if spec.mode == "joint" or spec.axis == "pitch":
            try:
                q1 = motion.jog_target(self.robot, self._q, spec, abs(spec.step))
                traj = motion.plan_joint_move(
                    self.robot, self._q, q1, vmax, amax, tcp_max=self.caps.tcp_max
                )
            except PlanError as exc:
                raise self._refuse(exc) from None
        else:
            v_lin = min(self.caps.linear_mm_s * pct / 100.0, self.caps.tcp_max)

            def plan(q0: np.ndarray) -> Trajectory:
                unit = motion._cart_direction(self.robot, q0, spec)
                return motion.plan_linear_move(
                    self.robot,
                    q0,
                    np.asarray(self.robot.position(q0)) + abs(spec.step) * unit,
                    motion.tcp_pitch(self.robot, q0),
                    vmax,
                    amax,
                    v_lin=v_lin,
                    a_lin=self.settings.linear_max_mm_s2 * pct / 100.0,
                )

            traj = await self._plan_off_loop(client_id, plan)
        self._begin(traj, "jogging")
        return {"duration": round(traj.duration, 3), "target": _rounded(traj.target)}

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

    async def estop(self, client_id: str | None = None) -> None:
        """E-stop: the realtime '!' goes out first, then the latch. Anyone, always."""
        try:
            self.link.estop()
        except Exception as exc:  # still latch: nothing moves until reset
            log.warning("estop write failed: %r", exc)
        who = f" by {self.lock.owner_name or client_id}" if client_id else ""
        self._latch_estop(f"E-stop{who}: latched, reset to continue")
        self._persist_pose(force=True)

    async def reset(self, client_id: str) -> None:
        self.check_control(client_id)
        self._check_link()
        await self._command(self.link.clear(), "the latch clear ($X)")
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
        name = name or self.names.get(client_id)
        if action == "acquire":
            self.lock.acquire(client_id, name)
        elif action == "release":
            if self.lock.release(client_id):
                self.announce("released", f"{name or client_id} released control")
        elif action == "takeover":
            previous = self.lock.takeover(client_id, name)
            if previous != client_id:
                if self._jog is not None and self._jog.client_id != client_id:
                    await self._halt_jog("jog stopped: control was taken over")
                self.announce(
                    "takeover",
                    f"{name or client_id} took control" + (f" from {previous}" if previous else ""),
                    owner=client_id,
                    previous=previous,
                )
        else:
            raise Refusal(
                "validation",
                f"unknown control action {action!r}",
                allowed={"actions": ["acquire", "release", "takeover"]},
                status=422,
            )
        return self.lock.snapshot()
