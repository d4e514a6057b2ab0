"""The six channels (five joints + gripper) as the arm sees them, read from the robot TOML.

Read with ``tomllib`` directly (not through ``kinematics``) so the link layer stands alone.
"""

from __future__ import annotations

import functools
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

DEFAULT_ROBOT = Path(__file__).resolve().parents[2] / "kinematics" / "robots" / "thangs5.toml"


@dataclass(frozen=True)
class Servo:
    pin: int
    center_deg: float
    us_per_deg: float
    sense: int
    min_us: int
    max_us: int

    def pulse_us(self, angle: float, trim_us: int = 0) -> int:
        raw = 1500 + self.sense * (angle - self.center_deg) * self.us_per_deg + trim_us
        return round(min(max(raw, self.min_us), self.max_us))


@dataclass(frozen=True)
class Channel:
    index: int  # 1..6
    name: str
    min_deg: float
    max_deg: float
    max_speed_dps: float
    home: float
    servo: Servo

    def within(self, value: float) -> bool:
        return self.min_deg <= value <= self.max_deg


def default_robot_file() -> Path:
    return DEFAULT_ROBOT


def _servo(table: dict) -> Servo:
    return Servo(
        pin=int(table.get("pin", 0)),
        center_deg=float(table.get("center_deg", 0.0)),
        us_per_deg=float(table.get("us_per_deg", 11.111)),
        sense=int(table.get("sense", 1)),
        min_us=int(table.get("min_us", 500)),
        max_us=int(table.get("max_us", 2500)),
    )


def _clamp(v: float, lo: float, hi: float) -> float:
    return min(max(v, lo), hi)


def load_channels(path: str | os.PathLike[str] | None = None) -> tuple[Channel, ...]:
    return _load(str(Path(path or DEFAULT_ROBOT).resolve()))


@functools.lru_cache(maxsize=8)
def _load(path: str) -> tuple[Channel, ...]:
    """Channels 1..6 from a robot file (default: the shipped thangs5.toml).

    Home: a top-level ``home = [q1..q5]`` (or per joint ``home_deg``), else 0 clamped into the
    limits; the gripper's ``home_deg``, else its servo's ``center_deg`` (as firmware/gen_config.py).
    """
    data = tomllib.loads(Path(path).read_text())
    joints = data["joints"]
    if len(joints) != 5:
        raise ValueError(f"expected 5 joints, found {len(joints)}")
    homes = list(data.get("home", []))
    out = []
    for i, j in enumerate(joints):
        lo, hi = float(j["min_deg"]), float(j["max_deg"])
        home = float(homes[i]) if i < len(homes) else float(j.get("home_deg", 0.0))
        out.append(
            Channel(
                index=i + 1,
                name=str(j.get("name", f"j{i + 1}")),
                min_deg=lo,
                max_deg=hi,
                max_speed_dps=float(j["max_speed_dps"]),
                home=_clamp(home, lo, hi),
                servo=_servo(j.get("servo", {})),
            )
        )
    g = data["gripper"]
    lo, hi = float(g["min_deg"]), float(g["max_deg"])
    out.append(
        Channel(
            index=6,
            name=str(g.get("name", "gripper")),
            min_deg=lo,
            max_deg=hi,
            max_speed_dps=float(g["max_speed_dps"]),
            home=_clamp(float(g.get("home_deg", g.get("servo", {}).get("center_deg", lo))), lo, hi),
            servo=_servo(g.get("servo", {})),
        )
    )
    return tuple(out)
