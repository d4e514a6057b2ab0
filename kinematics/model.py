"""Robot description as data: dataclasses and the robot-file (TOML) loader with validation."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kinematics.chain import Chain, chain_from_modified, chain_from_standard
from kinematics.fk import CompiledFK
from kinematics.keepout import DEFAULT_TABLE_Z_MM, Box, Zones

CONVENTIONS = ("standard", "modified")
SENSES = (1, -1)
N_JOINTS = 5
SERVO_TRAVEL_DEG = 180.0


class RobotFileError(ValueError):
    """An invalid robot file; ``field`` names the offending entry (e.g. ``joints[2].sense``)."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name


@dataclass(frozen=True)
class ServoMap:
    """pulse_us = 1500 + sense * (q - center_deg) * us_per_deg + trim_us, clamped to
    [min_us, max_us]: the one statement of the mapping (the simulated arm and the firmware
    tests call it; the firmware computes the same in fixed point from robot_config.h)."""

    pin: int
    center_deg: float
    us_per_deg: float
    sense: int
    min_us: float
    max_us: float

    def raw_pulse_us(self, q_deg: float, trim_us: float = 0.0) -> float:
        """The pulse before clamping (to check that a limit fits the servo's travel)."""
        return 1500.0 + self.sense * (q_deg - self.center_deg) * self.us_per_deg + trim_us

    def pulse_us(self, q_deg: float, trim_us: float = 0.0) -> float:
        return min(self.max_us, max(self.min_us, self.raw_pulse_us(q_deg, trim_us)))


@dataclass(frozen=True)
class Joint:
    """One revolute joint. The DH row is read in the file's convention: standard
    (a, alpha, d of this link) or modified/Craig (alpha, a of the previous link, d of this).
    DH theta = sense * q + theta_offset (degrees)."""

    name: str
    a: float
    alpha: float
    d: float
    theta_offset: float
    sense: int
    min_deg: float
    max_deg: float
    max_speed_dps: float
    max_accel_dps2: float
    servo: ServoMap


@dataclass(frozen=True)
class ToolRow:
    """The fixed tool frame after joint 5 as a DH row with a constant theta (degrees)."""

    a: float
    alpha: float
    d: float
    theta: float


@dataclass(frozen=True)
class Gripper:
    min_deg: float
    max_deg: float
    open_deg: float
    closed_deg: float
    max_speed_dps: float
    servo: ServoMap
    max_accel_dps2: float = 720.0
    stroke_mm: float = 0.0
    name: str = "gripper"

    @property
    def home_deg(self) -> float:
        """Where the arm boots the gripper: its servo's centre, clamped into min..max_deg."""
        return min(self.max_deg, max(self.min_deg, self.servo.center_deg))


@dataclass(frozen=True)
class RobotModelData:
    """Pure data part of a RobotModel (what the file says)."""

    name: str
    joints: tuple[Joint, ...]
    gripper: Gripper
    home: tuple[float, ...]
    tool: ToolRow
    convention: str = "standard"
    description: str = ""
    keepout: Zones = field(default_factory=Zones)  # [keepout]: the table plane and boxes
    chain: Chain = field(init=False, repr=False, compare=False)
    compiled: CompiledFK = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        chain = build_chain(self.convention, self.joints, self.tool)
        object.__setattr__(self, "chain", chain)
        object.__setattr__(self, "compiled", CompiledFK(chain))


def build_chain(convention: str, joints, tool: ToolRow) -> Chain:
    if convention == "standard":
        rows = [(j.a, j.alpha, j.d, j.theta_offset, j.sense) for j in joints]
        return chain_from_standard(rows, (tool.a, tool.alpha, tool.d, tool.theta))
    rows = [(j.alpha, j.a, j.theta_offset, j.d, j.sense) for j in joints]
    return chain_from_modified(rows, (tool.alpha, tool.a, tool.theta, tool.d))


# ---------------------------------------------------------------- loading and validation


class _Table:
    """A TOML table being read: every access names its field for the error message."""

    def __init__(self, data: Any, path: str, allowed: tuple[str, ...]):
        if not isinstance(data, dict):
            raise RobotFileError(path or "<file>", "must be a table")
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise RobotFileError(
                f"{path}.{unknown[0]}" if path else unknown[0],
                f"unknown field; allowed: {', '.join(allowed)}",
            )
        self.data, self.path = data, path

    def name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise RobotFileError(self.name(key), "missing (required)")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, positive: bool = False) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise RobotFileError(self.name(key), f"must be a finite number (got {v!r})")
        if positive and v <= 0:
            raise RobotFileError(self.name(key), f"must be > 0 (got {v!r})")
        return float(v)

    def text(self, key: str, default: Any = ...) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str) or (default is ... and not v):
            raise RobotFileError(self.name(key), f"must be a non-empty string (got {v!r})")
        return v

    def choice(self, key: str, allowed: tuple, default: Any = ...) -> Any:
        v = self.raw(key, default)
        if isinstance(v, bool) or v not in allowed:
            shown = ", ".join(repr(a) for a in allowed)
            raise RobotFileError(self.name(key), f"must be one of {shown} (got {v!r})")
        return v

    def integer(self, key: str, lo: int, hi: int) -> int:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise RobotFileError(self.name(key), f"must be an integer {lo}..{hi} (got {v!r})")
        return v

    def sub(self, key: str, allowed: tuple[str, ...]) -> _Table:
        return _Table(self.raw(key), self.name(key), allowed)


