"""One broker connection, kept up: connect, subscribe, send, receive, reconnect with backoff.

Nothing here can block the event loop or its caller: :meth:`MqttLink.publish` only queues
(the latest message per key replaces the one before it, so a state stream never backs up; the
others wait in a bounded queue), the connect runs in aiomqtt's executor thread with a
timeout, and a broker that is down, slow or refusing us only changes :attr:`status` and
the retry delay. Used by the pendant's bridge and by the lab server.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import aiomqtt

from .config import MqttConfig

BACKOFF_MIN_S = 0.25
BACKOFF_MAX_S = 5.0  # thirty pendants knocking every 5 s cost a broker nothing
CONNECT_TIMEOUT_S = 5.0
KEEPALIVE_S = 5
QUEUE_MAX = 500  # events and replies kept while the broker is away; the oldest go first
BATCH = 100  # publishes in flight at once: a stop-all to 30 arms goes out in one


@dataclass(frozen=True)
class Outgoing:
    topic: str
    payload: bytes
    qos: int = 0
    retain: bool = False


@dataclass(frozen=True)
class Will:
    topic: str
    payload: bytes
    qos: int = 1
    retain: bool = True


def describe(exc: BaseException) -> str:
    """What went wrong with the broker, in words, with what to do."""
    text = str(exc) or type(exc).__name__
    low = text.lower()
    if "not authorized" in low or "bad user name or password" in low or "bad username" in low:
        return f"the broker refused us ({text}): check the MQTT username and password"
    if "refused" in low or "errno 111" in low:
        return f"no broker answers ({text}): is mosquitto running at that address?"
    if "disconnected" in low:
        return f"the broker went away ({text})"
    if "timed out" in low or isinstance(exc, TimeoutError):
        return f"the broker did not answer in time ({text})"
    return text


class MqttLink:
    """``on_message(topic, payload)`` and ``on_change(status, error)`` run in the event loop
    and must not block; ``on_up()`` runs after each (re)connect and subscribe."""

    def __init__(
        self,
        cfg: MqttConfig,
        *,
        client_id: str,
        subscriptions: tuple[str, ...] = (),
        will: Will | None = None,
        on_message: Callable[[str, bytes], None] | None = None,
        on_up: Callable[[], None] | None = None,
        on_change: Callable[[str, str | None], None] | None = None,
        log: logging.Logger | None = None,
    ) -> None:
        self.cfg = cfg
        self.client_id = client_id
        self.subscriptions = subscriptions
        self.will = will
        self.on_message = on_message
        self.on_up = on_up
        self.on_change = on_change
        self.log = log or logging.getLogger("armpendant.lab")
        self.status = "connecting"  # connecting | up | down | closed
        self.error: str | None = None
        self.since = time.time()
        self.connects = 0
        self.failures = 0  # failed attempts since the link was last up
        self.retry_in: float | None = None
        self.sent = 0
        self.dropped = 0
        self._latest: dict[str, Outgoing] = {}
        self._queue: deque[Outgoing] = deque()
        self._wake = asyncio.Event()
        self._task: asyncio.Task | None = None
        self._client: aiomqtt.Client | None = None

    # --- what others call ------------------------------------------------------------

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name="mqtt-link")

    def publish(
        self, topic: str, payload: bytes, *, qos: int = 0, retain: bool = False, key: str = ""
    ) -> None:
        """Queue a message; with ``key`` only the latest one of that key is kept."""
        msg = Outgoing(topic, payload, qos, retain)
        if key:
            self._latest[key] = msg
        else:
            if len(self._queue) >= QUEUE_MAX:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append(msg)
        self._wake.set()

    def health(self) -> dict:
        return {
            "status": self.status,
            "broker": self.cfg.display,
            "since": self.since,
            "error": self.error,
            "retry_in_s": self.retry_in,
            "connects": self.connects,
            "queued": len(self._queue) + len(self._latest),
        }

    async def close(self, last: tuple[Outgoing, ...] = (), timeout: float = 1.0) -> None:
        """Send ``last`` if the broker is up (an orderly 'offline'), then disconnect."""
        client = self._client
        if client is not None and self.status == "up":
            with contextlib.suppress(Exception):
                for msg in last:
                    await asyncio.wait_for(
                        client.publish(msg.topic, msg.payload, qos=msg.qos, retain=msg.retain),
                        timeout,
                    )
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task
        self._set("closed", None)

    # --- the connection --------------------------------------------------------------

    def _set(self, status: str, error: str | None) -> None:
        if status == self.status and error == self.error:
            return
        self.status, self.error, self.since = status, error, time.time()
        if self.on_change is not None:
            try:
                self.on_change(status, error)
            except Exception:
                self.log.exception("lab link listener failed")

    def _client_kw(self) -> dict:
        cfg = self.cfg
        kw: dict = {
            "hostname": cfg.host,
            "port": cfg.port,
            "username": cfg.username,
            "password": cfg.password,
            "identifier": self.client_id,
            "keepalive": KEEPALIVE_S,
            "timeout": CONNECT_TIMEOUT_S,
            "tls_context": cfg.tls_context(),
        }
        if self.will is not None:
            w = self.will
            kw["will"] = aiomqtt.Will(w.topic, w.payload, qos=w.qos, retain=w.retain)
        return kw

    async def _run(self) -> None:
        delay = BACKOFF_MIN_S
        last_why = None
        while True:
            self.retry_in = None
            try:
                client = aiomqtt.Client(**self._client_kw())
                client.pending_calls_threshold = BATCH + 1  # its warning: a batch is normal
                async with client:
                    self._client = client
                    for topic in self.subscriptions:
                        await client.subscribe(topic, qos=1, timeout=CONNECT_TIMEOUT_S)
                    self.connects += 1
                    delay = BACKOFF_MIN_S
                    self._set("up", None)
                    self.log.info("lab link up: %s", self.cfg.display)
                    if self.on_up is not None:
                        self.on_up()
                    await self._serve(client)
                why = "the broker closed the connection"
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # MqttError, OSError, ssl errors: all mean 'down'
                why = describe(exc)
            finally:
                self._client = None
            self.retry_in = round(min(delay * (0.5 + random.random()), BACKOFF_MAX_S), 2)
            self.failures = 1 if self.status == "up" else self.failures + 1
            self._set("down", why)
            # one warning per outage (or per change of cause), the retries at INFO
            log = self.log.warning if self.failures == 1 or why != last_why else self.log.info
            last_why = why
            log("lab link down (%s): %s; retrying in %.2f s", self.cfg.display, why, self.retry_in)
            await asyncio.sleep(self.retry_in)
            delay = min(delay * 2, BACKOFF_MAX_S)
            self._set("connecting", why)

    async def _serve(self, client: aiomqtt.Client) -> None:
        """Receive and send until either fails (a lost connection ends both)."""
        loop = asyncio.get_running_loop()
        tasks = {
            loop.create_task(self._receive(client), name="mqtt-receive"),
            loop.create_task(self._send(client), name="mqtt-send"),
        }
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
        for task in done:
            task.result()  # its exception says why the connection ended

    async def _receive(self, client: aiomqtt.Client) -> None:
        async for message in client.messages:
            if self.on_message is None:
                continue
            payload = message.payload
            if isinstance(payload, str):
                payload = payload.encode()
            elif not isinstance(payload, bytes | bytearray):
                payload = b""
            try:
                self.on_message(message.topic.value, bytes(payload))
            except Exception:
                self.log.exception("lab message handler failed")

    async def _send(self, client: aiomqtt.Client) -> None:
        """Everything queued goes out together (a stop-all to 30 arms does not wait for 30
        acknowledgements in turn); paho writes them in queue order."""
        while True:
            await self._wake.wait()
            self._wake.clear()
            while self._latest or self._queue:
                batch: list[tuple[str | None, Outgoing]] = []
                while self._queue and len(batch) < BATCH:
                    batch.append((None, self._queue.popleft()))
                if len(batch) < BATCH:
                    batch += list(self._latest.items())
                    self._latest.clear()
                results = await asyncio.gather(
                    *(
                        client.publish(m.topic, m.payload, qos=m.qos, retain=m.retain)
                        for _, m in batch
                    ),
                    return_exceptions=True,
                )
                failed = [(k, m) for (k, m), r in zip(batch, results, strict=True) if r is not None]
                self.sent += len(batch) - len(failed)
                if failed:
                    # back in the queue (unless newer news replaced it) for the next connection
                    for key, msg in reversed(failed):
                        if key is None:
                            self._queue.appendleft(msg)
                        else:
                            self._latest.setdefault(key, msg)
                    error = next(r for r in results if r is not None)
                    raise error if isinstance(error, BaseException) else RuntimeError(error)
