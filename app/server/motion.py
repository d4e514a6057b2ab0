"""Velocity profiles and jog increments: pure functions of the robot model and joint angles.

A move is a path ``q(s)``, ``s`` in [0, 1], sampled densely, plus a trapezoidal time law
``s(t)``. The law's peak rate ``v`` and acceleration ``a`` are chosen so that every joint stays
within its max speed and acceleration (both scaled by the speed override) and, when asked,
the TCP within a speed cap. For a joint-interpolated move ``q(s)`` is a straight line in joint
space, so the bound is exact; for a straight-line cartesian move the path comes from the IK
and the bound uses the path's first and second derivatives (conservative).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np

from .zones import new_hit

LINEAR_STEP_MM = 2.0  # sample spacing of a straight-line path
MAX_JOINT_STEP_DEG = 5.0  # between two path samples; more means an IK branch jump
PITCH_LIMIT = 90.0  # the IK's pitch (approach elevation) range
LINEAR_MARGIN = 0.9  # share of the joint caps a sampled (IK) path may use


class PlanError(Exception):
    """A move or jog that cannot be planned; carries the API error fields."""

    def __init__(self, code: str, message: str, allowed: object = None) -> None:
        super().__init__(message)
        self.code, self.message, self.allowed = code, message, allowed


@dataclass(frozen=True)
class TrapezoidLaw:
    """``s(t)`` from 0 to 1: accelerate at ``a``, cruise at ``v``, decelerate at ``a``."""

    v: float
    a: float

    @property
    def t_acc(self) -> float:
        return min(self.v / self.a, math.sqrt(1.0 / self.a))

    @property
    def v_peak(self) -> float:
        return self.a * self.t_acc

    @property
    def duration(self) -> float:
        ta, vp = self.t_acc, self.v_peak
        cruise = max(0.0, 1.0 - vp * ta) / vp
        return 2 * ta + cruise

    def at(self, t: float) -> float:
        ta, vp, total = self.t_acc, self.v_peak, self.duration
        if t <= 0:
            return 0.0
        if t >= total:
            return 1.0
        if t < ta:
            return 0.5 * self.a * t * t
        if t <= total - ta:
            return 0.5 * vp * ta + vp * (t - ta)
        rest = total - t
        return 1.0 - 0.5 * self.a * rest * rest

    def stretched(self, k: float) -> TrapezoidLaw:
        """The same law ``k`` times slower (speeds / k, accelerations / k**2)."""
        return TrapezoidLaw(self.v / k, self.a / (k * k))


@dataclass(frozen=True)
class Trajectory:
    s: np.ndarray  # (N,) path parameter of the samples, 0..1
    q: np.ndarray  # (N, 5) joint angles along the path
    law: TrapezoidLaw
    kind: str = "joint"
    gripper: tuple[float, float] | None = None  # (from, to) when the move drives the gripper

    @property
    def duration(self) -> float:
        return self.law.duration if len(self.s) > 1 else 0.0

    @property
    def target(self) -> np.ndarray:
        return self.q[-1]

    def at(self, t: float) -> np.ndarray:
        s = self.law.at(t) if len(self.s) > 1 else 1.0
        return np.array([np.interp(s, self.s, self.q[:, j]) for j in range(self.q.shape[1])])


def joint_caps(robot, percent: float, fraction: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (max speed, max accel) scaled by the override and a fraction (jog)."""
    k = max(1.0, min(100.0, float(percent))) / 100.0 * fraction
    vmax = np.array([j.max_speed_dps for j in robot.joints], dtype=float) * k
    amax = np.array([j.max_accel_dps2 for j in robot.joints], dtype=float) * max(k, 0.05)
    return vmax, amax


def limit_violations(robot, q) -> list[str]:
    """Human messages for every joint outside its range (empty when all are inside): the
    robot's one limit check, with its one tolerance (``kinematics.robot.LIMIT_TOL_DEG``)."""
    return robot.limit_violations(q)


def joint_ranges(robot) -> list[dict]:
    return [
        {"joint": i, "name": j.name, "min": j.min_deg, "max": j.max_deg}
        for i, j in enumerate(robot.joints, start=1)
    ]


def limit_allowed(robot) -> dict:
    """What a ``joint_limit`` refusal allows, the same at every door: the ranges per joint
    (``joints``: joint, name, min, max) and as ``[min, max]`` pairs (``limits``)."""
    return {
        "joints": joint_ranges(robot),
        "limits": [[j.min_deg, j.max_deg] for j in robot.joints],
    }


