"""The pendant's lab bridge: its state, events and presence out to the broker, commands in.

It uses only what every client of the controller uses: its state and event listeners,
``snapshot()``, and the calls the REST handlers make (see ``commands.py``). The state goes
out at 10 Hz (retained, so a lab page that opens later sees every arm at once) and at once
when the mode, the latch or the holder of control changes; the listeners only keep the latest
state and queue, so a broker that is down or slow costs the pendant nothing but a queue.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Callable

from . import commands, topics
from .config import MqttConfig
from .link import MqttLink, Outgoing, Will

log = logging.getLogger("armpendant.lab")
STATE_HZ = 10.0


def _dumps(obj) -> bytes:
    return json.dumps(obj, separators=(",", ":"), default=str).encode()


def _headline(state: dict) -> tuple:
    control = state.get("control") or {}
    return state.get("mode"), state.get("estop"), control.get("owner")


class LabBridge:
    def __init__(self, ctl, runner: Callable[[], object], cfg: MqttConfig) -> None:
        """``runner()``: the program runner now (it is built after the controller)."""
        assert cfg.arm is not None
        self.ctl = ctl
        self.runner = runner
        self.cfg = cfg
        self.arm = cfg.arm
        self._latest: dict | None = None
        self._headline: tuple | None = None
        self._removers: list[Callable[[], None]] = []
        self._tasks: set[asyncio.Task] = set()
        self._ticker: asyncio.Task | None = None
        self.started = time.time()
        self._was_up = False
        self.link = MqttLink(
            cfg,
            client_id=f"armpendant-{self.arm}",
            subscriptions=(topics.cmd(self.arm, "+"),),
            will=Will(topics.online(self.arm), self._online(False)),
            on_message=self._on_message,
            on_up=self._on_up,
            on_change=self._on_change,
            log=log,
        )

    # --- lifecycle -------------------------------------------------------------------

    def start(self) -> None:
        self._removers = [
            self.ctl.add_listener(self._on_state),
            self.ctl.add_event_listener(self._on_event),
        ]
        self.link.start()
        self._ticker = asyncio.get_running_loop().create_task(self._tick(), name="lab-state")

    async def close(self) -> None:
        for remove in self._removers:
            remove()
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._ticker
        for task in list(self._tasks):
            task.cancel()
        offline = Outgoing(topics.online(self.arm), self._online(False), qos=1, retain=True)
        await self.link.close((offline,))

    def health(self) -> dict:
        """The lab link as this pendant sees it (``GET /api/v1/lab``, the state's ``lab``)."""
        return {"arm": self.arm, **self.link.health()}

    def stamp(self, cb: Callable[[dict], None]) -> Callable[[dict], None]:
        """``cb`` that also gets the lab link's health in the state (the page shows it)."""

        def stamped(state: dict) -> None:
            cb({**state, "lab": self.health()})

        return stamped

    # --- out -------------------------------------------------------------------------

    def _online(self, up: bool) -> bytes:
        return _dumps(
            {
                "arm": self.arm,
                "online": up,
                "url": self.cfg.pendant_url,
                "time": time.time(),
                "started": self.started,
            }
        )

    def _publish_state(self, state: dict) -> None:
        # time: when the controller made the state; published: when it went to the broker
        msg = {**state, "arm": self.arm, "published": time.time()}
        self.link.publish(topics.state(self.arm), _dumps(msg), retain=True, key="state")

    def _on_state(self, state: dict) -> None:
        self._latest = state
        headline = _headline(state)
        if headline != self._headline:  # E-stop, a new mode, a takeover: now, not at the tick
            self._headline = headline
            self._publish_state(state)

    def _on_event(self, event: dict) -> None:
        self.link.publish(topics.event(self.arm), _dumps({**event, "arm": self.arm}), qos=1)

    async def _tick(self) -> None:
        period = 1.0 / STATE_HZ
        while True:
            await asyncio.sleep(period)
            state = self._latest
            if state is None:
                state = self.ctl.snapshot()
            self._publish_state(state)

    def _on_up(self) -> None:
        self.link.publish(
            topics.online(self.arm), self._online(True), qos=1, retain=True, key="online"
        )
        self._publish_state(self._latest or self.ctl.snapshot())

    def _on_change(self, status: str, error: str | None) -> None:
        """One event per change of the link, not one per retry (the link logs those)."""
        if status == "up":
            self._was_up = True
            self.ctl.announce("lab_link_up", f"lab link up: {self.cfg.display} as {self.arm}")
        elif status == "down" and self._was_up:
            self._was_up = False
            self.ctl.announce("lab_link_down", f"lab link down: {error}", error=error)

    # --- in --------------------------------------------------------------------------

    def _on_message(self, topic: str, payload: bytes) -> None:
        where = topics.split(topic)
        if where is None or where[0] != self.arm or where[1] != "cmd":
            return
        verb = where[2] or ""
        task = asyncio.get_running_loop().create_task(self._answer(verb, payload))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _answer(self, verb: str, payload: bytes) -> None:
        runner = self.runner()
        reply = await commands.execute(verb, payload, self.ctl, runner)
        reply["arm"] = self.arm
        if not reply["ok"]:
            log.info("lab command %s refused: %s", verb, reply["error"]["message"])
        self.link.publish(topics.reply(self.arm), _dumps(reply), qos=1)
