"""The six channels (five joints + gripper) as the arm sees them, taken from the robot model.

The robot file is read and validated once, by ``kinematics.load_robot`` (so a bad file fails
with the kinematics loader's error naming the field), and the pulse mapping is kinematics'
``ServoMap``: the link only adds the whole-microsecond rounding of what it writes.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass
from pathlib import Path

from kinematics import DEFAULT_ROBOT_FILE, RobotModel, ServoMap, load_robot

DEFAULT_ROBOT = DEFAULT_ROBOT_FILE


class Servo(ServoMap):
    """A channel's servo: kinematics' mapping (trim included), rounded to whole microseconds."""

    @classmethod
    def of(cls, servo: ServoMap) -> Servo:
        return cls(**dataclasses.asdict(servo))

    def pulse_us(self, angle: float, trim_us: float = 0) -> int:
        return round(super().pulse_us(angle, trim_us))


@dataclass(frozen=True)
class Channel:
    index: int  # 1..6
    name: str
    min_deg: float
    max_deg: float
    max_speed_dps: float
    home: float
    servo: Servo


def channels_from_model(robot: RobotModel) -> tuple[Channel, ...]:
    """Channels 1..6: the joints boot at the model's ``home``, the gripper at its ``home_deg``."""
    g = robot.gripper
    parts = [*zip(robot.joints, robot.home, strict=True), (g, g.home_deg)]
    return tuple(
        Channel(
            index=i,
            name=part.name,
            min_deg=part.min_deg,
            max_deg=part.max_deg,
            max_speed_dps=part.max_speed_dps,
            home=home,
            servo=Servo.of(part.servo),
        )
        for i, (part, home) in enumerate(parts, start=1)
    )


def load_channels(path: str | os.PathLike[str] | None = None) -> tuple[Channel, ...]:
    """Channels of a robot file (default: the shipped thangs5.toml); raises RobotFileError."""
    return _load(str(Path(path or DEFAULT_ROBOT).resolve()))


@functools.lru_cache(maxsize=8)
def _load(path: str) -> tuple[Channel, ...]:
    return channels_from_model(load_robot(path))