_SERVO_KEYS = ("pin", "center_deg", "us_per_deg", "sense", "min_us", "max_us")
_JOINT_KEYS = (
    "name", "a", "alpha", "d", "theta_offset", "sense", "min_deg", "max_deg",
    "max_speed_dps", "max_accel_dps2", "servo",
)  # fmt: skip
_TOOL_KEYS = ("a", "alpha", "d", "theta")
_GRIPPER_KEYS = (
    "name", "min_deg", "max_deg", "open_deg", "closed_deg", "max_speed_dps",
    "max_accel_dps2", "stroke_mm", "servo",
)  # fmt: skip
_TOP_KEYS = (
    "name", "description", "convention", "home", "joints", "tool", "gripper", "keepout",
)  # fmt: skip
_KEEPOUT_KEYS = ("table", "table_z", "boxes")
_BOX_KEYS = ("name", "min", "max")


def _servo(t: _Table) -> ServoMap:
    s = t.sub("servo", _SERVO_KEYS)
    servo = ServoMap(
        pin=s.integer("pin", 0, 19),
        center_deg=s.number("center_deg"),
        us_per_deg=s.number("us_per_deg", positive=True),
        sense=s.choice("sense", SENSES),
        min_us=s.number("min_us", positive=True),
        max_us=s.number("max_us", positive=True),
    )
    if servo.min_us >= servo.max_us:
        raise RobotFileError(s.name("max_us"), f"must be > min_us ({servo.min_us:g})")
    return servo


def _range(t: _Table) -> tuple[float, float]:
    lo, hi = t.number("min_deg"), t.number("max_deg")
    if lo >= hi:
        raise RobotFileError(t.name("max_deg"), f"must be > min_deg ({lo:g}) (got {hi:g})")
    return lo, hi


def _check_travel(t: _Table, lo: float, hi: float, servo: ServoMap) -> None:
    """Limits must lie inside the servo's 180 degrees: both end pulses within min/max_us."""
    if hi - lo > SERVO_TRAVEL_DEG:
        raise RobotFileError(
            t.name("max_deg"),
            f"range {lo:g}..{hi:g} exceeds the servo's {SERVO_TRAVEL_DEG:g} degrees of travel",
        )
    for key, q in (("min_deg", lo), ("max_deg", hi)):
        raw = servo.raw_pulse_us(q)
        if not servo.min_us - 1e-6 <= raw <= servo.max_us + 1e-6:
            raise RobotFileError(
                t.name(key),
                f"{q:g} needs a {raw:.0f} us pulse, outside servo.min_us..max_us "
                f"({servo.min_us:g}..{servo.max_us:g})",
            )


def _joint(data: Any, i: int) -> Joint:
    t = _Table(data, f"joints[{i}]", _JOINT_KEYS)
    lo, hi = _range(t)
    servo = _servo(t)
    _check_travel(t, lo, hi, servo)
    return Joint(
        name=t.text("name"),
        a=t.number("a"),
        alpha=t.number("alpha"),
        d=t.number("d"),
        theta_offset=t.number("theta_offset", 0.0),
        sense=t.choice("sense", SENSES, 1),
        min_deg=lo,
        max_deg=hi,
        max_speed_dps=t.number("max_speed_dps", positive=True),
        max_accel_dps2=t.number("max_accel_dps2", positive=True),
        servo=servo,
    )


def _gripper(top: _Table) -> Gripper:
    t = top.sub("gripper", _GRIPPER_KEYS)
    lo, hi = _range(t)
    servo = _servo(t)
    _check_travel(t, lo, hi, servo)
    g = Gripper(
        name=t.text("name", "gripper"),
        min_deg=lo,
        max_deg=hi,
        open_deg=t.number("open_deg"),
        closed_deg=t.number("closed_deg"),
        max_speed_dps=t.number("max_speed_dps", positive=True),
        max_accel_dps2=t.number("max_accel_dps2", 720.0, positive=True),
        stroke_mm=t.number("stroke_mm", 0.0),
        servo=servo,
    )
    for key in ("open_deg", "closed_deg"):
        if not lo <= getattr(g, key) <= hi:
            raise RobotFileError(t.name(key), f"must be within min_deg..max_deg ({lo:g}..{hi:g})")
    return g