def check_joints(robot, q) -> None:
    bad = limit_violations(robot, q)
    if bad:
        raise PlanError("joint_limit", "; ".join(bad), limit_allowed(robot))


def _law_for(
    dq: np.ndarray, ddq: np.ndarray, vmax: np.ndarray, amax: np.ndarray, extra_v: float = math.inf
) -> TrapezoidLaw:
    """The fastest trapezoid whose joint rates stay inside the caps.

    ``dq``/``ddq``: max |dq/ds| and |d2q/ds2| per joint over the path. Joint velocity is
    ``q' s_dot``, acceleration ``q'' s_dot**2 + q' s_ddot``.
    """
    eps = 1e-9
    v = min(extra_v, *(vmax[j] / dq[j] for j in range(len(dq)) if dq[j] > eps), 1e6)
    for j in range(len(dq)):  # keep the curvature term under half of the accel budget
        if ddq[j] > eps:
            v = min(v, math.sqrt(0.5 * amax[j] / ddq[j]))
    a = min(
        ((amax[j] - ddq[j] * v * v) / dq[j] for j in range(len(dq)) if dq[j] > eps),
        default=1e6,
    )
    return TrapezoidLaw(max(v, 1e-6), max(a, 1e-6))


def _tcp_speed_factor(robot, q_path: np.ndarray, s: np.ndarray) -> float:
    """max |dp/ds| of the TCP along a sampled joint path (mm per unit s)."""
    if len(s) < 2:
        return 0.0
    pos = np.array([robot.position(q) for q in q_path])
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.diff(s)
    return float(seg.max()) if len(seg) else 0.0


