"""Robot file text (TOML, the schema kinematics.model reads) from a model: pure, no I/O.

Every field of the model's dataclasses is written under its own name (the file's keys),
numbers as the shortest text that reads back to the same float, so
``parse_robot(tomllib.loads(robot_toml(r)))`` rebuilds ``r`` exactly. Comments of the file
the model came from are not kept; ``header`` lines become the file's opening comment.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence

_TOP = ("name", "description", "convention", "home")


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"robot file numbers must be finite (got {v})")
        return repr(v)  # shortest round-trip form; TOML reads 1e-05, 1e+16 and 90.0 alike
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to a robot file")


def _table(header: str, obj) -> list[str]:
    """``header`` then obj's plain fields as key = value, then its dataclass fields as
    sub-tables ([header.key])."""
    name = header.strip("[]")
    plain, subs = [header], []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            subs += _table(f"[{name}.{f.name}]", v)
        else:
            plain.append(f"{f.name} = {_value(v)}")
    return plain + subs


def robot_toml(robot, header: Sequence[str] = ()) -> str:
    """The complete robot file for ``robot`` (a RobotModel), ``header`` as '#' comments."""
    lines = [f"# {part}".rstrip() for h in header for part in str(h).splitlines() or [""]]
    lines += [f"{k} = {_value(getattr(robot, k))}" for k in _TOP]
    for j in robot.joints:
        lines += ["", *_table("[[joints]]", j)]
    lines += ["", *_table("[tool]", robot.tool), "", *_table("[gripper]", robot.gripper)]
    lines += _keepout(getattr(robot, "keepout", None))
    return "\n".join(lines) + "\n"


def _keepout(zones) -> list[str]:
    """The [keepout] section (kinematics.model.parse_keepout reads it)."""
    if zones is None:
        return []
    lines = ["", "[keepout]"]
    if zones.table_z is None:
        lines.append("table = false")
    else:
        lines.append(f"table_z = {_value(float(zones.table_z))}")
    for b in zones.boxes:
        lines += ["", "[[keepout.boxes]]", f"name = {_value(b.name)}"]
        lines += [f"min = {_value([float(v) for v in b.lo])}"]
        lines += [f"max = {_value([float(v) for v in b.hi])}"]
    return lines
