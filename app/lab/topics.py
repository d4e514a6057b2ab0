"""The topic tree of one arm (docs/lab.md): every name is built here and nowhere else."""

from __future__ import annotations

import re

ROOT = "armpendant"
VERBS = ("estop", "reset", "run", "stop")
_ARM_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_arm(name: str) -> str:
    """An arm name is one topic level: letters, digits, '-' and '_', up to 64."""
    if not _ARM_NAME.match(name or ""):
        raise ValueError(
            f"arm name {name!r} is not allowed: use 1..64 letters, digits, '-' or '_' "
            "(it is one MQTT topic level)"
        )
    return name


def state(arm: str) -> str:
    return f"{ROOT}/{arm}/state"


def event(arm: str) -> str:
    return f"{ROOT}/{arm}/event"


def online(arm: str) -> str:
    return f"{ROOT}/{arm}/online"


def cmd(arm: str, verb: str) -> str:
    return f"{ROOT}/{arm}/cmd/{verb}"


def reply(arm: str) -> str:
    return f"{ROOT}/{arm}/reply"


def split(topic: str) -> tuple[str, str, str | None] | None:
    """``(arm, kind, verb)`` of a topic in the tree (verb only for ``cmd``), else None."""
    parts = topic.split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        return None
    if parts[2] == "cmd" and len(parts) == 4:
        return parts[1], "cmd", parts[3]
    if len(parts) == 3:
        return parts[1], parts[2], None
    return None
