"""Hold-to-jog and fixed-step jogging, part of the :class:`MotionController`.

A continuous jog streams one setpoint per stream period from :func:`motion.jog_increment`
while heartbeats arrive; without one for the deadman time, on release, or when the jogging
client's WebSocket closes, it halts at once. The TCP stays under the reduced jog speed.

The deadman is a timer of its own at the last heartbeat + the deadman time, not a check at
the 50 Hz tick (which could be up to a tick, plus the tick's own lateness, too late): the
``H`` goes out within a loop iteration of the deadline.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass

import numpy as np

from . import motion
from .errors import Refusal
from .motion import JogSpec, PlanError, PlanSteps
from .moves import rounded as _rounded


@dataclass
class ActiveJog:
    spec: JogSpec
    client_id: str
    started: float
    last_heartbeat: float  # monotonic (the event loop's clock)
    heartbeat_at: float = 0.0  # the same moment in wall time, for the deadman event


class JogMixin:
    """Jog methods of the controller (they share its state; see controller.py)."""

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
        self._jog = ActiveJog(spec, client_id, now, now, time.time())
        self._arm_deadman(self._jog)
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
        jog.heartbeat_at = time.time()
        return True

    def _arm_deadman(self, jog: ActiveJog) -> None:
        """Check ``jog`` at its deadline (asyncio's clock is ``time.monotonic``)."""
        due = jog.last_heartbeat + self.settings.deadman_s
        asyncio.get_running_loop().call_at(due, self._deadman_due, jog)

    def _deadman_due(self, jog: ActiveJog) -> None:
        if self._jog is not jog:
            return  # released, replaced or already stopped
        if time.monotonic() - jog.last_heartbeat < self.settings.deadman_s:
            self._arm_deadman(jog)  # a heartbeat came meanwhile: the deadline moved
            return
        self._fire(self._deadman_trip(jog))

    async def _deadman_trip(self, jog: ActiveJog) -> None:
        if self._jog is not jog:
            return
        silent = time.monotonic() - jog.last_heartbeat
        await self._halt_jog(
            f"jog stopped: no heartbeat for {int(self.settings.deadman_s * 1000)} ms (deadman)"
        )
        self.announce(
            "deadman",
            self.message,
            tag=self.lock.tag_of(jog.client_id),
            heartbeat_at=jog.heartbeat_at,
            halted_at=self._halt_sent_at,
            silent_ms=round(silent * 1000, 1),
        )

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

    async def _tick_jog(self, now: float) -> None:
        jog = self._jog
        if now - jog.last_heartbeat >= self.settings.deadman_s:
            await self._deadman_trip(jog)  # the tick came before the timer: same stop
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

            def plan(q0: np.ndarray) -> PlanSteps:
                unit = motion._cart_direction(self.robot, q0, spec)
                return motion.linear_plan_steps(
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