def _xyz(t: _Table, key: str) -> tuple[float, float, float]:
    v = t.raw(key)
    ok = isinstance(v, list) and len(v) == 3
    if not ok or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v):
        raise RobotFileError(t.name(key), f"must be [x, y, z] in mm (got {v!r})")
    if not all(math.isfinite(x) for x in v):
        raise RobotFileError(t.name(key), f"must be finite numbers (got {v!r})")
    return (float(v[0]), float(v[1]), float(v[2]))


def parse_keepout(data: Any, path: str = "keepout") -> Zones:
    """The keep-out zones of a ``[keepout]`` table: ``table_z`` (mm, the lowest any part may
    go; default the base plate's top), ``table = false`` for no table check, and
    ``[[keepout.boxes]]`` with ``name``, ``min`` and ``max`` corners (base frame, mm)."""
    t = _Table(data, path, _KEEPOUT_KEYS)
    table = t.raw("table", True)
    if not isinstance(table, bool):
        raise RobotFileError(t.name("table"), f"must be true or false (got {table!r})")
    table_z = t.number("table_z", DEFAULT_TABLE_Z_MM)
    boxes_raw = t.raw("boxes", [])
    if not isinstance(boxes_raw, list):
        raise RobotFileError(t.name("boxes"), "must be an array of tables ([[keepout.boxes]])")
    boxes = []
    for i, raw in enumerate(boxes_raw):
        b = _Table(raw, f"{t.name('boxes')}[{i}]", _BOX_KEYS)
        name, lo, hi = b.text("name"), _xyz(b, "min"), _xyz(b, "max")
        if any(a >= z for a, z in zip(lo, hi, strict=True)):
            raise RobotFileError(b.name("max"), f"must be above min {list(lo)} on every axis")
        if any(name == other.name for other in boxes):
            raise RobotFileError(b.name("name"), f"{name!r} names another box already")
        boxes.append(Box(name, lo, hi))
    return Zones(table_z=table_z if table else None, boxes=tuple(boxes))


def parse_robot(data: dict, *, factory=RobotModelData):
    """Validate a parsed robot file and build the model (``factory`` is the class to build)."""
    top = _Table(data, "", _TOP_KEYS)
    convention = top.choice("convention", CONVENTIONS, "standard")
    joints_raw = top.raw("joints")
    if not isinstance(joints_raw, list) or len(joints_raw) != N_JOINTS:
        got = len(joints_raw) if isinstance(joints_raw, list) else type(joints_raw).__name__
        raise RobotFileError("joints", f"must be an array of exactly {N_JOINTS} tables (got {got})")
    joints = tuple(_joint(j, i) for i, j in enumerate(joints_raw))
    tt = top.sub("tool", _TOOL_KEYS)
    tool = ToolRow(
        a=tt.number("a", 0.0), alpha=tt.number("alpha", 0.0),
        d=tt.number("d", 0.0), theta=tt.number("theta", 0.0),
    )  # fmt: skip
    home_raw = top.raw("home", [0.0] * N_JOINTS)
    if not isinstance(home_raw, list) or len(home_raw) != N_JOINTS:
        raise RobotFileError("home", f"must be an array of {N_JOINTS} numbers")
    home = tuple(_home_value(h, i) for i, h in enumerate(home_raw))
    for i, (h, j) in enumerate(zip(home, joints, strict=True)):
        if not j.min_deg <= h <= j.max_deg:
            raise RobotFileError(
                f"home[{i}]", f"{h:g} is outside joint {j.name} limits {j.min_deg:g}..{j.max_deg:g}"
            )
    return factory(
        name=top.text("name"),
        description=top.text("description", ""),
        convention=convention,
        joints=joints,
        tool=tool,
        gripper=_gripper(top),
        home=home,
        keepout=parse_keepout(top.raw("keepout", {})),
    )


def _home_value(v: Any, i: int) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise RobotFileError(f"home[{i}]", f"must be a finite number (got {v!r})")
    return float(v)


def _read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(str(path), f"not valid TOML: {exc}") from exc


def read_robot_file(path: str | Path, *, factory=RobotModelData):
    """Read and validate a robot file (TOML)."""
    return parse_robot(_read_toml(Path(path)), factory=factory)


def read_keepout_file(path: str | Path) -> Zones:
    """The zones of a file holding just a ``[keepout]`` section (the settings' override)."""
    data = _read_toml(Path(path))
    unknown = sorted(set(data) - {"keepout"})
    if unknown:
        raise RobotFileError(unknown[0], "unknown section; a keep-out file holds [keepout]")
    return parse_keepout(data.get("keepout", {}))