def plan_joint_move(
    robot,
    q0,
    q1,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    tcp_max: float | None = None,
    gripper: tuple[float, float] | None = None,
    gripper_speed: float | None = None,
) -> Trajectory:
    """Joint-interpolated move: all joints start and arrive together on a trapezoid."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    check_joints(robot, q1)
    n = 2
    if tcp_max is not None:
        n = max(2, int(np.abs(q1 - q0).max() / 1.0) + 2)  # 1 degree samples to measure the TCP
    s = np.linspace(0.0, 1.0, n)
    path = q0 + np.outer(s, q1 - q0)
    dq = np.abs(q1 - q0)
    extra = math.inf
    if tcp_max is not None:
        f = _tcp_speed_factor(robot, path, s)
        if f > 0:
            extra = tcp_max / f
    law = _law_for(dq, np.zeros_like(dq), vmax, amax, extra)
    if gripper is not None and gripper_speed:
        t_grip = abs(gripper[1] - gripper[0]) / gripper_speed
        if np.any(dq > 1e-9) and t_grip > law.duration:
            law = law.stretched(t_grip / law.duration)
    if not np.any(dq > 1e-9):
        s, path = np.array([1.0]), q1[None, :]
    return Trajectory(s, path, law, "joint", gripper)


def ik_near(robot, position, pitch: float | None, q_near) -> np.ndarray | None:
    """The IK solution nearest ``q_near``; None when unreachable (or the pitch is invalid)."""
    try:
        sols = robot.ik(np.asarray(position, float), pitch=pitch, q_near=np.asarray(q_near, float))
    except ValueError:
        return None
    return np.asarray(sols[0], float) if len(sols) else None


def unreachable(robot, position, pitch) -> PlanError:
    nearest = None
    solve = getattr(robot, "solve", None)
    if solve is not None:
        try:
            res = solve(np.asarray(position, float), pitch=pitch)
            nearest = [round(float(v), 1) for v in res.nearest_position]
        except Exception:  # the refusal matters more than the hint
            nearest = None
    where = ", ".join(f"{v:.1f}" for v in position)
    return PlanError(
        "unreachable",
        f"position [{where}] mm{'' if pitch is None else f' at pitch {pitch:.1f}'} is out of "
        "the arm's reach" + (f"; nearest reachable point {nearest}" if nearest else ""),
        {"nearest_position": nearest},
    )


PlanSteps = Generator[None, None, Trajectory]  # what linear_plan_steps returns


@dataclass(frozen=True)
class LineSample:
    """One sample of a straight TCP line: its joints (None: no IK solution) and, when the
    controller would refuse the line here, why (``code``: unreachable / joint_limit)."""

    s: float
    point: np.ndarray
    pitch: float
    q: np.ndarray | None
    code: str | None = None
    problem: str | None = None
    zone: dict | None = None  # code keepout: the zone and the part (Guard.refusal)

    def error(self, robot) -> PlanError:
        if self.q is None:
            return unreachable(robot, self.point, self.pitch)
        allowed = {"kinds": ["joint"]}
        if self.code == "keepout":
            allowed = self.zone
        elif self.code == "joint_limit":
            allowed = {"joints": joint_ranges(robot), "kinds": ["joint"]}
        return PlanError(self.code or "unreachable", self.problem or "", allowed)


def line_samples(robot, q0, position, pitch: float, guard=None):
    """The straight TCP line from ``q0`` to ``position`` at ``pitch`` (from the start's
    pitch), sampled every :data:`LINEAR_STEP_MM` mm and every degree of pitch, each sample
    solved by the IK from the previous one. A sample is refused with no solution, with a
    joint step over :data:`MAX_JOINT_STEP_DEG` (an IK branch jump: a singular pose),
    outside the joint limits, or entering a keep-out zone (``guard``: a
    :class:`~app.server.zones.Guard`). The one sampler of the controller's straight-line
    moves and of the path preview: what the preview draws as fine, the controller runs."""
    q0 = np.asarray(q0, float)
    p0 = np.asarray(robot.position(q0), float)
    p1 = np.asarray(position, float)
    pitch0 = float(robot.tool_pitch(q0))
    length = float(np.linalg.norm(p1 - p0))
    n = max(2, math.ceil(max(length / LINEAR_STEP_MM, abs(pitch - pitch0))) + 1)
    prev = q0
    inside = guard.hits(q0) if guard is not None and guard.active else None
    for si in np.linspace(0.0, 1.0, n)[1:]:
        point, a = p0 + si * (p1 - p0), pitch0 + si * (pitch - pitch0)
        qi = ik_near(robot, point, a, prev)
        if qi is None:
            yield LineSample(float(si), point, a, None, "unreachable", "no IK solution")
            continue
        sample = LineSample(float(si), point, a, qi)
        if np.abs(qi - prev).max() > MAX_JOINT_STEP_DEG:
            sample = LineSample(
                float(si),
                point,
                a,
                qi,
                "unreachable",
                f"the straight line passes through a singular pose near s={si:.2f}; "
                "use a joint move (kind 'joint') instead",
            )
        elif bad := limit_violations(robot, qi):
            sample = LineSample(
                float(si),
                point,
                a,
                qi,
                "joint_limit",
                f"the straight line leaves the joint range: {bad[0]}; use a joint move",
            )
        elif inside is not None:
            after = guard.hits(qi)
            hit = new_hit(inside, after) if after else None
            if hit is not None:
                sample = LineSample(
                    float(si),
                    point,
                    a,
                    qi,
                    "keepout",
                    f"the straight line enters a keep-out zone at s={si:.2f}, "
                    f"[{', '.join(f'{v:.1f}' for v in point)}] mm: {guard.words(hit)}",
                    guard.refusal(hit, "line"),
                )
            else:
                inside = after
        prev = qi
        yield sample


def plan_linear_move(robot, q0, position, pitch: float | None, vmax, amax, **lin) -> Trajectory:
    """Straight-line TCP move, every sample solved by the IK from the previous one
    (:func:`linear_plan_steps` run to the end; ``lin``: its ``v_lin`` and ``a_lin``)."""
    return run_plan(linear_plan_steps(robot, q0, position, pitch, vmax, amax, **lin))


def run_plan(steps: PlanSteps, cancelled: Callable[[], bool] | None = None) -> Trajectory | None:
    """Drive a stepwise plan to its trajectory; None as soon as ``cancelled()`` says so."""
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value
        if cancelled is not None and cancelled():
            return None


def linear_plan_steps(
    robot,
    q0,
    position,
    pitch: float | None,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    v_lin: float,
    a_lin: float,
    guard=None,
) -> PlanSteps:
    """:func:`plan_linear_move` one IK sample at a time: it yields after each sample (about
    1 ms) and returns the trajectory, so a caller in an event loop can serve other work (an
    E-stop) between samples and abandon the plan when it is no longer wanted."""
    q0 = np.asarray(q0, float)
    p1 = np.asarray(position, float)
    pitch1 = float(robot.tool_pitch(q0)) if pitch is None else float(pitch)
    q_end = ik_near(robot, p1, pitch1, q0)
    if q_end is None:
        raise unreachable(robot, p1, pitch)
    check_joints(robot, q_end)
    length = float(np.linalg.norm(p1 - np.asarray(robot.position(q0), float)))
    s, qs = [0.0], [q0]
    for sample in line_samples(robot, q0, p1, pitch1, guard):
        if sample.problem is not None:
            raise sample.error(robot)
        s.append(sample.s)
        qs.append(sample.q)
        yield
    s = np.array(s)
    path = np.array(qs)
    ds = np.diff(s)
    d1 = np.diff(path, axis=0) / ds[:, None]
    dq = np.abs(d1).max(axis=0)
    ddq = np.abs(np.diff(d1, axis=0) / ds[1:, None]).max(axis=0) if len(d1) > 1 else dq * 0
    extra_v = v_lin / length if length > 1e-6 else math.inf
    law = _law_for(dq, ddq, vmax * LINEAR_MARGIN, amax * LINEAR_MARGIN, extra_v)
    if length > 1e-6:
        law = TrapezoidLaw(law.v, min(law.a, a_lin / length))
    return Trajectory(s, path, law, "linear")


# --- jog -------------------------------------------------------------------------------

CART_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class JogSpec:
    mode: str  # "joint" | "cartesian"
    axis: int | str  # 1..5, or "x" | "y" | "z" | "pitch"
    direction: int  # +1 | -1
    frame: str = "base"  # "base" | "tool" (cartesian)
    step: float | None = None  # deg or mm; None: continuous
    scale: float = 1.0  # 0..1 of the jog speed: how far a gamepad stick is pushed

    def describe(self) -> str:
        sign = "+" if self.direction > 0 else "-"
        if self.mode == "joint":
            return f"joint {self.axis} {sign}"
        return f"{self.frame} {sign}{self.axis}"


@dataclass(frozen=True)
class JogCaps:
    joint_fraction: float = 0.25  # of each joint's max speed
    tcp_max: float = 250.0  # mm/s, hard cap while jogging
    linear_mm_s: float = 100.0  # cartesian jog speed at 100 % override
    pitch_dps: float = 30.0  # cartesian pitch jog speed at 100 % override


def cart_direction(robot, q, spec: JogSpec) -> np.ndarray:
    unit = np.zeros(3)
    unit[CART_AXES[spec.axis]] = float(spec.direction)
    if spec.frame == "tool":
        unit = np.asarray(robot.fk(q), float)[:3, :3] @ unit
    return unit


def jog_target(robot, q, spec: JogSpec, amount: float) -> np.ndarray:
    """Joint angles ``amount`` (deg or mm, >= 0) along a jog from ``q``; PlanError if impossible."""
    q = np.asarray(q, float)
    if spec.mode == "joint":
        out = q.copy()
        out[int(spec.axis) - 1] += spec.direction * amount
        return out
    pos = np.asarray(robot.position(q), float)
    pitch = float(robot.tool_pitch(q))
    if spec.axis == "pitch":
        target_pitch = pitch + spec.direction * amount
        if abs(target_pitch) > PITCH_LIMIT:
            raise PlanError(
                "unreachable",
                f"tool pitch is limited to -{PITCH_LIMIT:g}..{PITCH_LIMIT:g} degrees",
                {"min": -PITCH_LIMIT, "max": PITCH_LIMIT},
            )
        target_pos = pos
    else:
        target_pos, target_pitch = pos + amount * cart_direction(robot, q, spec), pitch
    sol = ik_near(robot, target_pos, target_pitch, q)
    if sol is None:
        raise unreachable(robot, target_pos, target_pitch)
    return sol


def jog_increment(
    robot, q, spec: JogSpec, dt: float, percent: float, caps: JogCaps, ramp: float = 1.0
) -> tuple[np.ndarray, str | None]:
    """The next setpoint of a continuous jog after ``dt`` s, and why it stopped (or None).

    Joint rates stay under ``joint_fraction`` of each joint's max speed (scaled by the
    override) and the TCP under ``tcp_max``; at a joint limit or the edge of the reach the jog
    holds there and says so.
    """
    q = np.asarray(q, float)
    k = max(1.0, min(100.0, percent)) / 100.0 * max(0.0, min(1.0, ramp))
    k *= max(0.0, min(1.0, spec.scale))
    vcap = np.array([j.max_speed_dps for j in robot.joints], float) * caps.joint_fraction * k
    if spec.mode == "joint":
        amount = vcap[int(spec.axis) - 1] * dt
    elif spec.axis == "pitch":
        amount = caps.pitch_dps * k * dt
    else:
        amount = min(caps.linear_mm_s * k, caps.tcp_max) * dt
    try:
        nxt = jog_target(robot, q, spec, amount)
    except PlanError as exc:
        return q, exc.message
    dq = nxt - q
    if spec.mode == "cartesian":
        ratio = float(np.max(np.abs(dq) / np.maximum(vcap * dt, 1e-9)))
        if ratio > 20:  # the IK flipped branch or the arm is at a singular pose
            return q, "near a singular pose: jog single joints to move out of it"
        if ratio > 1:
            dq = dq / ratio
    reason = None
    lo = np.array([j.min_deg for j in robot.joints], float)
    hi = np.array([j.max_deg for j in robot.joints], float)
    # a joint already outside its limits (narrowed by a capture) may only move back toward
    # them, at the jog's speed: never a jump onto the limit
    nxt = np.clip(q + dq, np.minimum(lo, q), np.maximum(hi, q))
    if np.any(np.abs(nxt - (q + dq)) > 1e-9):
        joint = int(np.argmax(np.abs(nxt - (q + dq)))) + 1
        j = robot.joints[joint - 1]
        reason = f"joint {joint} ({j.name}) reached its limit ({j.min_deg:.1f}..{j.max_deg:.1f})"
    # hard TCP cap, whatever the jog kind
    moved = float(np.linalg.norm(np.asarray(robot.position(nxt)) - robot.position(q)))
    if dt > 0 and moved > caps.tcp_max * dt:
        nxt = q + (nxt - q) * (caps.tcp_max * dt / moved)
    return nxt, reason


PATH_RESAMPLE_S = 0.1  # accelerations of a recorded path are judged on this grid (less noise)


def plan_timed_path(
    robot, times, joints, percent: float, vmax: np.ndarray, amax: np.ndarray
) -> tuple[Trajectory, float]:
    """A recorded joint path replayed with its own timing at ``percent`` % of the recorded
    speed (25..200), slowed further where a joint would pass its speed or acceleration cap.
    Returns the trajectory and the speed it actually runs at (% of the recording)."""
    t = np.asarray(times, float)
    Q = np.asarray(joints, float)
    if len(t) < 2 or Q.shape != (len(t), len(robot.joints)):
        raise PlanError("validation", "a path needs at least 2 samples of 5 joint angles", None)
    dt = np.diff(t)
    if t[0] != 0 or not np.all(dt > 0):
        raise PlanError(
            "validation", "a path's times start at 0 s and increase from sample to sample", None
        )
    for i, q in enumerate(Q):
        bad = limit_violations(robot, q)
        if bad:
            raise PlanError(
                "joint_limit", f"path sample {i}: {bad[0]}", {"joints": joint_ranges(robot)}
            )
    k = 100.0 / float(percent)  # time stretch: 0.5 at 200 %
    v_rec = (np.abs(np.diff(Q, axis=0)) / dt[:, None]).max(axis=0)
    k = max(k, *(v_rec[j] / vmax[j] for j in range(Q.shape[1]) if vmax[j] > 0))
    if t[-1] >= 2 * PATH_RESAMPLE_S:  # accelerations on a coarse grid, as the servos feel them
        grid = np.arange(0.0, t[-1], PATH_RESAMPLE_S)
        G = np.stack([np.interp(grid, t, Q[:, j]) for j in range(Q.shape[1])], axis=1)
        a_rec = np.abs(np.diff(G, n=2, axis=0)).max(axis=0) / PATH_RESAMPLE_S**2
        k = max(k, *(math.sqrt(a_rec[j] / amax[j]) for j in range(Q.shape[1]) if amax[j] > 0))
    duration = float(t[-1]) * k
    law = TrapezoidLaw(1.0 / duration, 1e12)  # s = t / duration: the recording's own timing
    return Trajectory(t / t[-1], Q, law, "path"), 100.0 / k
