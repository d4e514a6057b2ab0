"""RobotModel: the robot-file data plus the kinematics methods the rest of the product calls."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from kinematics import fk as _fk
from kinematics import jacobian as _jac
from kinematics.ik import IKResult, Solver
from kinematics.model import RobotModelData, read_robot_file
from kinematics.orientation import approach_pitch, rotation_to_ypr

# the slack of every joint-limit check: a micro-degree, for angles that went through JSON
# (or a float32 on the wire) and back; the same in the server, the 3D view and the CLI
LIMIT_TOL_DEG = 1e-6

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
DEFAULT_ROBOT_FILE = ROBOTS_DIR / "thangs5.toml"


@dataclass(frozen=True)
class RobotModel(RobotModelData):
    """Angles in degrees, lengths in mm. Frozen: build a new one to change anything."""

    def fk(self, q) -> np.ndarray:
        """5 joint angles (degrees) -> 4x4 TCP pose in the base frame (mm)."""
        if type(q) is np.ndarray:
            q = q.tolist()
        try:
            return self.compiled.matrix(*q)
        except TypeError:
            raise ValueError(f"fk: expected {len(self.joints)} joint angles, got {q!r}") from None

    def fk_batch(self, Q) -> np.ndarray:
        """N x 5 joint angles (degrees) -> N x 4 x 4 TCP poses."""
        return self.compiled.fk_batch(Q)

    def link_frames(self, q) -> np.ndarray:
        """(7, 4, 4): base, the frame after each of the 5 joints, TCP (for drawing)."""
        return np.stack([_fk.frame_to_matrix(f) for f in _fk.frames(self.chain, q)])

    def position(self, q) -> np.ndarray:
        if type(q) is np.ndarray:
            q = q.tolist()
        return np.array(self.compiled.frame(*q)[9:12])

    def pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) mm, yaw-pitch-roll (3,) degrees as the paper defines them)."""
        T = self.fk(q)
        return T[:3, 3].copy(), np.array(rotation_to_ypr(T))

    def jacobian(self, q) -> np.ndarray:
        """(6, 5) geometric Jacobian: rows vx, vy, vz (mm/rad), wx, wy, wz (rad/rad)."""
        if type(q) is np.ndarray:
            q = q.tolist()
        try:
            return self.compiled.jacobian(*q)
        except TypeError:
            raise ValueError(
                f"jacobian: expected {len(self.joints)} joint angles, got {q!r}"
            ) from None

    def manipulability(self, q, part: str = "full") -> float:
        """Singularity measure, 0 at a singularity (see kinematics.jacobian.manipulability)."""
        return _jac.manipulability(self.chain, q, part)

    def singular_values(self, q) -> np.ndarray:
        return _jac.singular_values(self.chain, q)

    @cached_property
    def solver(self) -> Solver:
        return Solver(self)

    def ik(self, position, *, pitch=None, approach=None, q_near=None, zones=None):
        """Joint solutions (degrees, inside the limits) for a TCP position (mm) and optionally
        a pitch (approach elevation, degrees) or an approach direction, nearest q_near
        (default home) first; empty when unreachable (kinematics.ik.solver)."""
        return self.solver.solutions(
            position, pitch=pitch, approach=approach, q_near=q_near, zones=zones
        )

    def solve(self, position, *, pitch=None, approach=None, q_near=None, zones=None) -> IKResult:
        """Like ik, plus whether it is reachable, the nearest reachable position and a message."""
        return self.solver.solve(
            position, pitch=pitch, approach=approach, q_near=q_near, zones=zones
        )

    def tool_pitch(self, q) -> float:
        """The pitch the IK uses: elevation of the approach (tool z) axis, degrees."""
        if type(q) is np.ndarray:
            q = q.tolist()
        return approach_pitch(self.compiled.frame(*q)[8])

    def within_limits(self, q) -> bool:
        """Every joint inside its limits (with the one tolerance, ``LIMIT_TOL_DEG``)."""
        tol = LIMIT_TOL_DEG
        pairs = zip(self.joints, q, strict=True)
        return all(j.min_deg - tol <= float(v) <= j.max_deg + tol for j, v in pairs)

    def limit_violations(self, q) -> list[str]:
        """Human-readable messages, one per joint outside its limits (empty when all fine):
        the one joint-limit check, with the one tolerance (``LIMIT_TOL_DEG``)."""
        tol = LIMIT_TOL_DEG
        if len(q) != len(self.joints):
            return [f"expected {len(self.joints)} joint angles, got {len(q)}"]
        out = []
        for i, (j, v) in enumerate(zip(self.joints, q, strict=True)):
            v = float(v)
            if not np.isfinite(v):
                out.append(f"joint {i + 1} ({j.name}): angle {v} is not a finite number")
            elif v < j.min_deg - tol or v > j.max_deg + tol:
                out.append(
                    f"joint {i + 1} ({j.name}): {v:.2f} deg is outside its limits "
                    f"{j.min_deg:g}..{j.max_deg:g} deg"
                )
        return out

    def with_limits(
        self,
        limits=None,
        *,
        gripper_open: float | None = None,
        gripper_closed: float | None = None,
    ) -> RobotModel:
        """The same robot with narrower joint limits (``limits``: a (min, max) per joint, or
        None to keep that joint's) and other gripper open / closed angles: what a bring-up
        captured on the real arm. Never wider: a limit outside this robot's is refused."""
        joints = list(self.joints)
        for i, lim in enumerate(limits or ()):
            if lim is None:
                continue
            lo, hi, j = float(lim[0]), float(lim[1]), joints[i]
            if not j.min_deg <= lo < hi <= j.max_deg:
                raise ValueError(
                    f"joint {i + 1} ({j.name}): limits {lo:g}..{hi:g} are not inside "
                    f"{j.min_deg:g}..{j.max_deg:g}"
                )
            joints[i] = replace(j, min_deg=lo, max_deg=hi)
        g = self.gripper
        for what, v in (("open", gripper_open), ("closed", gripper_closed)):
            if v is not None and not g.min_deg <= v <= g.max_deg:
                raise ValueError(f"gripper {what} {v:g} is outside {g.min_deg:g}..{g.max_deg:g}")
        gripper = replace(
            g,
            open_deg=g.open_deg if gripper_open is None else float(gripper_open),
            closed_deg=g.closed_deg if gripper_closed is None else float(gripper_closed),
        )
        return replace(self, joints=tuple(joints), gripper=gripper)

    def gripper_violation(self, angle: float, where: str = "gripper") -> str | None:
        """What is wrong with a gripper angle, in words, or None when it is in range."""
        g, v = self.gripper, float(angle)
        if not np.isfinite(v):
            return f"{where} {v} is not a finite number"
        if not g.min_deg <= v <= g.max_deg:
            return f"{where} {v:g} is outside {g.min_deg:g}..{g.max_deg:g}"
        return None


def load_robot(path: str | Path) -> RobotModel:
    """Load and validate a robot file; raises RobotFileError naming the bad field."""
    return read_robot_file(path, factory=RobotModel)


def default_robot() -> RobotModel:
    """The shipped arm (kinematics/robots/thangs5.toml)."""
    return load_robot(DEFAULT_ROBOT_FILE)
