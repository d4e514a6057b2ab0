"""Calls from viser's threads into the motion controller, which lives on the server's loop.

The 3D view is one more client of the control lock, shown as ``3D view``. Its client id is
made at start and never published (an id is its holder's secret: a request carrying it would
act as the view).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import threading
from collections.abc import Callable, Coroutine
from typing import Any

log = logging.getLogger(__name__)

CLIENT_ID = "3d-view-" + secrets.token_hex(12)
CLIENT_NAME = "3D view"


class ViewRefusal(Exception):
    """A refusal as the 3D view shows it (code + human message), whatever raised it."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def as_refusal(exc: BaseException) -> ViewRefusal:
    code = getattr(exc, "code", None)
    message = getattr(exc, "message", None) or str(exc) or type(exc).__name__
    if isinstance(exc, TimeoutError):
        code = code or "timeout"
    return ViewRefusal(str(code or "error"), str(message))


class ControllerBridge:
    """The controller's operations the 3D view uses, each run on the server's loop and waited
    for from viser's thread. Each takes the acting client's id (the view's own by default)."""

    def __init__(self, controller, timeout: float = 10.0) -> None:
        self.controller = controller
        self.timeout = timeout
        self.loop: asyncio.AbstractEventLoop | None = None
        self._loop_ready = threading.Event()

    def set_loop(self, loop: asyncio.AbstractEventLoop) -> None:
        if self.loop is None:
            self.loop = loop
            self._loop_ready.set()

    def move_joints(self, joints: list[float], *, client_id: str = CLIENT_ID) -> dict:
        return self._run(self.controller.move_joints(list(joints), client_id=client_id))

    def set_gripper(self, angle: float, *, client_id: str = CLIENT_ID) -> dict:
        return self._run(self.controller.set_gripper(float(angle), client_id))

    def stop(self, *, client_id: str = CLIENT_ID) -> None:
        self._run(self.controller.stop(client_id))

    def wait_idle(self, timeout: float) -> bool:
        return self._run(self.controller.wait_idle(timeout))

    def activity(self) -> str:
        """What keeps the arm busy now, read on the loop (the view's state snapshot can lag it
        by seconds on a loaded machine): "program", "planning", the motion's kind ("move",
        "step", "jog") or "idle"."""
        return self._read(lambda ctl: ctl.activity())

    def target(self) -> tuple[list[float], float]:
        """Where the arm is going (joints, gripper), read on the loop."""

        def going(ctl) -> tuple[list[float], float]:
            q, g = ctl.target
            return [float(v) for v in q], g

        return self._read(going)

    def _read(self, fn: Callable[[Any], Any]) -> Any:
        """``fn(controller)`` run on the loop, where the controller's state changes."""

        async def read() -> Any:
            return fn(self.controller)

        return self._run(read())

    def seen(self, client_ids: list[str]) -> None:
        """These views' clients are still there (it keeps their control alive): handed to the
        loop, not waited for; nothing before the loop runs or after it closed."""
        loop = self.loop
        if loop is None:
            return
        with contextlib.suppress(RuntimeError):  # the loop closed: the server is stopping
            for cid in client_ids:
                loop.call_soon_threadsafe(self.controller.client_seen, cid)

    def take_control(self, *, client_id: str = CLIENT_ID, name: str | None = CLIENT_NAME) -> dict:
        return self._run(self.controller.control("takeover", client_id, name=name))

    def _run(self, coro: Coroutine[Any, Any, Any]) -> Any:
        """Run ``coro`` on the loop and wait; raises ViewRefusal on any refusal or failure."""
        if not self._loop_ready.wait(self.timeout):
            coro.close()
            raise ViewRefusal("link_down", "the pendant server is not running yet")
        assert self.loop is not None
        try:
            return asyncio.run_coroutine_threadsafe(coro, self.loop).result(self.timeout)
        except ViewRefusal:
            raise
        except Exception as exc:
            raise as_refusal(exc) from exc


class LatestWins:
    """Sends only the newest request while one is in flight (slider drags produce many)."""

    def __init__(self, send: Callable[[Any], None], on_error: Callable[[Exception], None]):
        self._send = send
        self._on_error = on_error
        self._lock = threading.Lock()
        self._pending: Any = None
        self._has_pending = False
        self._busy = False

    def request(self, value: Any) -> None:
        with self._lock:
            self._pending, self._has_pending = value, True
            if self._busy:
                return
            self._busy = True
        threading.Thread(target=self._drain, daemon=True, name="3d-view-mover").start()

    def _drain(self) -> None:
        while True:
            with self._lock:
                if not self._has_pending:
                    self._busy = False
                    return
                value, self._has_pending = self._pending, False
            try:
                self._send(value)
            except Exception as exc:
                try:
                    self._on_error(exc)
                except Exception:  # reporting must not kill the sender (it would stay busy)
                    log.exception("3D view: reporting a refusal failed")
