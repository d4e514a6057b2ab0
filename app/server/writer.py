"""The one writer of the arm's link: it executes the wire commands the safety core emitted,
in the order given, and nothing else in the server calls a sending method of the link
(tests/server/test_one_writer.py walks every module's AST to prove it).

The core decides (``safety_core.WIRE``: setpoints, halts, the E-stop byte, the gripper, the
latch clear, the power-up pose, settings lines and the settings query); this module only
turns a decision into the link call. A coroutine returned here is the link's own: awaited at
once by the caller, its line is queued on the link before anything else runs on the loop,
so the core's decision still holds when the line goes out.
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from typing import Any

from .safety_core import (
    WIRE,
    Clear,
    Gripper,
    Halt,
    PowerUp,
    QuerySettings,
    SendEstop,
    Setpoint,
    SettingLine,
    rounded,
)

WireCommand = Setpoint | Halt | SendEstop | Gripper | Clear | PowerUp | SettingLine | QuerySettings


class LinkWriter:
    """``link_of()`` is the link in use now (a port switch replaces it)."""

    def __init__(self, link_of: Callable[[], Any]) -> None:
        self._link_of = link_of

    def estop(self, command: SendEstop) -> None:
        """The realtime ``!``, written at once from this call (never queued behind a line)."""
        self._link_of().estop()

    def send(self, command: WireCommand) -> Coroutine[Any, Any, Any]:
        """The link's coroutine for ``command`` (await it, or fire it as a task)."""
        if not isinstance(command, WIRE):
            raise TypeError(f"not a wire command: {command!r}")
        link = self._link_of()
        if isinstance(command, Setpoint):
            return link.jog(rounded(command.q))
        if isinstance(command, Halt):
            return link.halt()
        if isinstance(command, Gripper):
            return link.gripper(round(command.angle, 1), speed=round(command.speed, 1))
        if isinstance(command, Clear):
            return link.clear()
        if isinstance(command, PowerUp):
            return link.power_up(list(command.pose))
        if isinstance(command, SettingLine):
            return link.command(command.line)
        if isinstance(command, QuerySettings):
            return link.command("$S")
        raise AssertionError(f"a wire command without a link call: {command!r}")

    def tracking_speed(self, command: PowerUp, speed: float) -> Coroutine[Any, Any, Any]:
        """One of the power-up's ``F`` values (part of executing ``command``)."""
        assert speed in command.speeds
        return self._link_of().set_speed(round(speed, 1))

    async def status_query(self, command: Halt) -> None:
        """The fresh status after a halt (part of executing ``command``)."""
        await self._link_of().query_status()
