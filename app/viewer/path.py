"""Preview of a program's path: sampled joint poses and TCP points, each flagged ok or not.

A joint move interpolates in joint space (inside the limits if both ends are); a linear move
is a straight TCP line sampled as the controller samples it (``motion.line_samples``: every
2 mm, each sample solved from the previous one): a sample the controller would refuse (no
solution, an IK branch jump, outside the joint limits, entering a keep-out zone) marks the
segment unreachable. With a keep-out ``guard`` a joint move is checked as the controller
checks it (every 0.5 deg, ``zones.joint_samples``): a drawn sample is marked when a check
sample up to it enters a zone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from app.server.motion import line_samples
from app.server.zones import joint_samples


@dataclass(frozen=True)
class Move:
    kind: str  # "joint" | "linear"
    joints: tuple[float, ...]
    label: str = ""


@dataclass
class PathPreview:
    q: np.ndarray  # (N, 5) deg
    points: np.ndarray  # (N, 3) mm
    ok: np.ndarray  # (N,) bool
    move_index: np.ndarray  # (N,) int: which move each sample belongs to (-1: the start)
    problems: list[str] = field(default_factory=list)

    @property
    def all_ok(self) -> bool:
        return bool(self.ok.all())

    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """(M, 2, 3) mm segment ends and (M,) ok flags (a segment is ok if both ends are)."""
        if len(self.points) < 2:
            return np.zeros((0, 2, 3)), np.zeros(0, dtype=bool)
        seg = np.stack([self.points[:-1], self.points[1:]], axis=1)
        return seg, self.ok[:-1] & self.ok[1:]


def _joint_move(robot, q0, q1, n, guard=None):
    """n samples, and the first keep-out hit (words) on the way, if any."""
    t = np.linspace(0.0, 1.0, n + 1)[1:, None]
    Q = q0 + (q1 - q0) * t
    ok = np.array([robot.within_limits(q) for q in Q])
    if guard is None or not guard.active:
        return Q, ok, None
    fine = joint_samples(q0, q1)
    marks = guard.marks(fine, q0)
    s = np.linspace(0.0, 1.0, len(fine) + 1)[1:]
    drawn = np.clip(np.ceil(s * n - 1e-9).astype(int) - 1, 0, n - 1)  # fine -> drawn sample
    first = None
    for i, hit in enumerate(marks):
        if hit is not None:
            ok[drawn[i]] = False
            first = first or guard.words(hit)
    return Q, ok, first


def _linear_move(robot, q0, q1, guard=None):
    """The controller's own samples of the line (``motion.line_samples``): a sample it
    would refuse (no solution, a branch jump, outside the limits, in a keep-out zone) is
    not ok. Also the first keep-out problem (words), if any."""
    Q, ok, zone = [], [], None
    q_prev = q0
    for sample in line_samples(robot, q0, robot.position(q1), robot.tool_pitch(q1), guard):
        q_prev = sample.q if sample.q is not None else q_prev
        Q.append(q_prev)
        ok.append(sample.problem is None)
        if sample.code == "keepout" and zone is None:
            zone = sample.problem
    return np.array(Q), np.array(ok), zone


def plan_path(
    robot, start_q, moves: list[Move], samples_per_move: int = 24, guard=None
) -> PathPreview:
    """Sample the path from ``start_q`` through every move in order; ``guard``
    (``zones.Guard``): mark the samples that would enter a keep-out zone."""
    q = np.asarray(start_q, dtype=float)
    Qs, oks, idx = [q[None, :]], [np.array([robot.within_limits(q)])], [np.array([-1])]
    problems: list[str] = []
    for i, mv in enumerate(moves):
        target = np.asarray(mv.joints, dtype=float)
        name = mv.label or f"move {i + 1}"
        for msg in robot.limit_violations(target):
            problems.append(f"{name}: {msg}")
        if mv.kind == "linear":
            Q, ok, zone = _linear_move(robot, q, target, guard)
            if zone is not None:
                problems.append(f"{name}: {zone}")
            elif not ok.all():
                problems.append(f"{name}: the straight line leaves the reachable space")
        else:
            Q, ok, zone = _joint_move(robot, q, target, samples_per_move, guard)
            if zone is not None:
                problems.append(f"{name}: the move would enter a keep-out zone: {zone}")
        Qs.append(Q)
        oks.append(ok)
        idx.append(np.full(len(Q), i))
        q = target
    Q = np.concatenate(Qs)
    points = robot.fk_batch(Q)[:, :3, 3]
    return PathPreview(Q, points, np.concatenate(oks), np.concatenate(idx), problems)
