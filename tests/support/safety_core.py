"""A safety core with a toy robot, for the in-process tests of the core (no server, no link).

The toy robot's joints range over -120..120 degrees; a jog moves one joint at 10 deg/s and
holds at +-100 ("at its limit"). A path is a straight line in joint space at a fixed duration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.server.safety_core import Config, PowerUp, SafetyCore

LIMIT = 120.0
HOME = np.zeros(5)


@dataclass(frozen=True)
class LinePath:
    q0: np.ndarray
    q1: np.ndarray
    duration: float

    @property
    def target(self) -> np.ndarray:
        return self.q1

    def at(self, t: float) -> np.ndarray:
        s = 1.0 if self.duration <= 0 else min(1.0, max(0.0, t / self.duration))
        return self.q0 + (self.q1 - self.q0) * s


@dataclass(frozen=True)
class Spec:
    axis: int
    direction: int
    scale: float = 1.0  # as motion.JogSpec: how far a gamepad stick is pushed


def jog_step(q, spec: Spec, dt: float, percent: float, ramp: float):
    out = np.array(q, float)
    out[spec.axis] += spec.direction * 10.0 * dt * percent / 100.0 * spec.scale
    if abs(out[spec.axis]) > 100.0:
        out[spec.axis] = np.sign(out[spec.axis]) * 100.0
        return out, f"joint {spec.axis + 1} reached its limit"
    return out, None


def limits(q) -> list[str]:
    return [f"joint {i + 1} at {v:.1f}" for i, v in enumerate(q) if abs(v) > LIMIT]


OWNER = "a"  # the client in control in these tests
ZONE = 60.0  # the toy keep-out zone (with keepout=True): joint 3 above this, a table


def keepout(q_from, q_to) -> str | None:
    """Entering the zone, or going deeper into it, is refused; leaving it is not."""
    if q_to[2] > ZONE and q_to[2] > q_from[2] + 1e-9:
        return f"joint 3 at {q_to[2]:.1f} is in the table (above {ZONE:g})"
    return None


def keepout_hold(q_from, q_to):
    out = np.array(q_to, float)
    out[2] = max(min(out[2], ZONE), min(q_from[2], out[2]))
    return out


def make_core(latched: str | None = None, *, zone: bool = False, **config) -> SafetyCore:
    core = SafetyCore(
        Config(**config),
        q=HOME,
        gripper=45.0,
        jog_step=jog_step,
        limits=limits,
        speed_percent=100,
        latched=latched,
        keepout=keepout if zone else None,
        keepout_hold=keepout_hold if zone else None,
    )
    core.control(OWNER)
    return core


def path_to(core: SafetyCore, q1, duration: float = 0.5) -> LinePath:
    return LinePath(core.q.copy(), np.asarray(q1, float), duration)


def up(core: SafetyCore, now: float = 0.0, arm_state: str | None = "Idle") -> list:
    angles = (0.0, 0.0, 0.0, 0.0, 0.0, 45.0)
    return core.link_up(now, arm_state=arm_state, angles=angles, saved=(HOME, 45.0))


def ready(now: float = 0.0, **config) -> SafetyCore:
    """Connected and confirmed."""
    core = make_core(**config)
    up(core, now)
    assert [type(a) for a in core.confirm_begin()] == [PowerUp]
    core.confirm_done(now)
    return core
